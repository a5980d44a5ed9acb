"""Figure of latency and period against hop latency, one line per scheme (matplotlib, no pyplot).

`timing_figure` draws the long table of `opcount.timing.timing_sweep`; `save_timing_figure`
renders it in the format the file name asks for and writes it atomically, so a crossover
between schemes shows where it happens.
"""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd

from .errors import InvalidInputError
from .export import check_writable, write_atomic

__all__ = ["PLOT_FORMATS", "check_plot_file", "timing_figure", "save_timing_figure"]

PLOT_FORMATS = ("png", "svg", "pdf")


def check_plot_file(path: str | Path) -> Path:
    """`path` if it names a .png, .svg or .pdf file that can be written, else `InvalidInputError`."""
    if Path(path).suffix.lower().lstrip(".") not in PLOT_FORMATS:
        raise InvalidInputError(f"plot file {path}: use a .png, .svg or .pdf name")
    return check_writable(path)


def timing_figure(sweep: pd.DataFrame, title: str = "", unit: str = "s"):
    """Two panels, latency and period against hop latency, log scale; returns a matplotlib Figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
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


def save_timing_figure(fig, path: str | Path) -> Path:
    """Render `fig` to the format of `path`'s suffix and write it atomically."""
    path = check_plot_file(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, format=Path(path).suffix.lower().lstrip("."))
    write_atomic(path, buffer.getvalue())
    return path
