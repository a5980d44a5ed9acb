"""Figures of simulation results (matplotlib, no pyplot: safe without a display).

* `tracking_figure`: the tracking error first, |e_j| per joint with every controller overlaid
  on a log scale (the desired and actual angles are all but identical sines, so they come
  second, in a short row below). Each line is cut to at most `MAX_POINTS` points keeping every
  stretch's minimum and maximum, so a 476,000-sample PID run draws in a fraction of a second.
  Controllers whose runs are identical (distributed and central under honest accounting) are
  drawn dashed over each other and named "identical to X".
* `sweep_figure`: RMS tracking error against the computation delay T_d and against the time per
  cost unit, one line per controller.

`save_figure` (from `opcount.plots.figure`) renders in the format the file name asks for, atomically.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from ..arguments import instance, real, whole
from .figure import (
    MAX_POINTS,
    PLOT_FORMATS,
    check_plot_path,
    coincidence_label,
    legend_outside,
    mark_coincident,
    minmax_indices,
    new_figure,
    readable_log_ticks,
    save_figure,
)

__all__ = ["PLOT_FORMATS", "check_plot_path", "tracking_figure", "sweep_figure", "save_figure"]


def _figure(width: float, height: float):
    return new_figure(width, height, layout="constrained")


def _run_label(run) -> str:
    status = ", diverged" if run.diverged is not None else ""
    return f"{run.controller} (T_d = {run.td * 1e3:.3g} ms{status})"


def tracking_figure(result, step: float = 0.0, max_points: int = MAX_POINTS):
    """The tracking error per joint for every controller, then desired vs actual (a matplotlib Figure).

    `result` is a `simulate.SimulationResult`. With `step` > 0 only the recorded states first at
    or after each multiple of `step` seconds are considered; either way each line then keeps at
    most `max_points` points, the minimum and maximum of every stretch (`minmax_indices`).
    """
    from ..simulation.simulate import SimulationResult

    instance("result", result, SimulationResult, "from opcount.simulation.simulate.simulate")
    real("step", step, minimum=0)
    whole("max_points", max_points, minimum=2)
    n = result.scenario.arm.dof
    runs = result.runs
    cols = min(n, 3)
    rows = -(-n // cols)
    fig = _figure(4.2 * cols + 2.8, 3.0 * rows + 1.9 * rows + 0.6)
    grid = fig.add_gridspec(2 * rows, cols, height_ratios=[3.0] * rows + [1.9] * rows)
    labels = {run.controller: _run_label(run) for run in runs}
    picked = [run.decimated(step) if step > 0 else np.arange(len(run.times)) for run in runs]
    err_axes, q_axes = [], []
    share = None
    for j in range(n):
        ax = fig.add_subplot(grid[j // cols, j % cols], sharey=share)
        share = share or ax
        err_axes.append(ax)
        for k, (run, base) in enumerate(zip(runs, picked, strict=True)):
            err = np.abs(run.error[base, j])
            keep = base[minmax_indices(err, max_points)]
            ax.plot(run.times[keep], np.abs(run.error[keep, j]), lw=1.0, color=f"C{k % 10}",
                    label=labels[run.controller])
        ax.set_yscale("log")
        ax.set_title(f"joint {j + 1}: |e{j + 1}| = |q_des - q|", fontsize=9)
        ax.set_ylabel("|tracking error| (rad)" if j % cols == 0 else "")
        ax.set_xlabel("t (s)")
        ax.grid(True, which="major", alpha=0.3)
        ax.tick_params(labelsize=7)
    name_of = {v: k for k, v in labels.items()}
    notes = {f"joint {j + 1}": {name_of[b]: name_of[a] for b, a in mark_coincident(ax, labels=name_of).items()}
             for j, ax in enumerate(err_axes)}
    _error_limits(err_axes, runs)
    for j in range(n):
        ax = fig.add_subplot(grid[rows + j // cols, j % cols], sharex=err_axes[j])
        q_axes.append(ax)
        first = picked[0][minmax_indices(runs[0].q_des[picked[0], j], max_points)]
        ax.plot(runs[0].times[first], runs[0].q_des[first, j], "k--", lw=1.0, label="desired", zorder=5)
        for k, (run, base) in enumerate(zip(runs, picked, strict=True)):
            keep = base[minmax_indices(run.q[base, j], max_points)]
            ax.plot(run.times[keep], run.q[keep, j], lw=1.0, color=f"C{k % 10}", label=labels[run.controller])
        mark_coincident(ax, labels=set(labels.values()))
        ax.set_title(f"joint {j + 1}: desired (dashed) and actual", fontsize=8)
        ax.set_ylabel(f"q{j + 1} (rad)", fontsize=8)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    handles = []
    for k, run in enumerate(runs):
        text = labels[run.controller] + coincidence_label(run.controller, notes)[len(run.controller):]
        over = text != labels[run.controller]
        handles.append(Line2D([], [], color=f"C{k % 10}", lw=1.5 if over else 1.0,
                              ls=(0, (5, 4)) if over else "-", label=text))
    handles.append(Line2D([], [], color="black", ls="--", lw=1.0, label="desired"))
    legend_outside(fig, handles, title="controller")
    s = result.scenario
    fig.suptitle(f"{_arm_label(s.arm)}, {s.duration:g} s, accounting '{result.timing.accounting}': "
                 "tracking error per joint", fontsize=10)
    return fig


def _error_limits(axes, runs) -> None:
    """Log limits from a little above the largest error down to where the smallest curve
    lives (zero error at t = 0 and the dips at sign changes would stretch the axis to 1e-300)."""
    peaks, floors = [], []
    for run in runs:
        err = np.abs(run.error)
        finite = err[np.isfinite(err) & (err > 0)]
        if finite.size:
            peaks.append(float(finite.max()))
            floors.append(float(np.percentile(finite, 5)))
    if not peaks:
        return
    top = max(peaks) * 3
    bottom = max(min(floors) / 10, top * 1e-9)
    axes[0].set_ylim(bottom, top)  # the error panels share y
    for ax in axes:
        readable_log_ticks(ax)


def sweep_figure(sweep):
    """RMS error (all joints) per controller, log-log, against the computation delay T_d (left)
    and against the time per cost unit, i.e. the processor's speed (right): the same law lies on
    one curve against T_d, and a cheaper controller sits lower against the time per unit.
    Diverged runs are marked with an x at the top edge. One legend, right of both panels."""
    from ..simulation.simulate import SweepResult

    instance("sweep", sweep, SweepResult, "from opcount.simulation.simulate.sweep_time_per_unit")
    frame = sweep.to_pandas()
    fig = _figure(12.0, 4.4)
    ok = frame[frame["rms_error"] != "diverged"]
    top = max([float(v) for v in ok["rms_error"]] or [1.0]) * 3
    axes = fig.subplots(1, 2)
    any_diverged = bool((frame["rms_error"] == "diverged").any())
    notes = {}
    for ax, column, scale, label in ((axes[0], "td_ms", 1.0, "computation delay T_d (ms)"),
                                     (axes[1], "time_per_unit", 1e6, "time per cost unit (µs)")):
        for k, (name, rows) in enumerate(frame.groupby("controller", sort=False)):
            colour = f"C{k % 10}"
            good = rows[rows["rms_error"] != "diverged"]
            ax.loglog(good[column].astype(float) * scale, good["rms_error"].astype(float), "o-", color=colour,
                      label=name)
            bad = rows[rows["rms_error"] == "diverged"]
            if len(bad):
                ax.plot(bad[column].astype(float) * scale, [top] * len(bad), "x", color=colour, ms=9,
                        label=f"_{name} diverged")
        notes[label.split(" (")[0]] = mark_coincident(ax)
        ax.set_xlabel(label)
        ax.set_ylabel("RMS tracking error (rad)")
        ax.grid(True, which="major", alpha=0.3)
        readable_log_ticks(ax, "x")
        readable_log_ticks(ax, "y")
    handles = []
    for k, name in enumerate(frame["controller"].drop_duplicates()):
        text = coincidence_label(str(name), notes)
        over = text != name
        handles.append(Line2D([], [], color=f"C{k % 10}", marker="o", mfc="none" if over else None,
                              ls=(0, (5, 4)) if over else "-", label=text))
    if any_diverged:
        handles.append(Line2D([], [], color="black", marker="x", ls="", ms=9, label="diverged"))
    legend_outside(fig, handles, title="controller")
    fig.suptitle(f"{_arm_label(sweep.scenario.arm)}, accounting '{sweep.timing.accounting}'"
                 + (" (x: diverged)" if any_diverged else ""), fontsize=10)
    return fig


def _arm_label(arm) -> str:
    """``3R arm``, or a chain's name and joint count (a chain has a ``joints`` tuple)."""
    joints = getattr(arm, "joints", None)
    return f"{arm.name} ({len(joints)} joints)" if joints is not None else f"{arm.dof}R arm"
