"""All outputs or none: files staged and renamed together, folders swapped in whole; nothing of the
user's is ever deleted.

Every file opcount writes goes through an `OutputSet`: each output is written in full to a
scratch file (`opcount.scratch`) in its target's folder, and only when every one of them has
been written are they renamed over their targets, with SIGINT and SIGTERM held back and with the
target folders locked (``flock`` on each folder, so two runs writing the same outputs commit one
after the other, never interleaved). Before the first rename a record of the whole set is written
into each target folder (the one of the first folder last: it is the commit point), and removed
after the last. A run killed between two renames (``kill -9``) leaves that record; the next run
into any of those folders finishes the set (every file renamed whose target is still the file
the killed run saw) or, without the commit point, drops it. A failure or an interrupt before the
commit removes every scratch file and leaves every existing file as it was. The CLI opens one
set per command (`opcount.export.write_atomic` joins the set that is open, or makes its own).

A folder (`opcount generate --out`, `opcount report --out`) is replaced by `replace_folder`: the
new tree is built in a staging folder beside the target, the user's files of the old tree are
carried into it (hard links, or copies), and it is swapped in with one
``renameat2(RENAME_EXCHANGE)`` on Linux, or else two renames. A swap record written beside the
folder before the swap holds the manifest: which files of the old tree are opcount's, with their
identity (device, inode, size, mtime) at that moment, and which were carried. After the swap the
old tree is taken apart file by file against the manifest, never recursively: a file of
opcount's, unchanged, is removed; a carried file, unchanged, is removed (the new tree holds it);
anything else (a file saved into the folder during the run, a carried file changed since) is
moved into the new tree (beside opcount's own file of that name as ``<name>.kept`` when the
name is taken by one). A mount point is never entered: one inside the folder refuses the swap
up front, and one that appeared during the run stays in the old tree, which then stays too.
A run killed during a swap leaves its record, and the next run into the same parent folder
finishes the swap or undoes it with the same rules.

Scratch files of runs that ended without cleaning up are removed by `remove_leftovers` (after
the records of those runs are finished): only names that carry opcount's check (`opcount.scratch`)
and a dead run's pid and start time, probes only with a probe's contents, and a staging folder
only when no record names it; a user's ``.opcount-mine.txt`` is never touched.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import fcntl
import json
import os
import shutil
import signal
import stat
import threading
from collections.abc import Callable, Iterable, Iterator
from contextvars import ContextVar
from pathlib import Path

from .errors import InvalidInputError
from .paths import PROBE_TEXT, check_writable, mounts_within
from .scratch import parse_scratch, scratch_name

__all__ = ["OutputSet", "current_outputs", "replace_folder", "remove_leftovers", "folder_lock", "held_signals",
           "hold_signals_to_exit", "check_no_mounts", "exchange", "step_hook"]

_current: ContextVar[OutputSet | None] = ContextVar("opcount_outputs", default=None)

#: Called with the name of each step of a commit or a swap (tests: to write a file or to die there).
step_hook: Callable[[str], None] | None = None

_RECORD = "opcount-record-1"  # what a record's JSON says it is
_hold_to_exit = [False]


def _step(name: str) -> None:
    if step_hook is not None:
        step_hook(name)


def current_outputs() -> OutputSet | None:
    """The `OutputSet` open in this context, if any."""
    return _current.get()


def hold_signals_to_exit() -> None:
    """In this process a commit ends the run: from a commit on, SIGINT/SIGTERM are ignored until
    the process exits, so a run whose outputs are written ends with its own status, never killed
    by a signal on its way out (called by the command line, not by the Python API)."""
    _hold_to_exit[0] = True


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (main thread only; elsewhere a no-op); after
    `hold_signals_to_exit`, they are ignored from then on.

    A handler that only notes the signal is installed for the block (a signal mask would not do:
    it holds back only the calling thread's signals, and the kernel hands a signal to the
    process to any thread that does not block it, such as a BLAS worker's); the noted signal is
    raised again when the block ends. A signal ignored before the block stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if handler is not signal.SIG_IGN:
            previous[sig] = signal.SIG_DFL if handler is None else handler
            signal.signal(sig, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_IGN if _hold_to_exit[0] else handler)
        if caught and not _hold_to_exit[0]:
            signal.raise_signal(caught[0])


# -- locks ----------------------------------------------------------------------------------------------

_locks = threading.local()  # realpath -> (fd, depth) of the locks this thread holds


def _held() -> dict[str, list[int]]:
    if not hasattr(_locks, "held"):
        _locks.held = {}
    return _locks.held


@contextlib.contextmanager
def folder_lock(folders: Iterable, wait: bool = True) -> Iterator[bool]:
    """An exclusive ``flock`` on each folder (in a fixed order, so two holders cannot deadlock);
    waits for another opcount run to finish its commit. Re-entrant within a thread. A thread that
    already holds a lock does not wait for more (nor does anyone with ``wait=False``): the block
    then gets False and holds none of the new ones. A folder that cannot be opened is not locked."""
    held = _held()
    mine: list[str] = []
    nested = bool(held) or not wait
    ok = True
    try:
        for folder in sorted({os.path.realpath(f) for f in folders}):
            if folder in held:
                held[folder][1] += 1
                mine.append(folder)
                continue
            try:
                fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
            except OSError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (fcntl.LOCK_NB if nested else 0))
            except BlockingIOError:
                os.close(fd)
                ok = False
                break
            except BaseException:
                os.close(fd)
                raise
            held[folder] = [fd, 1]
            mine.append(folder)
        if not ok:
            for folder in reversed(mine):
                _release(held, folder)
            mine = []
        yield ok
    finally:
        for folder in reversed(mine):
            _release(held, folder)


def _release(held: dict, folder: str) -> None:
    held[folder][1] -= 1
    if held[folder][1] == 0:
        os.close(held.pop(folder)[0])  # closing releases the lock


# -- identities and records ---------------------------------------------------------------------------

def _identity(path) -> list[int] | None:
    """What says a file is still the one seen before: device, inode, size, mtime (None: absent)."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns]


