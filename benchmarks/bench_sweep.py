"""Benchmark and report for `opcount sweep` / `opcount fit` (run by hand, not by pytest).

    python benchmarks/bench_sweep.py [--max-dof 50]

Prints:
1. wall time of `opcount sweep --dof 2..MAX --form all` in a fresh process (cold: the
   derivations are not cached), and of the same sweep again in this process (warm);
2. the paper's Table 2 as reproduced by the `paper` form;
3. the fits on N = 2..6 judged on 7..12 for `tree` and `paper` (coefficients, R^2,
   held-out errors, the quartic's miss at N = 10);
4. the paper's Eq. 3 evaluated at N = 2..6 next to what opcount counts.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from opcount.analysis.costfit import fit_sweep
from opcount.analysis.sweep import sweep
from opcount.counting.forms import FORMS

# The paper's Eq. 3, quoted for comparison only (never an input to opcount's code).
EQ3 = {4: 35.583, 3: 370.5, 2: 1676.9, 1: 3424, 0: 2605}


def eq3(n: np.ndarray) -> np.ndarray:
    return sum(a * n.astype(float) ** k for k, a in EQ3.items())


def cold_cli_seconds(max_dof: int) -> tuple[float, float]:
    """(wall, CPU) seconds of the CLI sweep in a fresh process; CPU time is what a busy machine does not inflate."""
    exe = shutil.which("opcount") or str(Path(sys.executable).with_name("opcount"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([exe, "sweep", "--dof", f"2..{max_dof}", "--form", "all", "--format", "csv"],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-dof", type=int, default=50)
    args = parser.parse_args()

    print(f"== timing: sweep N = 2..{args.max_dof}, forms {', '.join(FORMS)}")
    wall, cpu = cold_cli_seconds(args.max_dof)
    print(f"cold CLI (fresh process, includes imports and derivations): {wall:.2f} s wall, {cpu:.2f} s CPU")
    start = time.perf_counter()
    sweep(f"2..{args.max_dof}", "all")
    first = time.perf_counter() - start
    start = time.perf_counter()
    result = sweep(f"2..{args.max_dof}", "all")
    warm = time.perf_counter() - start
    print(f"in-process: first {first:.2f} s, again (derivations cached) {warm:.2f} s, "
          f"{len(result.results)} (N, form) rows")

    print("\n== Table 2 (form 'paper'): eta_d; the paper prints 0.64 0.66 0.69 0.72 0.75")
    frame = sweep("2..6", "paper").to_pandas()
    for row in frame.itertuples():
        print(f"N={row.N}: eta_d={row.eta_d:.4f} -> {row.eta_d:.2f}   C_Tc={row.centralized_cost}  "
              f"max C_Ti={row.max_joint_cost}")

    print("\n== fits on N = 2..6, judged on 7..12 (N_Arith)")
    swept = sweep("2..12", ["tree", "paper"])
    for form in swept.forms:
        c = fit_sweep(swept, form, "n_arith", range(2, 7), range(7, 13))
        print(f"-- {form}: best extrapolating model: {c.best}")
        for m in c.models:
            e = c.holdout_errors(m.name)
            print(f"   {m.formula}\n      [{m.method}] R^2 = {m.r2:.6f}"
                  f"{' (exact interpolation)' if m.exact_interpolation else ''}; held-out relative errors "
                  + ", ".join(f"{x:.3f}" for x in e["rel_errors"])
                  + f"; geometric-mean miss x{e['geo_mean_miss']:.3g}")
        t = c.to_pandas().set_index("N")
        print(f"   N=10: actual {t.loc[10, 'actual']}, quartic {t.loc[10, 'poly4']:.0f} "
              f"(actual/predicted = {t.loc[10, 'poly4_ratio']:.2f}), exp {t.loc[10, 'exp']:.0f} "
              f"(actual/predicted = {t.loc[10, 'exp_ratio']:.3f})")

    print("\n== the paper's Eq. 3 against opcount's counts (N_Arith, all joints)")
    n = np.arange(2, 7)
    counts = sweep("2..6", ["paper", "tree"])
    _, paper = counts.values("paper", "n_arith")
    _, tree = counts.values("tree", "n_arith")
    # If Eq. 3's N were MATLAB polyfit's centred and scaled variable (N - mean) / std (a guess):
    centred = eq3((n - n.mean()) / n.std(ddof=1))
    print(f"{'N':>3} {'Eq. 3':>10} {'paper':>8} {'tree':>8} {'Eq.3/paper':>11} {'Eq.3/tree':>10} "
          f"{'Eq.3(centred N)':>16}")
    for k, dof in enumerate(n):
        print(f"{dof:>3} {eq3(np.array([dof]))[0]:>10.1f} {paper[k]:>8} {tree[k]:>8} "
              f"{eq3(np.array([dof]))[0] / paper[k]:>11.1f} {eq3(np.array([dof]))[0] / tree[k]:>10.1f} "
              f"{centred[k]:>16.1f}")


if __name__ == "__main__":
    main()
