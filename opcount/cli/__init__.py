"""The `opcount` command: a thin click layer over the Python API."""

from __future__ import annotations

import errno
import os
import sys

import click

from ..atomic import OutputSet
from ..entry import interrupted
from ..errors import OpcountError

__all__ = ["cli", "main"]


class _ReaderGone(Exception):
    """stdout's reader has gone (EPIPE); not an OSError, so that click does not exit 1 on it."""


class _Interrupted(Exception):
    """Ctrl-C or SIGTERM during a command (carried past click's own KeyboardInterrupt handling)."""


class _StdoutFailed(OpcountError):
    """stdout itself cannot be written (closed, a full disk): one line, like any other error."""


class _OneLineErrors(click.Group):
    """Every usage or input error becomes one line on stderr and exit status 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if sys.stdout is None:  # started with stdout closed (`opcount ... >&-`)
            sys.stdout = open(os.devnull, "w")
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            _flush_stdout()
        except _Interrupted:
            interrupted()
        except click.exceptions.Abort as exc:
            if isinstance(exc.__context__, KeyboardInterrupt):  # Ctrl-C while click parsed the arguments
                interrupted()
            click.echo("opcount: aborted", err=True)
            sys.exit(1)
        except click.ClickException as exc:
            click.echo(f"opcount: error: {exc.format_message()}", err=True)
            sys.exit(2)
        except OpcountError as exc:
            click.echo(f"opcount: error: {exc}", err=True)
            sys.exit(2)
        except _ReaderGone:  # `opcount ... | head`: a reader that stopped early is not an error
            _silence_stdout()  # no second EPIPE at exit
            sys.exit(0)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx):
        try:
            with OutputSet():  # every file a command writes: all of them or none (opcount.atomic)
                return super().invoke(ctx)
        except KeyboardInterrupt:  # also SIGTERM (opcount.entry); click would print a blank line first
            raise _Interrupted() from None
        except BrokenPipeError:
            raise _ReaderGone() from None
        except OSError as exc:
            # Files opcount writes report their own errors (with a file name); a nameless
            # ENOSPC/EIO/EBADF is the terminal stream: stdout on a full disk or a dead device.
            if exc.filename is None and exc.errno in _STREAM_ERRNOS:
                _silence_stdout()
                raise _StdoutFailed(f"cannot write to standard output: {exc.strerror or exc}") from None
            raise


_STREAM_ERRNOS = {errno.ENOSPC, errno.EIO, errno.EBADF, getattr(errno, "EDQUOT", errno.ENOSPC)}


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null: the interpreter's last flush must not fail a second time."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _flush_stdout() -> None:
    """Flush now, so that a write error is reported here, not as noise at interpreter exit."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise _ReaderGone() from None
    except OSError as exc:
        _silence_stdout()
        raise _StdoutFailed(f"cannot write to standard output: {exc.strerror or exc}") from None


@click.group(cls=_OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="opcount")
def cli() -> None:
    """Operation counts of model-based controllers for planar N-R arms."""


def _register() -> None:
    from . import analyze, derive

    for module in (analyze, derive):
        cli.add_command(module.command)
    for name in ("compare", "sweep", "fit", "generate", "simulate"):
        try:
            module = __import__(f"{__name__}.{name}", fromlist=["command"])
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            continue
        cli.add_command(module.command)


_register()


def main() -> None:
    """The console entry point (`opcount.entry.main` also guards the imports)."""
    from ..entry import main as guarded

    guarded()