def _same(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and list(a) == list(b))


def _write_new(path: str | Path, data: bytes) -> None:
    """Create `path` (it must not exist) holding `data`."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)


def _write_record(path: Path, record: dict, replace: bool = False) -> None:
    data = json.dumps({"opcount": _RECORD, **record}).encode("utf-8", "surrogateescape")
    if not replace:
        _write_new(path, data)
        return
    tmp = path.parent / scratch_name("tmp", path.name)
    try:
        _write_new(tmp, data)
        os.replace(tmp, path)  # the record is the old one or the new one, never half of either
    finally:
        _unlink(tmp)


def _read_record(path) -> dict | None:
    try:
        with open(path, encoding="utf-8", errors="surrogateescape") as fh:
            record = json.load(fh)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("opcount") == _RECORD else None


def _unlink(path) -> None:
    if path is not None:
        with contextlib.suppress(OSError):
            os.unlink(path)


# -- leftovers of dead runs -----------------------------------------------------------------------------

def remove_leftovers(folder: str | Path, wait: bool = True) -> list[str]:
    """Finish or undo what runs that were killed left in `folder` (their commit and swap records),
    then remove their scratch files; returns the names removed. Nothing of a live run and nothing
    without opcount's scratch name (and, for a probe, a probe's contents) is touched. The folder
    is locked meanwhile; with ``wait=False`` a folder another run holds is left for later."""
    gone: list[str] = []
    with folder_lock([folder], wait=wait) as locked:
        if not locked:
            return gone  # another run is committing here: it tidies up itself
        try:
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError:
            return gone
        stale = [(e, s) for e in entries if (s := parse_scratch(e.name)) is not None and s.stale()]
        for entry, scratch in stale:
            if scratch.kind not in ("rec", "swap"):
                continue
            record = _read_record(entry.path)
            if record is None:  # torn while written (before its commit point): nothing to finish
                if _is_file(entry):
                    _unlink(entry.path)
                    gone.append(entry.name)
            elif (_recover_commit if scratch.kind == "rec" else _recover_swap)(Path(entry.path), record):
                gone.append(entry.name)
        named = _named_by_records(folder)
        for entry, scratch in stale:
            if not os.path.lexists(entry.path) or entry.name in named:
                continue
            if scratch.kind == "tmp" and _is_file(entry) or scratch.kind == "probe" and _is_probe(entry):
                _unlink(entry.path)
            elif scratch.kind == "stage" and entry.is_dir(follow_symlinks=False):
                _remove_unswapped(Path(entry.path), None)
            else:
                continue  # an "old" folder no record names: it may hold the user's files, keep it
            if not os.path.lexists(entry.path):
                gone.append(entry.name)
    return gone


def _is_file(entry) -> bool:
    return entry.is_file(follow_symlinks=False)


def _is_probe(entry) -> bool:
    try:
        with open(entry.path, "rb") as fh:
            text = fh.read(200)
    except OSError:
        return False
    return _is_file(entry) and (text == b"" or text.startswith(PROBE_TEXT.split("{")[0].encode()))


def _named_by_records(folder) -> set[str]:
    """Names that the (live or unfinished) records in `folder` refer to: not to be removed as stale."""
    names: set[str] = set()
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            scratch = parse_scratch(entry.name)
            if scratch is None or scratch.kind not in ("rec", "swap"):
                continue
            record = _read_record(entry.path) or {}
            for key in ("staging", "old"):
                if record.get(key):
                    names.add(record[key])
            for _, tmp, *_ in record.get("entries", ()):
                names.add(os.path.basename(tmp))
    return names


# -- a set of files -----------------------------------------------------------------------------------

class OutputSet:
    """Files to write together: `write` stages each in full, leaving the commit (every rename) to the
    end of the ``with`` block; an exception in the block (any, also KeyboardInterrupt) discards them all.

    >>> with OutputSet() as outputs:                 # doctest: +SKIP
    ...     outputs.write("table.csv", text)
    ...     outputs.write("figure.svg", svg)       # a full disk here: table.csv is untouched
    """

    def __init__(self) -> None:
        self._staged: dict[Path, str] = {}  # target -> its scratch file
        self._tidied: set[str] = set()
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
        folder = os.path.realpath(target.parent)
        if folder not in self._tidied:  # not waiting: the commit tidies again, under the lock
            remove_leftovers(folder, wait=False)
            self._tidied.add(folder)
        if isinstance(data, str):
            data = data.encode("utf-8")
        tmp = None
        try:
            perms = target.stat().st_mode & 0o7777 if target.exists() else 0o644
            tmp = str(target.parent / scratch_name("tmp", target.name))
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as fh:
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
        """Rename every staged file over its target (SIGINT/SIGTERM held, folders locked), behind a
        record that lets the next run finish the set if this one is killed in between."""
        try:
            with held_signals():
                if not self._staged:
                    return
                folders = sorted({os.path.realpath(t.parent) for t in self._staged})
                with folder_lock(folders):
                    for folder in folders:  # a killed run's set on the same files first
                        remove_leftovers(folder)
                    self._commit(folders)
        finally:
            self.discard()

    def _commit(self, folders: list[str]) -> None:
        entries = [[os.path.abspath(target), os.path.abspath(tmp), _identity(target), _identity(tmp)]
                   for target, tmp in self._staged.items()]
        records = [str(Path(f) / scratch_name("rec")) for f in folders]
        record = {"kind": "commit", "records": records, "entries": entries}
        try:
            for path in records[1:]:
                _write_record(Path(path), record)
                _step("commit:prepared")
            _write_record(Path(records[0]), record)  # the commit point
        except OSError as exc:
            for path in records:
                _unlink(path)
            raise InvalidInputError(f"cannot write into {exc.filename or folders[0]}: {exc.strerror or exc}") from None
        _step("commit:recorded")
        for key, (target, tmp, *_) in zip(list(self._staged), entries):
            try:
                os.replace(tmp, target)
            except OSError as exc:
                for path in records:  # the rest is discarded: nothing for a later run to finish
                    _unlink(path)
                raise InvalidInputError(f"cannot write {target}: {exc.strerror or exc}") from None
            del self._staged[key]
            _step("commit:renamed")
        for path in [*records[1:], records[0]]:
            _unlink(path)
        _step("commit:done")

    def discard(self) -> None:
        """Remove every staged file; the targets stay as they were."""
        for tmp in self._staged.values():
            _unlink(tmp)
        self._staged.clear()


def _recover_commit(path: Path, record: dict) -> bool:
    """Finish (past its commit point) or drop a killed run's set; True when its records are gone."""
    records = [Path(p) for p in record.get("records", ())]
    entries = record.get("entries", ())
    path = Path(os.path.realpath(path))  # the records name real folders
    if not records or path not in records:
        return False
    with folder_lock([p.parent for p in records], wait=False) as locked:
        if not locked or not path.exists():
            return False
        primary = _read_record(records[0])
        committed = primary is not None and primary.get("records") == record["records"]
        for target, tmp, before, staged in entries:
            if not _same(_identity(tmp), staged):
                continue  # renamed already (or not this run's file)
            if committed and _same(_identity(target), before):
                os.replace(tmp, target)
            else:  # not committed, or the target was written since: the newer file stays
                _unlink(tmp)
        for other in [*records[1:], records[0]]:
            _unlink(other)
    return True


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


