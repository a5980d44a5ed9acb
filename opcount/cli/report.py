"""`opcount report`: one document reproducing the paper, its printed numbers beside opcount's."""

from __future__ import annotations

import click

from .options import dof_option
from .render import note, track

__all__ = ["command"]

_FORMATS = ("markdown", "html", "latex")  # = opcount.report.REPORT_FORMATS (imported late: it loads matplotlib)


@click.command("report")
@dof_option(required=False, default="3")
@click.option("--out", "out", type=str, default="opcount-report", show_default=True,
              help="Folder to write: new, or empty (with --force: any; only the report's files are replaced).")
@click.option("--format", "fmt", type=click.Choice(_FORMATS), default="markdown", show_default=True,
              help="markdown (report.md, linked PNGs), html (one self-contained report.html) or latex (report.tex).")
@click.option("--force", is_flag=True, help="Write into an existing, non-empty folder.")
def command(dof, out, fmt, force):
    """Reproduce the paper in one document: its printed numbers beside opcount's and the physics.

    Tables 1-4, Table 2's eta_d and Eq. 3, printed beside opcount's counts and the physically
    correct ones, with a status per row, and the figures (sweep, eta_d, fit, closed loop under
    both accountings, timing), each naming the command that redraws it."""
    from ..report import build_report, check_report_folder, write_report

    check_report_folder(out, force)  # before half a minute of work
    report = build_report(dof, progress=track)
    path = write_report(report, out, fmt, force)
    statuses = [s for t in report.tables() for s in t.statuses()]
    differs = sum(s.startswith("differs") for s in statuses)
    note(f"wrote {path} and {len(report.files)} figures "
         f"({len(statuses) - differs} rows match the paper, {differs} differ)")
