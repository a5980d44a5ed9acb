"""Writing a report folder: the document and its figures, staged and renamed into place.

Folder rules as `opcount generate`'s (`codegen.perjoint.check_output_folder`): a new folder, or
an empty one, or with `force` any folder. The folder is replaced whole, as `generate` replaces
its folder (`opcount.atomic.replace_folder`): the report is written into a staging folder beside
it, the user's files are carried in, and the two are swapped in one step, so the folder is
entirely the old report or entirely the new one, also after ``kill -9`` (the next run finishes
the swap). Only the report's own files are replaced (a folder or a link where one should go is
refused before anything is written); the old tree is taken apart against its manifest, never
recursively, and a file saved into the folder during the run is moved into the new one.
"""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path

from ..arguments import flag, instance, path_argument
from ..atomic import replace_folder
from ..codegen.perjoint import check_output_folder
from ..errors import InvalidInputError, shown
from .document import Report
from .render import DOCUMENT_NAMES, REPORT_FORMATS, render

__all__ = ["check_report_folder", "report_files", "write_report"]


def check_report_folder(out, force: bool = False) -> Path:
    """Refuse, before any work, a folder the report could not be written into (see the module)."""
    return check_output_folder(out, force)


def report_files(report: Report, fmt: str) -> dict[str, bytes]:
    """Relative path -> contents of every file of the report in `fmt`."""
    instance("report", report, Report, "from opcount.report.build_report")
    if not isinstance(fmt, str) or fmt not in REPORT_FORMATS:
        raise InvalidInputError(f"unknown report format (fmt) {shown(fmt)}; choose from {', '.join(REPORT_FORMATS)}")
    return {DOCUMENT_NAMES[fmt]: render(report, fmt).encode("utf-8"), **report.files}


def write_report(report: Report, out, fmt: str = "markdown", force: bool = False) -> Path:
    """Write `report` as `fmt` into folder `out`; returns the document's path."""
    path_argument("out", out)
    force = flag("force", force)
    files = report_files(report, fmt)
    path = check_output_folder(out, force)

    def fill(staging: Path, current: Path | None) -> list[str]:
        ours = []
        if current is not None:
            check_output_folder(current, force)  # again, under the lock: a concurrent run may have filled it
            ours = _replaced(files, current)
        _stage(files, staging)
        return ours

    try:
        replace_folder(os.path.realpath(path), fill)
    except OSError as exc:
        raise InvalidInputError(f"cannot write into {out}: {exc.strerror or exc}") from None
    return path / DOCUMENT_NAMES[fmt]


def _stage(files: dict[str, bytes], folder: Path) -> None:
    for name, data in files.items():
        target = folder / name
        for sub in reversed(target.relative_to(folder).parents[:-1]):
            with contextlib.suppress(FileExistsError):
                os.mkdir(folder / sub, 0o755)
        target.write_bytes(data)
        os.chmod(target, 0o644)


def _replaced(files: dict[str, bytes], path: Path) -> list[str]:
    """The report's files already in `path` (they are replaced); anything else where one of them
    goes (a folder, a link, a device) is refused before anything is written."""
    ours = []
    for name in files:
        for part in [*reversed(Path(name).parents[:-1]), Path(name)]:
            target = path / part
            try:
                mode = os.lstat(target).st_mode
            except FileNotFoundError:
                break
            want_dir = part != Path(name)
            if (want_dir and not stat.S_ISDIR(mode)) or (not want_dir and not stat.S_ISREG(mode)):
                kind = "a folder" if want_dir else "a regular file"
                raise InvalidInputError(f"cannot write {target}: it is in the way (not {kind}); nothing was written")
            if not want_dir:
                ours.append(Path(name).as_posix())
    return ours