def check_no_mounts(folder: str | Path, shown: str | Path | None = None) -> None:
    """Refuse a folder that is a mount point or holds one: it cannot be swapped, and removing its
    old tree must never reach into another file system (or a bind-mounted folder)."""
    points = mounts_within(folder)
    if not points:
        return
    shown = folder if shown is None else shown
    real = os.path.realpath(folder)
    if points[0] == real:
        raise InvalidInputError(f"cannot replace {shown}: it is a mount point (opcount replaces a folder by "
                                "renaming; nothing was changed)")
    inner = os.path.relpath(points[0], real)
    raise InvalidInputError(f"cannot replace {shown}: {inner} inside it is a mount point (opcount never "
                            "reaches into a mount; unmount it or choose another folder; nothing was changed)")


def replace_folder(target: str | Path, fill: Callable[[Path, Path | None], Iterable[str] | None],
                   mode: int = 0o755) -> Path:
    """Build a new tree with ``fill(staging, current)`` and swap it in for folder `target` whole.

    `fill` writes into the empty folder `staging`; `current` is the existing `target` (None when
    there is none) as it is under the lock, for `fill` to check. `fill` returns the paths (relative
    to `current`, '/'-separated) of the files in `current` that are opcount's and go (replaced or
    stale); everything else in `current` is carried into the new tree. The parent folder is locked
    from the repair of earlier leftovers to the end of the swap, so a concurrent run waits and then
    sees this run's result. An exception (also KeyboardInterrupt) before the swap leaves `target` as
    it was and removes the staging folder. See the module docstring for what happens to the old tree.
    """
    target = Path(os.path.realpath(target))
    parent = target.parent
    try:
        inside = os.path.realpath(os.getcwd()) == str(target)
    except OSError:
        inside = False
    with folder_lock([parent]):
        remove_leftovers(parent)
        current = target if os.path.isdir(target) else None
        if current is not None:
            check_no_mounts(current)
        staging = parent / scratch_name("stage", target.name)
        record_path = parent / scratch_name("swap", target.name)
        record = {"kind": "swap", "phase": "filling", "target": target.name, "staging": staging.name,
                  "old": scratch_name("old", target.name), "old_ino": _identity(current)[1] if current else None}
        _write_record(record_path, record)
        try:
            os.mkdir(staging, 0o700)
            record["staging_ino"] = _identity(staging)[1]
            _step("swap:start")
            ours = {str(p) for p in (fill(staging, current) or ())}
            written = _manifest(staging)
            drop, carried = {}, {}
            if current is not None:
                drop = {rel: _identity(current / rel) for rel in sorted(ours) if os.path.lexists(current / rel)}
                carried = _carry(current, staging, ours, target)
            _step("swap:filled")
            os.chmod(staging, stat_mode(current) if current is not None else mode)
            record.update(phase="ready", drop=drop, carried=carried, written=sorted(written),
                          new=_manifest(staging))
            _write_record(record_path, record, replace=True)
            _step("swap:recorded")
        except BaseException:
            _remove_unswapped(staging, record.get("new"))
            _unlink(record_path)
            raise
        with held_signals():
            try:
                _swap(staging, target, current is not None, parent / record["old"])
            finally:
                _finish_swap(record_path, record)  # settles the old tree; or, if the swap failed, undoes it
        if inside:  # the working folder was the old tree: follow the name
            with contextlib.suppress(OSError):
                os.chdir(target)
    return target


