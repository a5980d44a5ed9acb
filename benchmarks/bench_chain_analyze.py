"""Whole-process time of counting a general arm (run by hand).

    python benchmarks/bench_chain_analyze.py [--runs 7]

Times, as a user sees them (a fresh interpreter each run, imports included):

  panda 7-DOF   opcount analyze --urdf panda.urdf --tip panda_link8   (goal: under 2 s)
  ur5 recursive opcount analyze --urdf ur5_robot.urdf --tip tool0 --form recursive
  spatial 50    opcount sweep --family spatial --dof 50 --form central (goal: seconds)
  import only   python -c "import opcount.cli.analyze" (the floor: sympy, click, rich)

Each command runs once to warm the file cache, then --runs times in turn (A B C D A B C D ...,
so a drift of the shared machine's speed hits all alike); printed: median [min, max] of wall
and CPU (user + sys of the child) seconds. Needs example-robot-data (pip install '.[test]').
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
OPCOUNT = [sys.executable, "-m", "opcount"]
COMMANDS = {
    "panda 7-DOF": [*OPCOUNT, "analyze", "--urdf", str(ROBOTS / "panda_description" / "urdf" / "panda.urdf"),
                    "--tip", "panda_link8"],
    "ur5 recursive": [*OPCOUNT, "analyze", "--urdf", str(ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"),
                      "--tip", "tool0", "--form", "recursive"],
    "spatial 50": [*OPCOUNT, "sweep", "--family", "spatial", "--dof", "50", "--form", "central"],
    "import only": [sys.executable, "-c", "import opcount.cli.analyze"],
}


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of `argv`, its output discarded."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                   env={**os.environ, "PYTHONSAFEPATH": "1"})
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):6.2f} [{min(values):.2f}, {max(values):.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    for argv in COMMANDS.values():
        timed(argv)  # warm-up
    results = {name: ([], []) for name in COMMANDS}
    for _ in range(args.runs):
        for name, argv in COMMANDS.items():
            wall, cpu = timed(argv)
            results[name][0].append(wall)
            results[name][1].append(cpu)
    print(f"{'command':<14} {'wall s, median [min, max]':>28} {'CPU s, median [min, max]':>28}   ({args.runs} runs)")
    for name, (walls, cpus) in results.items():
        print(f"{name:<14} {spread(walls):>28} {spread(cpus):>28}")


if __name__ == "__main__":
    main()
