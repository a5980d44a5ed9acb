"""All outputs or none: files staged and renamed together, folders swapped in whole.

Every file opcount writes goes through an `OutputSet`: each output is written in full to a
temporary file in its target's folder, and only when every one of them has been written are
they renamed over their targets, one after another with SIGINT and SIGTERM held back (so an
interrupt cannot fall between two renames) and with the target folders locked (``flock``
on the folder itself, so two runs writing into one folder commit one after the other, never
interleaved). A failure or an interrupt before that removes every temporary file and leaves
every existing file as it was. The CLI opens one set per command (`opcount.export.write_atomic`
joins the set that is open, or makes its own for one file).

A folder (`opcount generate --out`) is replaced by `replace_folder`: the new tree is built in a
temporary folder beside the target and swapped in with one ``renameat2(RENAME_EXCHANGE)`` on
Linux, or else two renames recorded in a marker file (``.opcount-<name>.swap``) that the next run
into that folder reads to finish the swap. Readers therefore see the old tree or the new one,
never a mix.

Temporary names are ``.opcount-<name>.<pid>.<random>.tmp``: a later run into the same folder
removes those whose process is gone (`remove_leftovers`), e.g. after a ``kill -9``.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import json
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from pathlib import Path

from .errors import InvalidInputError
from .paths import check_writable

__all__ = ["OutputSet", "current_outputs", "replace_folder", "remove_leftovers", "folder_lock", "held_signals",
           "temp_prefix"]

_LEFTOVER = re.compile(r"^\.opcount-.*\.(\d+)\.[A-Za-z0-9_]{8}\.tmp$")
_current: ContextVar[OutputSet | None] = ContextVar("opcount_outputs", default=None)


def temp_prefix(name: str) -> str:
    """The start of a temporary name for target `name` (the random part and ``.tmp`` follow)."""
    # Short enough that a legal 255-byte name still leaves room (40 characters, 4 bytes each at most).
    return f".opcount-{name[:40]}.{os.getpid()}."


def current_outputs() -> OutputSet | None:
    """The `OutputSet` open in this context, if any."""
    return _current.get()


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def folder_lock(folders) -> Iterator[None]:
    """An exclusive ``flock`` on each folder (in a fixed order, so two holders cannot deadlock);
    waits for another opcount run to finish its commit. A folder that cannot be opened is not locked."""
    import fcntl

    fds = []
    try:
        for folder in sorted({os.path.realpath(f) for f in folders}):
            try:
                fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
            except OSError:
                continue
            fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in reversed(fds):
            os.close(fd)  # closing releases the lock


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def remove_leftovers(folder: str | Path) -> list[str]:
    """Remove the temporary files and folders of opcount runs that ended without cleaning up
    (killed); returns their names. Temporaries of live runs stay."""
    gone = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return gone
    for entry in entries:
        match = _LEFTOVER.match(entry.name)
        if match is None or _alive(int(match.group(1))):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            gone.append(entry.name)
        except OSError:
            pass
    return gone


class OutputSet:
    """Files to write together: `write` stages each in full, leaving the commit (every rename) to the
    end of the ``with`` block; an exception in the block (any, also KeyboardInterrupt) discards them all.

    >>> with OutputSet() as outputs:                 # doctest: +SKIP
    ...     outputs.write("table.csv", text)
    ...     outputs.write("figure.svg", svg)       # a full disk here: table.csv is untouched
    """

    def __init__(self) -> None:
        self._staged: dict[Path, str] = {}  # target -> its temporary file
        self._token = None

    def __enter__(self) -> OutputSet:
        self._token = _current.set(self)
        return self

    def __exit__(self, kind, exc, tb) -> None:
        _current.reset(self._token)
        if kind is None:
            self.commit()
        else:
            self.discard()

    @property
    def targets(self) -> list[Path]:
        return list(self._staged)

    def write(self, path: str | Path, data: str | bytes) -> Path:
        """Stage `data` for `path` (checked with `paths.check_writable`); returns the target.
        An existing target keeps its permission bits; a new one gets 0644."""
        given = path
        target = check_writable(path)
        remove_leftovers(target.parent)
        mode = "wb" if isinstance(data, bytes) else "w"
        tmp = None
        try:
            perms = target.stat().st_mode & 0o7777 if target.exists() else 0o644
            fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=temp_prefix(target.name), suffix=".tmp")
            with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as fh:
                fh.write(data)
            os.chmod(tmp, perms)
        except BaseException as exc:
            _unlink(tmp)
            if isinstance(exc, OSError):
                raise InvalidInputError(f"cannot write {given}: {exc.strerror or exc}") from None
            raise
        _unlink(self._staged.pop(target, None))  # written twice: the last one counts
        self._staged[target] = tmp
        return target

    def commit(self) -> None:
        """Rename every staged file over its target (SIGINT/SIGTERM held, folders locked)."""
        try:
            with folder_lock(t.parent for t in self._staged), held_signals():
                for target in list(self._staged):
                    try:
                        os.replace(self._staged[target], target)
                    except OSError as exc:
                        raise InvalidInputError(f"cannot write {target}: {exc.strerror or exc}") from None
                    del self._staged[target]
        finally:
            self.discard()

    def discard(self) -> None:
        """Remove every staged file; the targets stay as they were."""
        for tmp in self._staged.values():
            _unlink(tmp)
        self._staged.clear()


def _unlink(path) -> None:
    if path is not None:
        with contextlib.suppress(OSError):
            os.unlink(path)


# -- folders ------------------------------------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _libc():
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


def exchange(a: str | Path, b: str | Path) -> None:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); OSError(ENOSYS) where
    the platform or the file system has no such call."""
    libc = _libc() if os.uname().sysname == "Linux" else None
    func = getattr(libc, "renameat2", None) if libc is not None else None
    if func is None:
        raise OSError(errno.ENOSYS, "no renameat2")
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if func(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code), str(a))