def stat_mode(path: Path) -> int:
    return os.stat(path).st_mode & 0o7777


def _swap(staging: Path, target: Path, exists: bool, old: Path) -> None:
    if not exists:
        os.rename(staging, target)
        _step("swap:swapped")
        return
    try:
        exchange(staging, target)
        _step("swap:swapped")
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise
    # Two renames; the record lets the next run finish if this one is killed in between.
    os.rename(target, old)
    _step("swap:set-aside")
    os.rename(staging, target)
    _step("swap:swapped")


def _finish_swap(record_path: Path, record: dict) -> bool:
    """Bring a swap to its end from whatever state it is in (this run's, or a killed run's):
    swapped: the old tree settled into the new; half swapped: rolled forward; not swapped: the
    staging folder removed. True when nothing is left (the record removed)."""
    parent = record_path.parent
    target, staging, old = (parent / record[k] for k in ("target", "staging", "old"))
    new_ino, old_ino = record.get("staging_ino"), record.get("old_ino")
    ino = lambda p: (_identity(p) or [None, None])[1]  # noqa: E731
    if record.get("phase") != "ready":
        _remove_unswapped(staging, None)
    elif new_ino is not None and ino(target) == new_ino:
        for aside in (staging, old):  # where the old tree went: the staging name or the set-aside one
            if old_ino is not None and ino(aside) == old_ino:
                _settle(aside, target, record)
    elif not os.path.lexists(target) and ino(staging) == new_ino:  # between the two renames
        os.rename(staging, target)
        if old_ino is not None and ino(old) == old_ino:
            _settle(old, target, record)
    elif not os.path.lexists(target) and old_ino is not None and ino(old) == old_ino:
        os.rename(old, target)  # the new tree is gone: the old one back
        _remove_unswapped(staging, record.get("new"))
    elif ino(staging) == new_ino:  # never swapped
        _remove_unswapped(staging, record.get("new"))
    if any(os.path.lexists(p) and ino(p) in (new_ino, old_ino) and p != target for p in (staging, old)):
        return False  # something stays that is not opcount's to remove: the record stays with it
    _unlink(record_path)
    return True


