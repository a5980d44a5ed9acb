"""The console entry point: interrupts handled before the (slow) imports of the command line.

`main` makes SIGTERM behave like Ctrl-C (a KeyboardInterrupt, so every ``finally`` and every
clean-up of temporary files runs), then imports and runs `opcount.cli`. Ctrl-C or SIGTERM at any
moment, also during the imports of the first second, ends with the one line
``opcount: interrupted`` and exit status 130 (SIGINT) or 143 (SIGTERM), the shell's
128 + signal number. This module imports nothing heavy (``opcount/__init__`` loads the API lazily).
"""

from __future__ import annotations

import signal
import sys

__all__ = ["main", "interrupted", "install_handlers"]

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
    """Print the one line and exit with 128 + the signal number."""
    try:
        sys.stderr.write("opcount: interrupted\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    sys.exit(128 + _received[0])


def main() -> None:
    install_handlers()
    try:
        from .cli import cli

        cli()
    except KeyboardInterrupt:
        interrupted()
