"""All outputs or none (opcount.atomic): a full disk on any one output, an interrupt at any rename."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

from opcount import atomic
from opcount.atomic import OutputSet, remove_leftovers
from opcount.cli import cli
from opcount.codegen.perjoint import generate, write_generated
from opcount.errors import InvalidInputError
from opcount.export import write_atomic

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONSAFEPATH": "1"}  # the installed opcount, not the source tree


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _temps(folder: Path) -> list[str]:
    """opcount's scratch files in `folder` (and anything named like the old temporaries)."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith((".opcount-", ".~opcount")))


class _FullDisk:
    """os.fdopen whose file fails with ENOSPC on the `k`-th file opened (0-based), like a full disk."""

    def __init__(self, k: int, real=os.fdopen):
        self.k, self.calls, self.real = k, 0, real

    def __call__(self, fd, *args, **kwargs):
        fh = self.real(fd, *args, **kwargs)
        self.calls += 1
        if self.calls - 1 == self.k:
            def write(data):
                raise OSError(errno.ENOSPC, "No space left on device")
            fh.write = write
        return fh


@pytest.mark.parametrize("k", [0, 1, 2])
def test_a_full_disk_on_any_output_leaves_every_existing_file(tmp_path, monkeypatch, k):
    names = ["a.csv", "b.svg", "c.json"]
    for name in names:
        (tmp_path / name).write_text(f"ORIGINAL {name}\n")
    monkeypatch.setattr(atomic.os, "fdopen", _FullDisk(k))
    with pytest.raises(InvalidInputError, match="No space left"), OutputSet() as outputs:
        for name in names:
            outputs.write(tmp_path / name, f"new {name}\n")
    assert {n: (tmp_path / n).read_text() for n in names} == {n: f"ORIGINAL {n}\n" for n in names}
    assert _temps(tmp_path) == []


def test_an_interrupt_while_staging_removes_the_temporaries(tmp_path):
    (tmp_path / "a.csv").write_text("ORIGINAL\n")
    with pytest.raises(KeyboardInterrupt), OutputSet() as outputs:
        outputs.write(tmp_path / "a.csv", "new\n")
        outputs.write(tmp_path / "b.csv", "new\n")
        raise KeyboardInterrupt
    assert (tmp_path / "a.csv").read_text() == "ORIGINAL\n" and not (tmp_path / "b.csv").exists()
    assert _temps(tmp_path) == []


def test_all_outputs_are_renamed_together_at_the_end(tmp_path):
    (tmp_path / "a.csv").write_text("ORIGINAL\n")
    (tmp_path / "a.csv").chmod(0o600)
    with OutputSet() as outputs:
        write_atomic(tmp_path / "a.csv", "new a\n")  # joins the open set
        assert (tmp_path / "a.csv").read_text() == "ORIGINAL\n"  # not yet
        outputs.write(tmp_path / "b.csv", "new b\n")
    assert (tmp_path / "a.csv").read_text() == "new a\n" and (tmp_path / "b.csv").read_text() == "new b\n"
    assert (tmp_path / "a.csv").stat().st_mode & 0o777 == 0o600
    assert (tmp_path / "b.csv").stat().st_mode & 0o777 == 0o644
    assert _temps(tmp_path) == []


@pytest.mark.parametrize("k", [0, 1, 2])
def test_cli_sweep_full_disk_on_one_of_three_outputs(tmp_path, monkeypatch, k):
    # The audit's case: `sweep -o r1.csv --plot p.svg` with a full disk for the plot replaced r1.csv.
    files = {"output": tmp_path / "r1.csv", "plot": tmp_path / "p.svg", "eta": tmp_path / "e.svg"}
    for path in files.values():
        path.write_text("ORIGINAL\n")
    monkeypatch.setattr(atomic.os, "fdopen", _FullDisk(k))
    result = CliRunner().invoke(cli, ["sweep", "--dof", "2..3", "--format", "csv", "-o", str(files["output"]),
                                      "--plot", str(files["plot"]), "--eta-plot", str(files["eta"])])
    assert result.exit_code == 2
    assert "No space left on device" in result.output and "Traceback" not in result.output
    assert all(path.read_text() == "ORIGINAL\n" for path in files.values())
    assert _temps(tmp_path) == []