def _recover_swap(path: Path, record: dict) -> bool:
    if record.get("kind") != "swap" or not all(isinstance(record.get(k), str) for k in ("target", "staging", "old")):
        return False
    return _finish_swap(path, record)


def _manifest(root: Path) -> dict[str, list[int] | None]:
    """Every entry below `root` (relative path -> identity; folders too), not crossing devices."""
    out: dict[str, list[int] | None] = {}
    dev = os.lstat(root).st_dev

    def walk(folder: Path, prefix: str) -> None:
        for entry in sorted(os.scandir(folder), key=lambda e: e.name):
            rel = f"{prefix}{entry.name}"
            out[rel] = _identity(entry.path)
            if entry.is_dir(follow_symlinks=False) and out[rel] and out[rel][0] == dev:
                walk(Path(entry.path), rel + "/")

    walk(root, "")
    return out


def _carry(current: Path, staging: Path, ours: set[str], shown: Path) -> dict[str, list[int] | None]:
    """Carry everything of `current` that is not in `ours` into `staging` (hard links, or copies
    where a link is refused; symbolic links as links); returns what was carried, with identities."""
    carried: dict[str, list[int] | None] = {}
    mounts = set(mounts_within(current))
    dev = os.lstat(current).st_dev

    def walk(src: Path, dst: Path, prefix: str) -> None:
        for entry in sorted(os.scandir(src), key=lambda e: e.name):
            rel = f"{prefix}{entry.name}"
            if rel in ours:
                continue
            st = entry.stat(follow_symlinks=False)
            here, there = Path(entry.path), dst / entry.name
            if entry.path in mounts or st.st_dev != dev:
                raise InvalidInputError(f"cannot replace {shown}: {rel} inside it is a mount point "
                                        "(nothing was changed)")
            if stat.S_ISDIR(st.st_mode):
                if not os.path.lexists(there):
                    os.mkdir(there, 0o700)
                elif not there.is_dir() or there.is_symlink():
                    raise InvalidInputError(f"cannot replace {shown}: {rel} is in the way of what opcount "
                                            "writes (nothing was changed)")
                walk(here, there, rel + "/")
                os.chmod(there, stat.S_IMODE(st.st_mode))
                continue
            if os.path.lexists(there):
                raise InvalidInputError(f"cannot replace {shown}: {rel} is in the way of what opcount writes "
                                        "(nothing was changed)")
            _link_or_copy(here, there, st)
            carried[rel] = _identity(here)

    walk(current, staging, "")
    return carried


