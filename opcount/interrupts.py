"""Ctrl-C and SIGTERM as one KeyboardInterrupt, and the one line that ends an interrupted run.

Used by the console entry point (`opcount.entry`, before the slow imports) and by the command
line itself; it imports nothing of opcount, so any stage may rely on it.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys

__all__ = ["interrupted", "install_handlers"]

_received = [signal.SIGINT]


def _on_signal(signum, frame):
    _received[0] = signum
    for sig in (signal.SIGINT, signal.SIGTERM):  # a second Ctrl-C must not cut the clean-up short
        signal.signal(sig, signal.SIG_IGN)
    raise KeyboardInterrupt


def install_handlers() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt (a signal ignored at start, e.g. under nohup, stays ignored)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _on_signal)


def interrupted() -> None:
    """Print the one line and exit with 128 + the signal number.

    Called once the interrupt has unwound every ``finally`` (temporary files are gone by then).
    The exit handlers (build folders' finalizers) are run here and the process then ends with
    ``os._exit``: a plain ``sys.exit`` could still be turned into the interpreter's own exit by
    SIGINT if a KeyboardInterrupt surfaced again while the interpreter shut down."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (OSError, ValueError):  # not the main thread
            pass
    try:
        sys.stderr.write("opcount: interrupted\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001 - nothing may stop the exit now
        pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(128 + _received[0])
