"""Figure of latency and period against hop latency, one line per scheme (matplotlib, no pyplot).

`timing_figure` draws the long table of `opcount.distributed.schedules.timing_sweep`; `save_timing_figure`
renders it in the format the file name asks for and writes it atomically, so a crossover
between schemes shows where it happens. Schemes whose lines coincide on a panel (``central``
and ``recursive`` have the same latency on a chain) are drawn dashed over each other and the
legend, right of both panels, says where they are identical.
"""

from __future__ import annotations

import pandas as pd
from matplotlib.lines import Line2D

from ..arguments import text as text_argument
from ..errors import InvalidInputError
from .figure import PLOT_FORMATS, coincidence_label, legend_outside, mark_coincident, new_figure, readable_log_ticks
from .figure import check_plot_path as check_plot_file
from .figure import save_figure as save_timing_figure

__all__ = ["PLOT_FORMATS", "check_plot_file", "timing_figure", "save_timing_figure"]

_PANELS = (("latency", "latency (sample to last torque)"), ("period", "period, cycles pipelined"))


_UNITS = ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs"), (1e-9, "ns"))


def _display_unit(values, unit: str) -> tuple[float, str]:
    """(factor, name) to show seconds in the largest unit that keeps the biggest value >= 1."""
    if unit != "s":
        return 1.0, unit
    top = max((abs(float(v)) for v in values), default=0.0)
    for size, name in _UNITS:
        if top >= size:
            return 1 / size, name
    return 1 / _UNITS[-1][0], _UNITS[-1][1]


def timing_figure(sweep: pd.DataFrame, title: str = "", unit: str = "s"):
    """Two panels, latency and period against hop latency, log scale; returns a matplotlib Figure.

    `unit` is the unit of the table's times; seconds are shown in s, ms, µs or ns, whichever
    suits the axis."""
    if not isinstance(sweep, pd.DataFrame) or not {"hop_latency", "form", "latency", "period"} <= set(sweep.columns):
        raise InvalidInputError(f"sweep must be the DataFrame of opcount.distributed.schedules.timing_sweep "
                                f"(hop_latency, form, latency, period), got {type(sweep).__name__}")
    text_argument("title", title)
    text_argument("unit", unit)
    xscale, xunit = _display_unit(sweep["hop_latency"], unit)
    yscale, yunit = _display_unit(pd.concat([sweep["latency"], sweep["period"]]), unit)
    fig = new_figure(13, 4.8, layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    notes: dict[str, dict[str, str]] = {}
    styles: dict[str, tuple[str, str]] = {}
    for ax, (column, label) in zip(axes, _PANELS, strict=True):
        for k, (form, rows) in enumerate(sweep.groupby("form", sort=False)):
            style = "--" if str(form).startswith("balanced") else "-"
            styles[str(form)] = (f"C{k % 10}", style)
            ax.plot(rows["hop_latency"].astype(float) * xscale, rows[column].astype(float) * yscale, style, marker=".",
                    color=f"C{k % 10}", label=str(form))
        notes[column] = mark_coincident(ax)
        ax.set_xlabel(f"hop latency ({xunit})")
        ax.set_ylabel(f"{label} ({yunit})")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        readable_log_ticks(ax)
    handles = []
    for form, (colour, style) in styles.items():
        text = coincidence_label(form, notes)
        if text == form:
            handles.append(Line2D([], [], color=colour, ls=style, marker=".", label=form))
        else:
            handles.append(Line2D([], [], color=colour, ls=(0, (5, 4)), lw=1.5, marker="o", mfc="none", ms=7,
                                  label=text))
    legend_outside(fig, handles, title="scheme")
    if title:
        fig.suptitle(title)
    return fig
