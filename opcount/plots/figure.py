"""What every figure shares: a pyplot-free Agg figure, the plot-file check, the atomic save.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, never through pyplot,
so no global matplotlib state changes. The file format comes from the suffix.
"""

from __future__ import annotations

import io
from pathlib import Path

from ..errors import InvalidInputError
from ..export import check_writable, write_atomic

__all__ = ["PLOT_FORMATS", "check_plot_path", "new_figure", "figure_bytes", "save_figure"]

PLOT_FORMATS = ("png", "svg", "pdf")


def check_plot_path(path: str | Path) -> Path:
    """`path` if it ends in .png, .svg or .pdf and can be written, else `InvalidInputError`
    (called before any work is done)."""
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
    path = check_plot_path(path)
    return write_atomic(path, figure_bytes(fig, path.suffix.lower().lstrip("."), dpi))
