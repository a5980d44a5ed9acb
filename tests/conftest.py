"""Shared fixtures."""

import pytest
from click.testing import CliRunner

from opcount.cli import cli


@pytest.fixture
def run(tmp_path, monkeypatch):
    """Invoke `opcount ARGS...` in a fresh working folder; returns click's Result."""
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def _run(*args):
        return runner.invoke(cli, list(args), catch_exceptions=False)

    return _run
