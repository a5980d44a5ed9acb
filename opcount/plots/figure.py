"""What every figure shares: a pyplot-free Agg figure, the plot-file check, the atomic save,
and the helpers that keep a figure readable.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, never through pyplot,
so no global matplotlib state changes. The file format comes from the suffix.

* `minmax_indices`: at most a few thousand points per line, keeping every bucket's extremes.
* `mark_coincident`: lines drawn on top of each other are restyled (dashed, hollow markers) so
  both show, and reported so the legend can say "identical to X".
* `legend_outside`: one legend right of all axes, so it never covers data.
* `readable_log_ticks`: a log axis that spans less than a decade gets a few plain labels, not
  a crowd of overlapping minor-tick labels.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..arguments import path_argument
from ..errors import InvalidInputError, shown
from ..export import check_writable, write_atomic

__all__ = ["PLOT_FORMATS", "MAX_POINTS", "check_plot_path", "new_figure", "figure_bytes", "save_figure",
           "minmax_indices", "mark_coincident", "coincidence_label", "legend_outside", "readable_log_ticks"]

PLOT_FORMATS = ("png", "svg", "pdf")

#: The most points a long time series puts on one line (a figure is ~1500 pixels wide).
MAX_POINTS = 2000

#: Dash patterns and markers for the 2nd, 3rd, ... line of a group that coincide.
_OVER_STYLES = (((0, (5, 4)), "o"), ((0, (1.5, 2.5)), "s"), ((0, (8, 3, 2, 3)), "D"), ((0, (3, 6)), "^"))


def check_plot_path(path: str | Path) -> Path:
    """`path` if it ends in .png, .svg or .pdf and can be written, else `InvalidInputError`
    (called before any work is done)."""
    path_argument("path", path)
    if Path(path).suffix.lower().lstrip(".") not in PLOT_FORMATS:
        raise InvalidInputError(f"plot file {path}: use a .png, .svg or .pdf name")
    return check_writable(path)


def new_figure(width: float, height: float, **kwargs):
    """A matplotlib Figure with an Agg canvas attached (inches)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), **kwargs)
    FigureCanvasAgg(fig)
    return fig


def figure_bytes(fig, fmt: str = "png", dpi: int = 120) -> bytes:
    """`fig` rendered as a PNG, SVG or PDF file's contents."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Render `fig` in the format of `path`'s suffix and write it atomically; returns the path."""
    if not hasattr(fig, "savefig"):
        raise InvalidInputError(f"fig must be a matplotlib Figure, got {type(fig).__name__} {shown(fig)}")
    path = check_plot_path(path)
    return write_atomic(path, figure_bytes(fig, path.suffix.lower().lstrip("."), dpi))


