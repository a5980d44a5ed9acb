"""Table exports (Markdown, CSV, JSON) and atomic file writing.

Markdown and CSV both read one DataFrame; JSON documents are built from exact
Python numbers so integers beyond 2**64 survive.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from .errors import InvalidInputError

__all__ = ["FORMATS", "format_cell", "to_markdown", "to_csv", "to_json", "write_atomic", "check_writable",
           "check_distinct_outputs", "probe_folder"]

FORMATS = ("table", "markdown", "csv", "json")


def _clean(value):
    """JSON cannot hold NaN or infinity: they become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (list, dict)):
        return _clean(value.item())
    return value


def to_json(document: Mapping) -> str:
    return json.dumps(_clean(dict(document)), indent=2) + "\n"


def format_cell(value) -> str:
    """How a table cell prints: None as a dash, floats to 4 significant digits."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)


def to_markdown(frame: pd.DataFrame, summary: Mapping | None = None, notes=()) -> str:
    """A GitHub Markdown table, then the summary as a two-column table."""
    text = frame.map(format_cell).to_markdown(index=False, disable_numparse=True) + "\n"
    if summary:
        rows = pd.DataFrame({"quantity": list(summary), "value": [format_cell(v) for v in summary.values()]})
        text += "\n" + rows.to_markdown(index=False, disable_numparse=True) + "\n"
    for note in notes:
        text += f"\n> note: {note}\n"
    return text


def to_csv(frame: pd.DataFrame, summary: Mapping | None = None, notes=()) -> str:
    """CSV of `frame`; the summary and notes lead as ``# key: value`` comment lines
    (``pandas.read_csv(path, comment="#")`` reads the table back)."""
    buf = io.StringIO()
    for key, value in (summary or {}).items():
        buf.write(f"# {key}: {value}\n")
    for note in notes:
        buf.write(f"# note: {note}\n")
    frame.to_csv(buf, index=False)
    return buf.getvalue()


def check_writable(path: str | Path) -> Path:
    """Fail early, before any work, if `path` cannot be written; return the file to replace.

    A symlink is followed (the link stays, its target is replaced). Anything that exists and is
    not a regular file (a folder, a device such as /dev/null, a pipe) is refused: replacing it by
    rename would destroy it.
    """
    text = os.fspath(path)
    if not text.strip():
        raise InvalidInputError("no file name given")
    given = Path(text)
    try:
        path = Path(os.path.realpath(given)) if given.is_symlink() else given
        if path.is_symlink():  # realpath stops at a loop of links
            raise InvalidInputError(f"cannot write {given}: a loop of symbolic links")
        parent = path.parent if str(path.parent) else Path(".")
        if path.is_dir():
            raise InvalidInputError(f"cannot write {given}: it is a directory")
        if text.endswith(("/", os.sep)):
            raise InvalidInputError(f"cannot write {text}: a file name is needed, not a folder")
        if path.exists() and not path.is_file():
            raise InvalidInputError(f"cannot write {given}: not a regular file (opcount replaces only regular files)")
        if parent.exists() and not parent.is_dir():
            raise InvalidInputError(f"cannot write {given}: {parent} is a file, not a folder")
        if not parent.is_dir():
            raise InvalidInputError(f"cannot write {given}: folder {parent} does not exist")
    except OSError as exc:  # a name too long, a loop of links
        raise InvalidInputError(f"cannot write {text[:80]}: {exc.strerror or exc}") from None
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InvalidInputError(f"cannot write {given}: permission denied")
    try:
        probe_folder(parent)
    except OSError as exc:
        raise InvalidInputError(f"cannot write {given}: {exc.strerror or exc}") from None
    return path


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write via a temporary file in the same folder and rename: never a partial file.
    An existing file keeps its permission bits; a new one gets 0644.

    Inside an open `opcount.atomic.OutputSet` the file joins that set (renamed when the set
    commits, with the others); otherwise it is a set of one, committed now."""
    from .atomic import OutputSet, current_outputs

    outputs = current_outputs()
    if outputs is not None:
        return outputs.write(path, data)
    with OutputSet() as own:
        return own.write(path, data)


def check_distinct_outputs(**paths) -> None:
    """Refuse two options naming the same file (the second write would replace the first);
    `paths` maps option names to paths or None. Paths are resolved, so links and hard links count."""
    seen: dict[str, str] = {}  # option name -> resolved path
    for option, path in paths.items():
        if path is None:
            continue
        real = os.path.realpath(path)
        name = "--" + option.replace("_", "-")
        for other, earlier in seen.items():
            both = os.path.exists(real) and os.path.exists(earlier)
            if real == earlier or (both and os.path.samefile(real, earlier)):
                raise InvalidInputError(f"{other} and {name} name the same file {path}")
        seen[name] = real


def probe_folder(folder: str | Path) -> None:
    """Create and drop a file in `folder`: os.access does not see read-only mounts or /proc.
    Raises OSError."""
    fd, probe = tempfile.mkstemp(dir=folder, prefix=".opcount-", suffix=".probe")
    os.close(fd)
    os.unlink(probe)
