"""Checks on output paths before any work: can this file be written and replaced, can this
folder take new files, does a folder hold a mount point. Used by the exporters and by the
all-or-nothing writer (`atomic`)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from .errors import InvalidInputError
from .scratch import scratch_name, this_run

__all__ = ["check_writable", "probe_folder", "PROBE_TEXT", "mounts_within"]

#: What a probe file holds (with its run's pid and start): a stale one is recognized by it too.
PROBE_TEXT = "opcount writability probe {pid} {start}\n"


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
    """Create, write and drop a file in `folder`: os.access does not see read-only mounts or /proc.
    The probe has a scratch name (`opcount.scratch`) and says what it is, so that a run killed
    here leaves a file the next run can tell from the user's. Raises OSError."""
    probe = os.path.join(folder, scratch_name("probe"))
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        pid, start = this_run()
        os.write(fd, PROBE_TEXT.format(pid=pid, start=start).encode())
    finally:
        os.close(fd)
        os.unlink(probe)


def _unescape(field: str) -> str:
    return re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), field)


def mounts_within(folder: str | Path) -> list[str]:
    """Every mount point at or below `folder` (resolved), from ``/proc/self/mountinfo``; where that
    cannot be read, every entry below `folder` on another device (``st_dev``). A bind mount of a
    folder of the same file system has the same ``st_dev``: only the mount table shows it."""
    root = os.path.realpath(folder)
    try:
        with open("/proc/self/mountinfo", encoding="utf-8", errors="surrogateescape") as fh:
            points = [_unescape(line.split()[4]) for line in fh if len(line.split()) > 4]
    except OSError:
        return _other_devices(root)
    inside = root.rstrip("/") + "/"
    return sorted(p for p in points if p == root or p.startswith(inside))


def _other_devices(root: str) -> list[str]:
    try:
        dev = os.lstat(root).st_dev
    except OSError:
        return []
    found, stack = [], [root]
    while stack:
        try:
            entries = list(os.scandir(stack.pop()))
        except OSError:
            continue
        for entry in entries:
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if st.st_dev != dev:
                found.append(entry.path)
            elif entry.is_dir(follow_symlinks=False):
                stack.append(entry.path)
    return sorted(found)
