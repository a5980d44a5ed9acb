"""Writing a report folder: the document and its figures, staged and renamed into place.

Folder rules as `opcount generate`'s (`codegen.perjoint.check_output_folder`): a new folder, or
an empty one, or with `force` any folder. A new or empty folder is written by renaming a fully
written temporary folder (made beside it) into place; with `force` into a non-empty folder, every
file is written beside its target and renamed over it, and only the report's own files are
replaced (a folder or a link where one should go is refused before anything is written).
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from pathlib import Path

from ..arguments import flag, instance, path_argument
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
    try:
        if path.is_dir() and any(os.scandir(path)):
            _fill(files, path)
        else:
            _create(files, path)
    except OSError as exc:
        raise InvalidInputError(f"cannot write into {out}: {exc.strerror or exc}") from None
    return path / DOCUMENT_NAMES[fmt]


def _stage(files: dict[str, bytes], folder: Path) -> None:
    for name, data in files.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
        os.chmod(target, 0o644)


def _create(files: dict[str, bytes], path: Path) -> None:
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=".opcount-", suffix=".tmp"))
    try:
        _stage(files, tmp)
        for sub in [tmp, *(p for p in tmp.rglob("*") if p.is_dir())]:
            os.chmod(sub, 0o755)
        os.rename(tmp, path)  # onto a missing or an empty folder: atomic
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _fill(files: dict[str, bytes], path: Path) -> None:
    for name in files:  # every target first: only regular files (or nothing) may be replaced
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
    temps: dict[str, str] = {}
    try:
        for name, data in files.items():
            target = path / name
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, temps[name] = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:40]}.", suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(temps[name], 0o644)
        for name, tmp in temps.items():
            os.replace(tmp, path / name)
    finally:
        for tmp in temps.values():
            if os.path.lexists(tmp):
                os.unlink(tmp)