def minmax_indices(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Sorted indices of at most `max_points` samples of `y` that draw like all of it: `y` is cut
    into ``max_points // 2`` runs of consecutive samples and each run keeps its smallest and its
    largest value (NaN ignored), plus the first and last sample. Short inputs come back whole."""
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n <= max(max_points, 4):
        return np.arange(n)
    buckets = max(1, (max_points - 2) // 2)
    width = -(-n // buckets)
    padded = np.concatenate([y, np.full(buckets * width - n, np.nan)]).reshape(buckets, width)
    low = np.where(np.isnan(padded), np.inf, padded).argmin(axis=1)
    high = np.where(np.isnan(padded), -np.inf, padded).argmax(axis=1)
    offsets = np.arange(buckets) * width
    keep = np.concatenate([[0, n - 1], offsets + low, offsets + high])
    return np.unique(np.clip(keep, 0, n - 1))


def _same_line(a, b, rtol: float) -> bool:
    xa, xb = np.asarray(a.get_xdata(), float), np.asarray(b.get_xdata(), float)
    ya, yb = np.asarray(a.get_ydata(), float), np.asarray(b.get_ydata(), float)
    if xa.shape != xb.shape or ya.shape != yb.shape or not len(ya):
        return False
    if not np.allclose(xa, xb, rtol=1e-9, atol=0.0, equal_nan=True):
        return False
    finite = np.isfinite(ya) | np.isfinite(yb)
    scale = float(np.nanmax(np.abs(np.concatenate([ya[finite], yb[finite]])), initial=0.0))
    return bool(np.allclose(ya, yb, rtol=rtol, atol=rtol * scale, equal_nan=True))


def mark_coincident(ax, rtol: float = 1e-6, labels=None) -> dict[str, str]:
    """Find lines of `ax` whose data agree with an earlier line's to `rtol` (relative to the
    larger curve's peak) and restyle each later one (dashed over the first, hollow bigger markers,
    drawn on top) so both colours show. Only lines with a label in `labels` are compared (default:
    every labelled line). Returns {label of the later line: label of the first}."""
    lines = [ln for ln in ax.get_lines() if not str(ln.get_label()).startswith("_")
             and (labels is None or ln.get_label() in labels)]
    found: dict[str, str] = {}
    groups: dict[int, int] = {}  # index of a first line -> how many lines already drawn over it
    for i, b in enumerate(lines):
        for k, a in enumerate(lines[:i]):
            if a.get_label() in found or not _same_line(a, b, rtol):
                continue
            depth = groups.get(k, 0)
            dash, marker = _OVER_STYLES[depth % len(_OVER_STYLES)]
            groups[k] = depth + 1
            b.set_linestyle(dash)
            b.set_linewidth(max(a.get_linewidth(), 1.5))
            if b.get_marker() not in (None, "None", "", " "):
                b.set_marker(marker)
                b.set_markerfacecolor("none")
                b.set_markeredgewidth(1.4)
                b.set_markersize(a.get_markersize() * (1.5 + 0.4 * depth))
            b.set_zorder(a.get_zorder() + 1 + depth)
            found[str(b.get_label())] = str(a.get_label())
            break
    return found


def coincidence_label(label: str, notes: dict[str, dict[str, str]]) -> str:
    """`label` with "(identical to X)" when `notes` (panel name -> `mark_coincident` result) says
    so: unqualified if it holds on every panel, else naming the panels where it does."""
    where = {panel: found[label] for panel, found in notes.items() if label in found}
    if not where:
        return label
    others = set(where.values())
    if len(where) == len(notes) and len(others) == 1:
        return f"{label} (identical to {others.pop()})"
    return f"{label} (" + "; ".join(f"= {other} in {panel}" for panel, other in where.items()) + ")"


def legend_outside(fig, handles, labels=None, title: str | None = None, ncol: int = 1, where: str = "right"):
    """One figure legend outside every axes (right or below; needs a constrained layout)."""
    loc = "outside right upper" if where == "right" else "outside lower center"
    kwargs = {} if labels is None else {"labels": labels}
    return fig.legend(handles=handles, loc=loc, fontsize="small", title=title, ncol=ncol, **kwargs)


def readable_log_ticks(ax, axis: str = "y") -> None:
    """Tick labels on a log axis that never crowd: under a decade, a handful of plain values;
    up to three decades, 1, 2 and 5 times each power of ten; wider, only the decades."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, MaxNLocator, NullFormatter, NullLocator

    which = ax.yaxis if axis == "y" else ax.xaxis
    lo, hi = sorted(ax.get_ylim() if axis == "y" else ax.get_xlim())
    if lo <= 0 or hi <= 0 or which.get_scale() != "log":
        return
    decades = np.log10(hi / lo)
    which.set_minor_formatter(NullFormatter())
    if decades < 1:
        which.set_major_locator(MaxNLocator(nbins=4, min_n_ticks=2))
        which.set_major_formatter(_short_number)
    elif decades <= 3:
        which.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        which.set_major_formatter(_short_number)
    else:
        which.set_major_locator(LogLocator(base=10, numticks=10))
        which.set_major_formatter(LogFormatterSciNotation())
        which.set_minor_locator(NullLocator())  # 8 unlabelled ticks a decade over many decades only cost time


def _short_number(value, _pos=None) -> str:
    """1000 as "1000", 2e-05 as "2e-05": plain where plain is short."""
    return f"{value:.4g}" if 1e-3 <= abs(value) < 1e5 else f"{value:.3g}"
