"""Figure of latency and period against hop latency, one line per scheme (matplotlib, no pyplot).

`timing_figure` draws the long table of `opcount.distributed.schedules.timing_sweep`; `save_timing_figure`
renders it in the format the file name asks for and writes it atomically, so a crossover
between schemes shows where it happens.
"""

from __future__ import annotations

import pandas as pd

from .figure import PLOT_FORMATS, new_figure
from .figure import check_plot_path as check_plot_file
from .figure import save_figure as save_timing_figure

__all__ = ["PLOT_FORMATS", "check_plot_file", "timing_figure", "save_timing_figure"]


def timing_figure(sweep: pd.DataFrame, title: str = "", unit: str = "s"):
    """Two panels, latency and period against hop latency, log scale; returns a matplotlib Figure."""
    fig = new_figure(12, 4.5, layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    for ax, column, label in zip(axes, ("latency", "period"), ("latency (sample to last torque)",
                                                               "period, cycles pipelined")):
        for form, rows in sweep.groupby("form", sort=False):
            style = "--" if str(form).startswith("balanced") else "-"
            ax.plot(rows["hop_latency"].astype(float), rows[column].astype(float), style, marker=".", label=form)
        ax.set_xlabel(f"hop latency [{unit}]")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize="small", title="scheme")
    if title:
        fig.suptitle(title)
    return fig
