"""Checks on output paths before any work: can this file be written and replaced, can this
folder take new files. Used by the exporters and by the all-or-nothing writer (`atomic`)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InvalidInputError

__all__ = ["check_writable", "probe_folder"]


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


def probe_folder(folder: str | Path) -> None:
    """Create and drop a file in `folder`: os.access does not see read-only mounts or /proc.
    Raises OSError."""
    fd, probe = tempfile.mkstemp(dir=folder, prefix=".opcount-", suffix=".probe")
    os.close(fd)
    os.unlink(probe)
