"""Ctrl-C and SIGTERM end a run quietly (one line), remove its temporary files and its compiler children."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The installed opcount, never the source tree in the working folder (it has no opcount/templates).
ENV = {**os.environ, "PYTHONSAFEPATH": "1"}


def _start(argv, cwd):
    # A new session: the signal goes to this process only, SIGINT not inherited as ignored.
    return subprocess.Popen([sys.executable, "-m", "opcount", *argv], cwd=cwd, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


@pytest.mark.parametrize("sig,delay,status", [
    (signal.SIGINT, 0.4, 130),   # during the imports (sympy, pandas, click...)
    (signal.SIGINT, 3.0, 130),   # during the work
    (signal.SIGTERM, 0.4, 143),
    (signal.SIGTERM, 3.0, 143),
])
def test_interrupt_is_one_line_and_leaves_nothing(tmp_path, sig, delay, status):
    (tmp_path / "r.csv").write_text("ORIGINAL\n")
    proc = _start(["sweep", "--dof", "2..60", "--form", "all", "-o", "r.csv"], tmp_path)
    time.sleep(delay)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    lines = [line for line in err.splitlines() if not line.startswith("note:")]
    assert proc.returncode == status, err
    assert lines == ["opcount: interrupted"]
    assert (tmp_path / "r.csv").read_text() == "ORIGINAL\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_interrupt_while_staging_a_large_output_removes_the_temp(tmp_path, monkeypatch):
    # Ctrl-C in the middle of writing: the temporary file goes too (not only on OSError).
    from opcount import atomic
    from opcount.atomic import OutputSet

    real = os.fdopen

    def slow(fd, *args, **kwargs):
        fh = real(fd, *args, **kwargs)

        def write(data):
            fh.__class__.write(fh, data[:10])
            raise KeyboardInterrupt
        fh.write = write
        return fh

    monkeypatch.setattr(atomic.os, "fdopen", slow)
    with pytest.raises(KeyboardInterrupt), OutputSet() as outputs:
        outputs.write(tmp_path / "big.csv", "x" * 100000)
    assert list(tmp_path.iterdir()) == []


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] == "Z"  # a zombie has ended
    except FileNotFoundError:
        return True


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_compiler_child_ends_with_opcount(tmp_path, sig):
    # A "compiler" that starts a grandchild (as cc starts cc1) and takes long: both end with us.
    pids = tmp_path / "pids"
    script = ("import sys\n"
              "from opcount.interrupts import install_handlers\n"
              "install_handlers()\n"
              "from opcount.codegen.build import run_child\n"
              f"run_child(['sh', '-c', 'echo $$ > {pids}; sleep 60 & echo $! >> {pids}; wait'])\n")
    proc = subprocess.Popen([sys.executable, "-c", script], env=ENV, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    for _ in range(200):
        if pids.exists() and len(pids.read_text().split()) == 2:
            break
        time.sleep(0.05)
    children = [int(x) for x in pids.read_text().split()]
    proc.send_signal(sig)
    proc.wait(timeout=30)
    time.sleep(0.2)
    assert all(_gone(pid) for pid in children), children


def test_build_folder_removed_when_the_build_fails(tmp_path, monkeypatch):
    import tempfile

    from opcount.codegen import build
    from opcount.codegen.perjoint import generate

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(build, "run_child", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build.load_generated(generate(1))
    assert list(tmp_path.iterdir()) == []