_LEAVE_SCRATCH = """
import os, signal, sys
from opcount import paths
from opcount.atomic import OutputSet
folder = sys.argv[1]
OutputSet().write(os.path.join(folder, "r.csv"), "half")  # staged, never committed
paths.os.unlink = lambda path: os.kill(os.getpid(), signal.SIGKILL)  # killed at the probe's removal
paths.probe_folder(folder)
"""


def test_leftovers_of_killed_runs_are_removed_and_nothing_else(tmp_path):
    from opcount.scratch import scratch_name

    proc = subprocess.run([sys.executable, "-c", _LEAVE_SCRATCH, str(tmp_path)], env=ENV, timeout=120)
    assert proc.returncode == -9
    left = _temps(tmp_path)
    assert len(left) == 2 and any(n.endswith(".tmp.r.csv") for n in left) and any(n.endswith(".probe") for n in left)
    users = {  # the user's files, some named to look like opcount's
        ".opcount-mine.txt": "keep", ".opcount-notes.txt": "keep",
        ".opcount-r.csv.999999999.zzzzzzzz.tmp": "old-style name, but the user's",
        ".~opcount.999999999.0.0123456789ab.00000000.tmp.r.csv": "the right shape, a wrong check",
        ".~opcount.999999999.0.0123456789ab.00000000.probe": "",
    }
    for name, text in users.items():
        (tmp_path / name).write_text(text)
    live = tmp_path / scratch_name("tmp", "x.csv")  # this (live) run's own temporary
    live.write_text("live")
    assert sorted(remove_leftovers(tmp_path)) == sorted(left)
    assert {n: (tmp_path / n).read_text() for n in users} == users and live.read_text() == "live"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*users, live.name])


# -- generate --force: a folder replaced whole -------------------------------------------------------------

@pytest.fixture(scope="module")
def generations():
    return generate(2), generate(3)


def _count_renames(monkeypatch, k: int, exchange_works: bool):
    """Raise KeyboardInterrupt at the k-th rename-like call (os.rename, os.replace, atomic.exchange)."""
    calls = [0]
    real = {"rename": os.rename, "replace": os.replace, "exchange": atomic.exchange}

    def wrap(name):
        def call(*args, **kwargs):
            calls[0] += 1
            if calls[0] == k:
                raise KeyboardInterrupt
            if name == "exchange" and not exchange_works:
                raise OSError(errno.ENOSYS, "no renameat2")
            return real[name](*args, **kwargs)
        return call

    monkeypatch.setattr(atomic.os, "rename", wrap("rename"))
    monkeypatch.setattr(atomic.os, "replace", wrap("replace"))
    monkeypatch.setattr(atomic, "exchange", wrap("exchange"))
    return calls


@pytest.mark.parametrize("exchange_works", [True, False])
def test_force_interrupted_at_every_rename_is_old_or_new(tmp_path, monkeypatch, generations, exchange_works):
    old_code, new_code = generations
    write_generated(new_code, tmp_path / "ref")
    new = _snapshot(tmp_path / "ref")
    out = tmp_path / "arm"
    write_generated(old_code, out)
    (out / "notes.txt").write_text("mine\n")  # the user's file is carried into the new tree
    old = _snapshot(out)
    new = {**new, "notes.txt": b"mine\n"}
    k = 1
    while True:
        with monkeypatch.context() as m:
            calls = _count_renames(m, k, exchange_works)
            try:
                write_generated(new_code, out, force=True)
                finished = True
            except KeyboardInterrupt:
                finished = False
        assert _snapshot(out) in (old, new), f"mixed tree after an interrupt at rename {k}"
        assert _temps(tmp_path) == [], f"leftovers after an interrupt at rename {k}"
        if finished:
            break
        k += 1
    assert calls[0] >= 1 and _snapshot(out) == new
    assert k == calls[0] + 1  # every rename was interrupted once


