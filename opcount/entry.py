"""The console entry point: interrupts handled before the (slow) imports of the command line.

`main` makes SIGTERM behave like Ctrl-C (a KeyboardInterrupt, so every ``finally`` and every
clean-up of temporary files runs), then imports and runs `opcount.cli`. Ctrl-C or SIGTERM at any
moment, also during the imports of the first second, ends with the one line
``opcount: interrupted`` and exit status 130 (SIGINT) or 143 (SIGTERM), the shell's
128 + signal number. This module imports nothing heavy (``opcount/__init__`` loads the API lazily).
"""

from __future__ import annotations

from .interrupts import install_handlers, interrupted

__all__ = ["main"]


def main() -> None:
    install_handlers()
    try:
        from .cli import main as run  # the slow imports: an interrupt here ends in the same line
    except KeyboardInterrupt:
        interrupted()
    run()  # installs the same handlers again (harmless) and ends an interrupted run the same way
