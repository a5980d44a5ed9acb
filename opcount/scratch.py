"""opcount's own scratch files: their names, which no user file has, and whether their run lives.

Every temporary file, staging folder, writability probe and commit record opcount makes is named

    .~opcount.<pid>.<start>.<random>.<check>.<kind>[.<target name>]

where `pid` and `start` identify the run (the process id and its start time in clock ticks since
boot, from ``/proc/<pid>/stat``; 0 where unknown), `random` is 12 hex digits, `check` is 8 hex
digits of a SHA-256 of the other fields, and `kind` says what it is (`KINDS`). A name is
recognized only when the check matches: a user's ``.opcount-mine.txt`` or ``.~opcount.1.2.x.tmp``
is never taken for one. A scratch file is stale when its run has ended: no process with that pid,
or one started at another time (the pid was reused).
"""

from __future__ import annotations

import hashlib
import os
import re
import secrets
from dataclasses import dataclass

__all__ = ["KINDS", "Scratch", "scratch_name", "parse_scratch", "run_alive", "this_run"]

#: tmp: a staged file; stage: a folder being built; old: a replaced folder set aside; probe: a
#: writability probe; rec: a commit's record; swap: a folder swap's record.
KINDS = ("tmp", "stage", "old", "probe", "rec", "swap")

_PREFIX = ".~opcount."
_NAME = re.compile(r"\.~opcount\.(\d{1,10})\.(\d{1,20})\.([0-9a-f]{12})\.([0-9a-f]{8})\.([a-z]{1,5})(?:\.(.*))?",
                   re.DOTALL)
_TAIL_BYTES = 120  # what of the target's name is kept: the whole name stays under 255 bytes


@dataclass(frozen=True)
class Scratch:
    """A parsed scratch name: the run that made it, and what it is."""

    pid: int
    start: int
    kind: str
    tail: str  # the target's name (shortened), or ""

    def stale(self) -> bool:
        """Whether the run that made it has ended."""
        return not run_alive(self.pid, self.start)

    def ours(self) -> bool:
        """Whether this very process made it."""
        return (self.pid, self.start) == this_run()


def _check(pid: int, start: int, rand: str, kind: str) -> str:
    return hashlib.sha256(f"opcount-scratch/{pid}/{start}/{rand}/{kind}".encode()).hexdigest()[:8]


def _stat_fields(pid: int) -> list[bytes]:
    """Fields 3.. of ``/proc/<pid>/stat`` (after the command name), [] where it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return []


def process_start(pid: int) -> int:
    """The start time of process `pid` (clock ticks since boot), 0 where it cannot be read."""
    fields = _stat_fields(pid)
    try:
        return int(fields[19])  # field 22 of stat(5); fields[0] is field 3
    except (IndexError, ValueError):
        return 0


_this: list[tuple[int, int]] = []


def this_run() -> tuple[int, int]:
    """(pid, start) of this process (recomputed after a fork)."""
    if not _this or _this[0][0] != os.getpid():
        _this[:] = [(os.getpid(), process_start(os.getpid()))]
    return _this[0]


def run_alive(pid: int, start: int) -> bool:
    """Whether the run (pid, start) still lives; another user's process counts as alive."""
    if (pid, start) == this_run():
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: someone else's process, alive
        pass
    fields = _stat_fields(pid)
    if fields[:1] in ([b"Z"], [b"X"]):  # ended, not yet reaped by its parent
        return False
    now = int(fields[19]) if len(fields) > 19 and fields[19].isdigit() else 0
    return not (start and now and now != start)  # a different start: the pid was reused


def scratch_name(kind: str, target: str = "") -> str:
    """A new scratch name of this run for `kind`, ending with (a short form of) `target`'s name."""
    if kind not in KINDS:
        raise ValueError(f"unknown scratch kind {kind!r}")
    pid, start = this_run()
    rand = secrets.token_hex(6)
    tail = target[:40]
    while len(tail.encode("utf-8", "surrogateescape")) > _TAIL_BYTES:
        tail = tail[:-1]
    name = f"{_PREFIX}{pid}.{start}.{rand}.{_check(pid, start, rand, kind)}.{kind}"
    return f"{name}.{tail}" if tail else name


def parse_scratch(name: str) -> Scratch | None:
    """The scratch name `name` parsed, or None when it is not one (the check must match)."""
    if not name.startswith(_PREFIX):
        return None
    match = _NAME.fullmatch(name)
    if match is None:
        return None
    pid, start, rand, check, kind, tail = match.groups()
    if kind not in KINDS or _check(int(pid), int(start), rand, kind) != check:
        return None
    return Scratch(int(pid), int(start), kind, tail or "")