def _marker(target: Path) -> Path:
    return target.parent / f".opcount-{target.name[:40]}.swap"


def repair_swap(target: Path) -> None:
    """Finish a swap of `target` that a killed run left half done (see the module docstring)."""
    marker = _marker(target)
    try:
        record = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if record.get("target") != target.name:  # the marker of another folder sharing a 40-character prefix
        return
    new, old = target.parent / record["new"], target.parent / record["old"]
    if not os.path.lexists(target):  # stopped between the two renames: the new tree is complete
        if os.path.isdir(new):
            os.rename(new, target)
        elif os.path.isdir(old):
            os.rename(old, target)
    for left in (new, old):
        if os.path.isdir(left) and not os.path.islink(left):
            shutil.rmtree(left, ignore_errors=True)
    marker.unlink(missing_ok=True)


def replace_folder(target: str | Path, fill: Callable[[Path, Path | None], None], mode: int = 0o755) -> Path:
    """Build a new tree with ``fill(staging, current)`` and swap it in for folder `target` whole.

    `fill` writes into the empty folder `staging`; `current` is the existing `target` (None when
    there is none) as it is under the lock, for `fill` to check and to carry over what it keeps.
    The parent folder is locked from the repair of earlier leftovers to the end of the swap, so a
    concurrent run waits and then sees this run's result. An exception (also KeyboardInterrupt) in
    `fill` or in the swap leaves `target` as it was and removes the staging folder.
    """
    target = Path(os.path.realpath(target))
    parent = target.parent
    try:
        inside = os.path.realpath(os.getcwd()) == str(target)
    except OSError:
        inside = False
    with folder_lock([parent]):
        repair_swap(target)
        remove_leftovers(parent)
        staging = Path(tempfile.mkdtemp(dir=parent, prefix=temp_prefix(target.name), suffix=".tmp"))
        try:
            current = target if os.path.isdir(target) else None
            fill(staging, current)
            os.chmod(staging, stat_mode(current) if current is not None else mode)
            with held_signals():
                _swap(staging, target, current is not None)
        finally:
            if os.path.isdir(staging):
                shutil.rmtree(staging, ignore_errors=True)  # after the swap: the old tree
            if inside:  # the working folder was the old tree: follow the name
                with contextlib.suppress(OSError):
                    os.chdir(target)
    return target


def stat_mode(path: Path) -> int:
    return os.stat(path).st_mode & 0o7777


def _swap(staging: Path, target: Path, exists: bool) -> None:
    if not exists:
        os.rename(staging, target)
        return
    try:
        exchange(staging, target)
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise
    # Two renames; the marker lets the next run finish if this one is killed in between.
    old = target.parent / (temp_prefix(target.name) + "old" + os.urandom(4).hex()[:5] + ".tmp")
    marker = _marker(target)
    marker.write_text(json.dumps({"target": target.name, "new": staging.name, "old": old.name}), encoding="utf-8")
    try:
        os.rename(target, old)
        os.rename(staging, target)
    except BaseException:
        repair_swap(target)  # roll forward or back: never leave no folder
        raise
    shutil.rmtree(old, ignore_errors=True)
    marker.unlink(missing_ok=True)
