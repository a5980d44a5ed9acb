"""The generated C agents beside the Python-hosted nodes, and under injected loss (run by hand).

    python benchmarks/bench_agents.py [--reps R] [--cycles C] [--ur5] [--loss P ...]

Builds the recursive agents (`opcount.runtime.agentbuild.build_agents`, strict flags) for the
planar 3R arm (and the UR5 from example-robot-data with --ur5), then, R times interleaved, runs C
lock-step cycles over ipc with the Python-hosted nodes and with the C agents, printing each run's
loop latency (median, p99), the busiest node's compute per cycle (median) and the largest torque
difference from the one-process C. With --loss, the 3R agents run with K_1 -> K_2 dropping each
message with probability P (K_2: misses 3, deadline 20 ms, the other nodes the long timeout), and
print the messages dropped and missed and the RMS tracking error |q - q_des| against the same run
without loss.
"""

from __future__ import annotations

import argparse
import os
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from opcount.runtime.agentbuild import build_agents
from opcount.runtime.measure import stats
from opcount.runtime.runner import run_controller
from opcount.runtime.supervisor import RunFault


def ur5():
    from opcount.model.urdf import chain_from_urdf

    robots = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
    return chain_from_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf", tip="tool0")


def rms_error(run) -> float:
    n = run.dof
    q, q_des = run.record.samples[:, 0, :], run.record.samples[:, 2, :]
    return float(np.sqrt(np.mean((q - q_des) ** 2))) if n else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--cycles", type=int, default=300)
    ap.add_argument("--ur5", action="store_true")
    ap.add_argument("--loss", type=float, nargs="*", default=[])
    args = ap.parse_args()
    arms = [("3R", 3)] + ([("UR5", ur5())] if args.ur5 else [])
    with tempfile.TemporaryDirectory() as folder:
        built = {label: build_agents(arm, "recursive", Path(folder) / label) for label, arm in arms}
        for label, arm in arms:
            for rep in range(args.reps):
                for kind in ("python", "c"):
                    run = run_controller(arm, "recursive", cycles=args.cycles,
                                         agents=built[label] if kind == "c" else None)
                    lat, busy = stats(run.measurement.latency), stats(run.measurement.busiest)
                    print(f"{label} {kind:6s} rep {rep}: latency median {lat['median'] * 1e6:7.0f} us, "
                          f"p99 {lat['p99'] * 1e6:7.0f} us; busiest node compute {busy['median'] * 1e6:6.2f} us; "
                          f"max |tau - one process| {run.max_deviation:.3g}", flush=True)
        if args.loss:
            plain = run_controller(3, "recursive", cycles=args.cycles, agents=built["3R"])
            print(f"3R no loss: RMS |q - q_des| {rms_error(plain):.6g} rad")
            for p in args.loss:
                try:
                    run = run_controller(3, "recursive", cycles=args.cycles, agents=built["3R"], agent_settings={
                        2: {"misses": 3, "deadline": 0.02}, 1: {"drop": f"1>2 {p} 1"}})
                except RunFault as exc:
                    print(f"3R loss {p:.0%} on 1>2: the fault path: {exc}")
                    continue
                lost = run.losses
                print(f"3R loss {p:.0%} on 1>2: dropped {lost['dropped'].get('1>2', 0)}, missed "
                      f"{lost['missed'].get('1>2', 0)} of {run.cycles}; RMS |q - q_des| {rms_error(run):.6g} rad; "
                      f"max |tau - one process on the same samples| {run.max_deviation:.3g}", flush=True)
    print("load average", " ".join(f"{x:.1f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