_KILLED = """
import os, sys
from opcount import atomic
from opcount.codegen.perjoint import generate, write_generated
k, calls = {k}, [0]
real = {{"rename": os.rename, "replace": os.replace}}
def wrap(name):
    def call(*a, **kw):
        calls[0] += 1
        if calls[0] == k:
            os._exit(9)  # like SIGKILL: no finally, no clean-up
        return real[name](*a, **kw)
    return call
os.rename, os.replace = wrap("rename"), wrap("replace")
def exchange(a, b):
    raise OSError(38, "no renameat2")  # the two-rename path, the one that needs the marker
atomic.exchange = exchange
write_generated(generate(3), {out!r}, force=True)
"""


@pytest.mark.parametrize("k", [1, 2, 3])  # the record's rewrite, the set-aside rename, the one into place
def test_force_killed_between_renames_is_repaired_by_the_next_run(tmp_path, generations, k):
    old_code, new_code = generations
    out = tmp_path / "arm"
    write_generated(old_code, out)
    write_generated(new_code, tmp_path / "ref")
    new = _snapshot(tmp_path / "ref")
    script = _KILLED.format(root=str(ROOT), k=k, out=str(out))
    env = {**os.environ, "PYTHONSAFEPATH": "1"}  # the installed opcount, not the source tree
    assert subprocess.run([sys.executable, "-c", script], timeout=120, env=env).returncode == 9
    leftovers = _temps(tmp_path)
    assert leftovers  # the killed run could not clean up
    assert out.exists() == (k != 3)
    if not out.exists():  # killed between the two renames: the swap record says how to finish
        [record] = [p for p in tmp_path.iterdir() if p.name.startswith(".~opcount.") and ".swap." in p.name]
        assert json.loads(record.read_text())["target"] == "arm"
    write_generated(new_code, out, force=True)  # the next run repairs, then writes
    assert _snapshot(out) == new
    assert _temps(tmp_path) == []


def test_two_concurrent_generates_take_turns(tmp_path):
    # Without --force: exactly one fills the new folder, the other is refused in one line (exit 2).
    out = tmp_path / "arm"
    env = {**os.environ, "PYTHONSAFEPATH": "1"}  # the installed opcount, not the source tree
    argv = [sys.executable, "-m", "opcount", "generate", "--dof", "3", "--out", str(out)]
    procs = [subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = sorted((p.wait(timeout=120), p.stderr.read()) for p in procs)
    assert [rc for rc, _ in results] == [0, 2]
    assert "exists and is not empty" in results[1][1] and len(results[1][1].strip().splitlines()) == 1
    write_generated(generate(3), tmp_path / "ref")
    assert _snapshot(out) == _snapshot(tmp_path / "ref")
    assert _temps(tmp_path) == []


def test_generate_into_the_working_folder_follows_it(tmp_path, monkeypatch, generations):
    out = tmp_path / "arm"
    write_generated(generations[0], out)
    monkeypatch.chdir(out)
    write_generated(generations[1], ".", force=True)
    assert os.path.samefile(os.getcwd(), out) and (Path.cwd() / "joint_3.c").is_file()


def test_cli_generate_force_refusal_leaves_the_folder(tmp_path):
    out = tmp_path / "arm"
    runner = CliRunner()
    assert runner.invoke(cli, ["generate", "--dof", "2", "--out", str(out)]).exit_code == 0
    (out / "Makefile").write_text("# my own\n")
    before = _snapshot(out)
    result = runner.invoke(cli, ["generate", "--dof", "3", "--out", str(out), "--force"])
    assert result.exit_code == 2 and "was not written by opcount" in result.output
    assert _snapshot(out) == before and _temps(tmp_path) == []


def test_atomic_module_has_no_cli_imports():
    text = (ROOT / "opcount" / "atomic.py").read_text()
    assert "click" not in text and "rich" not in text
    assert textwrap.dedent(atomic.__doc__).strip()
