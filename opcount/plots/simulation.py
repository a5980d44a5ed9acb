"""Figures of simulation results (matplotlib, no pyplot: safe without a display).

* `tracking_figure`: the paper's Figs. 6-7 style, desired and actual angle of every joint for
  each controller (one column per controller), then |tracking error| per joint, all
  controllers overlaid on a log scale.
* `sweep_figure`: RMS tracking error against the computation delay T_d and against the time per
  cost unit, one line per controller.

`save_figure` (from `opcount.figures`) renders in the format the file name asks for, atomically.
"""

from __future__ import annotations

import numpy as np

from .figure import PLOT_FORMATS, check_plot_path, new_figure, save_figure

__all__ = ["PLOT_FORMATS", "check_plot_path", "tracking_figure", "sweep_figure", "save_figure"]


def _figure(width: float, height: float):
    return new_figure(width, height, layout="constrained")


def tracking_figure(result, step: float = 1e-3):
    """Desired vs actual per joint and controller, and the tracking error (a matplotlib Figure).

    `result` is a `simulate.SimulationResult`; states are the recorded ones first at or after
    each multiple of `step` seconds (at most about 2000 per line).
    """
    n = result.scenario.arm.dof
    runs = result.runs
    k = len(runs)
    step = max(step, result.scenario.duration / 2000)  # a figure needs no more points than this
    fig = _figure(max(4.0, 3.6 * k), min(2.0 * 2 * n + 1, 40.0))
    grid = fig.add_gridspec(2 * n, k)
    for c, run in enumerate(runs):
        rows = run.decimated(step)
        t = run.times[rows]
        for j in range(n):
            ax = fig.add_subplot(grid[j, c])
            ax.plot(t, run.q_des[rows, j], "k--", lw=1.0, label="desired")
            ax.plot(t, run.q[rows, j], lw=1.2, label="actual")
            if j == 0:
                status = "" if run.diverged is None else " (diverged)"
                ax.set_title(f"{run.controller}{status}\nT_s={run.ts * 1e3:.3g} ms, T_d={run.td * 1e3:.3g} ms",
                             fontsize=9)
            if c == 0:
                ax.set_ylabel(f"q{j + 1} (rad)")
            if j == 0 and c == 0:
                ax.legend(fontsize=7, loc="best")
            ax.tick_params(labelsize=7)
    for j in range(n):
        ax = fig.add_subplot(grid[n + j, :])
        peak = 0.0
        for run in runs:
            rows = run.decimated(step)
            err = np.abs(run.error[rows, j])
            finite = err[np.isfinite(err)]
            peak = max(peak, float(finite.max()) if finite.size else 0.0)
            ax.semilogy(run.times[rows], np.maximum(err, 1e-300), lw=1.0, label=run.controller)
        if peak > 0:  # zero error at t = 0 would otherwise stretch the axis to 1e-300
            ax.set_ylim(peak * 1e-7, peak * 3)
        ax.set_ylabel(f"|e{j + 1}| (rad)")
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(fontsize=7, ncol=len(runs), loc="best")
        if j == n - 1:
            ax.set_xlabel("t (s)")
    s = result.scenario
    fig.suptitle(f"{n}R arm, {s.duration:g} s, accounting '{result.timing.accounting}'", fontsize=10)
    return fig


def sweep_figure(sweep):
    """RMS error (all joints) per controller, log-log, against the computation delay T_d (left)
    and against the time per cost unit, i.e. the processor's speed (right): the same law lies on
    one curve against T_d, and a cheaper controller sits lower against the time per unit.
    Diverged runs are marked with an x at the top edge."""
    frame = sweep.to_pandas()
    fig = _figure(10.0, 4.0)
    ok = frame[frame["rms_error"] != "diverged"]
    top = max([float(v) for v in ok["rms_error"]] or [1.0]) * 3
    axes = fig.subplots(1, 2)
    for ax, column, scale, label in ((axes[0], "td_ms", 1.0, "computation delay T_d (ms)"),
                                     (axes[1], "time_per_unit", 1e6, "time per cost unit (µs)")):
        for k, (name, rows) in enumerate(frame.groupby("controller", sort=False)):
            colour = f"C{k % 10}"
            good = rows[rows["rms_error"] != "diverged"]
            ax.loglog(good[column].astype(float) * scale, good["rms_error"].astype(float), "o-", color=colour,
                      label=name)
            bad = rows[rows["rms_error"] == "diverged"]
            if len(bad):
                ax.plot(bad[column].astype(float) * scale, [top] * len(bad), "x", color=colour, ms=9)
        ax.set_xlabel(label)
        ax.set_ylabel("RMS tracking error (rad)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{sweep.scenario.arm.dof}R arm, accounting '{sweep.timing.accounting}' (x: diverged)",
                 fontsize=10)
    return fig
