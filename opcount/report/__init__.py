"""Stage 9, report: one document reproducing the paper, its printed numbers beside opcount's.

Above plots and simulation (it uses every stage before it), below the CLI; no click, no rich:
progress goes through a callback, as elsewhere in the core.

    from opcount.report import build_report, write_report
    report = build_report(3)                       # computes everything (about half a minute)
    write_report(report, "out/", "markdown")       # out/report.md and out/figures/*.png
"""

from .content import build_report
from .document import Figure, Math, Report, Section, Table
from .render import DOCUMENT_NAMES, REPORT_FORMATS, render
from .write import check_report_folder, report_files, write_report

__all__ = ["build_report", "write_report", "check_report_folder", "report_files", "render", "REPORT_FORMATS",
           "DOCUMENT_NAMES", "Report", "Section", "Table", "Figure", "Math"]
