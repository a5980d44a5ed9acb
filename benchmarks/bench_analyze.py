"""Time and peak memory of `opcount.analyze` per form and N (run by hand).

    python benchmarks/bench_analyze.py [N ...]

Each measurement is a fresh process-level cold start of the derivation for that N
(caches cleared), so it is what `opcount analyze --dof N` pays beyond import.
"""

from __future__ import annotations

import sys
import time
import tracemalloc

from opcount import FORMS, analyze
from opcount.dynamics.evaluate import compile_program
from opcount.dynamics.newton_euler import derive_program


def measure(dof: int, form: str) -> tuple[float, float]:
    derive_program.cache_clear()
    compile_program.cache_clear()
    tracemalloc.start()
    t0 = time.perf_counter()
    analyze(dof, form)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return elapsed, peak


def main(argv: list[str]) -> None:
    dofs = [int(a) for a in argv] or [3, 10, 20, 40, 100, 200]
    print(f"{'N':>4} {'form':<12} {'seconds':>8} {'peak MiB':>9}")
    for n in dofs:
        for form in FORMS:
            seconds, peak = measure(n, form)
            print(f"{n:>4} {form:<12} {seconds:8.3f} {peak:9.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
