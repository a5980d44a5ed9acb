"""The command line behaves as other click tools do: bare `opcount` prints help (exit 0), a
mistyped command gets a suggestion, -V prints the version, a bad --dof says what is wrong with
it, and shell completion works as the README says."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest
from click.testing import CliRunner

from opcount.cli import COMMANDS, cli


def _invoke(*args):
    return CliRunner().invoke(cli, list(args))


def test_bare_opcount_prints_help_and_exits_0():
    res = _invoke()
    assert res.exit_code == 0
    assert res.output.startswith("Usage: ")
    assert "error" not in res.output and all(name in res.output for name in COMMANDS)


@pytest.mark.parametrize("typed, meant", [("analyse", "analyze"), ("swep", "sweep"), ("simulat", "simulate"),
                                          ("comapre", "compare")])
def test_a_mistyped_command_gets_a_suggestion(typed, meant):
    res = _invoke(typed, "--dof", "3")
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and f"did you mean '{meant}'?" in lines[0], res.output


def test_an_unknown_command_lists_the_commands():
    res = _invoke("frobnicate")
    assert res.exit_code == 2 and "did you mean" not in res.output
    assert "no command 'frobnicate'" in res.output
    listed = res.output.split("commands: ", 1)[1].split(" (", 1)[0].split(", ")
    assert {"analyze", "compare", "generate", "simulate", "run", "messages"} <= set(listed)


@pytest.mark.parametrize("flag", ["-V", "--version"])
def test_version_flags(flag):
    res = _invoke(flag)
    assert res.exit_code == 0 and version("opcount") in res.output


@pytest.mark.parametrize("dof, says", [
    ("-1", "cannot be negative, got -1"),
    (" -12", "cannot be negative, got -12"),
    ("2.5", "whole number (1 to 200), got 2.5"),
    ("3.", "whole number (1 to 200), got 3."),
    ("1e3", "whole number (1 to 200), got 1e3"),
    ("three", "'three' is not a whole number"),
    ("0", "between 1 and 200, got 0"),
])
def test_dof_errors_say_what_is_wrong(dof, says):
    res = _invoke("analyze", "--dof", dof)
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in res.output, res.output


def test_shell_completion_as_documented():
    # README: eval "$(_OPCOUNT_COMPLETE=bash_source opcount)"; the completion itself answers a prefix.
    env = {**os.environ, "PYTHONSAFEPATH": "1"}
    opcount = str(Path(sys.executable).with_name("opcount"))  # the console script (its name sets the variable)
    script = subprocess.run([opcount], env={**env, "_OPCOUNT_COMPLETE": "bash_source"},
                            capture_output=True, text=True, timeout=60)
    assert script.returncode == 0 and "complete -o nosort -F" in script.stdout
    words = subprocess.run([opcount], capture_output=True, text=True, timeout=60,
                           env={**env, "_OPCOUNT_COMPLETE": "bash_complete", "COMP_WORDS": "opcount ana",
                                "COMP_CWORD": "1"})
    assert words.stdout.split() == ["plain,analyze"]
