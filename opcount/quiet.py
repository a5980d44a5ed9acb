"""Silence a library's own writes to the C-level stdout and stderr.

Some solvers (scipy's HiGHS) print from C straight to file descriptors 1 and 2, behind
Python's `sys.stdout`: a redirect of `sys.stdout` does not catch that, and the text would land
in the middle of a JSON document on stdout. `captured_fds` points both descriptors at a
temporary file for the duration of a call and restores them afterwards.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile

__all__ = ["captured_fds"]


@contextlib.contextmanager
def captured_fds():
    """Within the block, whatever is written to fd 1 or fd 2 goes to a temporary file.

    Yields a list that receives the captured text (decoded, errors replaced) when the block
    ends. Python's own streams are flushed before and after, so nothing written before the
    block is lost or reordered. A descriptor that is closed is left alone.
    """
    captured: list[str] = []
    saved = []
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with tempfile.TemporaryFile() as sink:
        try:
            for fd in (1, 2):
                try:
                    saved.append((fd, os.dup(fd)))
                except OSError:  # closed descriptor: nothing to protect
                    continue
                os.dup2(sink.fileno(), fd)
            yield captured
        finally:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", "replace"))
