"""The `opcount` command: a thin click layer over the Python API."""

from __future__ import annotations

import errno
import os
import sys
from importlib import import_module

import click

from ..atomic import OutputSet
from ..errors import OpcountError
from ..escaping import terminal_text
from ..interrupts import install_handlers, interrupted

__all__ = ["cli", "main", "COMMANDS"]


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
            click.echo(f"opcount: error: {terminal_text(exc.format_message())}", err=True)
            sys.exit(2)
        except OpcountError as exc:
            click.echo(f"opcount: error: {terminal_text(str(exc))}", err=True)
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


#: Each subcommand's module and its one-line summary (the first line of its help, which a test
#: keeps equal): `opcount --help` lists them without importing a command, and with it SymPy.
COMMANDS = {
    "analyze": "Count additions and multiplications per joint controller (the paper's Table 1).",
    "compare": "Compare every form: per-joint costs, max joint cost, centralized costs, eta_d, speed-up.",
    "derive": "Print the joint torques tau_i of the planar N-R arm.",
    "fit": "Fit cost models on --dof, judge them on --holdout (Eq. 3 done honestly).",
    "generate": "Write C99 controllers: joint_<i>.c per joint (Eq. 4), central.c, messages, header, Makefile.",
    "run": "Run a scheme's controllers as one OS process per joint over ZeroMQ, and measure it against the model.",
    "report": "Reproduce the paper in one document: its printed numbers beside opcount's and the physics.",
    "simulate": "Simulate the arm under each controller, sampled every T_s, torques applied T_d later.",
    "sweep": "Counts, costs and eta_d for every N and form: one row per (N, form).",
}


class _LazyGroup(_OneLineErrors):
    """Subcommands are imported when run (or asked for their own help), never to list them."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        return import_module(f"{__name__}.{name}").command

    def format_commands(self, ctx, formatter):
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="opcount")
def cli() -> None:
    """Operation counts of model-based controllers: the paper's planar N-R arm, or any serial arm (URDF, DH)."""


def main() -> None:
    """Run the command line (`opcount.entry.main`, the console script, also guards the imports)."""
    install_handlers()
    try:
        cli()
    except KeyboardInterrupt:
        interrupted()