def _link_or_copy(src: Path, dst: Path, st: os.stat_result) -> None:
    if stat.S_ISLNK(st.st_mode):
        os.symlink(os.readlink(src), dst)
        return
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        if not stat.S_ISREG(st.st_mode):
            raise
        shutil.copy2(src, dst, follow_symlinks=False)


def _remove_unswapped(staging: Path, manifest: dict | None) -> None:
    """Remove a staging folder that never went live: only what the manifest lists with the same
    identity (with no manifest, a folder of a run killed while filling it: files, links and
    folders of its own device). Never a mount point; whatever else is found stays."""
    try:
        dev = os.lstat(staging).st_dev
    except OSError:
        return
    if not os.path.isdir(staging) or os.path.islink(staging):
        return
    mounts = set(mounts_within(staging))

    def walk(folder: Path, prefix: str) -> None:
        for entry in list(os.scandir(folder)):
            rel = f"{prefix}{entry.name}"
            ident = _identity(entry.path)
            if ident is None or ident[0] != dev or entry.path in mounts:
                continue
            if manifest is not None and not (rel in manifest and _same_file(ident, manifest[rel])):
                continue
            if entry.is_dir(follow_symlinks=False):
                walk(Path(entry.path), rel + "/")
                with contextlib.suppress(OSError):
                    os.rmdir(entry.path)
            else:
                _unlink(entry.path)

    walk(staging, "")
    with contextlib.suppress(OSError):
        os.rmdir(staging)


def _same_file(a, b) -> bool:
    """Same device and inode (a folder's size and mtime change as its entries do)."""
    return a is not None and b is not None and list(a[:2]) == list(b[:2])


def _settle(old_root: Path, new_root: Path, record: dict) -> None:
    """Take the old tree apart after the swap, against the manifest (see the module docstring)."""
    drop, carried, written = record.get("drop", {}), record.get("carried", {}), set(record.get("written", ()))
    try:
        dev = os.lstat(old_root).st_dev
    except OSError:
        return
    mounts = set(mounts_within(old_root))

    def walk(old_dir: Path, new_dir: Path, prefix: str) -> None:
        for entry in sorted(os.scandir(old_dir), key=lambda e: e.name):
            rel = f"{prefix}{entry.name}"
            old, new = Path(entry.path), new_dir / entry.name
            ident = _identity(old)
            if ident is None or ident[0] != dev or entry.path in mounts:
                continue  # never into another file system or a mount: it stays where it is
            if entry.is_dir(follow_symlinks=False):
                if new.is_dir() and not new.is_symlink():
                    walk(old, new, rel + "/")
                    with contextlib.suppress(OSError):
                        os.rmdir(old)  # only when empty
                    continue
            elif (rel in drop and _same(ident, drop[rel])) or (rel in carried and _same(ident, carried[rel])):
                _unlink(old)  # opcount's, or a copy of it is in the new tree: nothing is lost
                continue
            _step("swap:settle")
            _move_in(old, new, rel in carried and rel not in written)
        _step("swap:settled-folder")

    walk(old_root, new_root, "")
    with contextlib.suppress(OSError):
        os.rmdir(old_root)


def _move_in(old: Path, new: Path, stale_carry: bool) -> None:
    """Move a file of the user's found in the old tree into the new one."""
    try:
        if not os.path.lexists(new):
            os.rename(old, new)
            return
        if os.path.samefile(old, new) and not old.is_dir():
            os.unlink(old)  # the same file under both names (a carried hard link)
            return
        if stale_carry and not new.is_dir():
            os.replace(old, new)  # the user's latest beats the copy carried at the start of the run
            return
        for k in range(1, 1000):
            kept = new.with_name(new.name + (".kept" if k == 1 else f".kept-{k}"))
            if not os.path.lexists(kept):
                os.rename(old, kept)
                return
    except OSError:
        pass  # it stays in the old tree, which then stays too
