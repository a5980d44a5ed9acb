"""Folder swaps and multi-file commits delete nothing they did not write, and survive kill -9
(opcount.atomic): mounts inside the folder, files saved during a run, user files named like
opcount's, SIGKILL at every step of sweep's, simulate's and report's commit, two concurrent runs."""

from __future__ import annotations

import errno
import json
import multiprocessing
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from opcount import atomic
from opcount.atomic import remove_leftovers, replace_folder
from opcount.cli import cli
from opcount.codegen.perjoint import generate, write_generated
from opcount.errors import InvalidInputError

ENV = {**os.environ, "PYTHONSAFEPATH": "1"}  # the installed opcount, not the source tree


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _scratch(folder: Path) -> list[str]:
    """opcount's scratch files anywhere below `folder`."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name.startswith(".~opcount"))


@pytest.fixture(scope="module")
def generations():
    return generate(2), generate(3)


@pytest.fixture(scope="module")
def built_report():
    from opcount.report import build_report

    return build_report(2)


def _no_exchange(monkeypatch):
    def refuse(a, b):
        raise OSError(errno.ENOSYS, "no renameat2")
    monkeypatch.setattr(atomic, "exchange", refuse)


# -- a file saved into the folder at each step of the swap ------------------------------------------------

@pytest.mark.parametrize("exchange_works", [True, False])
def test_a_file_saved_at_any_step_of_a_swap_survives(tmp_path, monkeypatch, generations, exchange_works):
    old_code, new_code = generations
    write_generated(new_code, tmp_path / "ref")
    out = tmp_path / "arm"
    write_generated(old_code, out)
    (out / "notes.txt").write_text("mine\n")
    (out / "data").mkdir()
    (out / "data" / "run1.txt").write_text("1\n")
    saved: dict[str, str] = {}

    def save(step):  # another program writing into the folder while opcount runs
        if not out.is_dir():  # between the two renames there is no folder to write into
            return
        for sub in ("", "data/"):
            name = f"{sub}saved-{len(saved)}-{step.replace(':', '-')}.txt"
            (out / name).write_text(step)
            saved[name] = step
        if step == "swap:filled":  # after the carry-over: the user edits a file (a new inode, as editors save)
            (out / "notes.new").write_text("edited\n")
            os.replace(out / "notes.new", out / "notes.txt")
            (out / "joint_1.c").write_text("my own joint_1.c\n")  # and saves over a generated file

    monkeypatch.setattr(atomic, "step_hook", save)
    if not exchange_works:
        _no_exchange(monkeypatch)
    write_generated(new_code, out, force=True)
    monkeypatch.setattr(atomic, "step_hook", None)
    steps = set(saved.values())
    assert {"swap:start", "swap:filled", "swap:recorded", "swap:swapped", "swap:settle"} <= steps
    assert {name: (out / name).read_text() for name in saved} == saved
    assert (out / "notes.txt").read_text() == "edited\n" and (out / "data" / "run1.txt").read_text() == "1\n"
    assert (out / "joint_1.c.kept").read_text() == "my own joint_1.c\n"  # beside the new generation's
    generated = _snapshot(tmp_path / "ref")
    assert {n: b for n, b in _snapshot(out).items() if n in generated} == generated
    assert _scratch(tmp_path) == []


def test_a_report_force_keeps_files_saved_during_the_run(tmp_path, monkeypatch, built_report):
    from opcount.report import write_report

    report = built_report
    out = tmp_path / "rep"
    write_report(report, out, "markdown")
    (out / "figures" / "mine.png").write_bytes(b"my figure")
    saved = []

    def save(step):
        if out.is_dir():
            name = f"figures/saved-{len(saved)}.txt"
            (out / name).write_text(step)
            saved.append(name)

    monkeypatch.setattr(atomic, "step_hook", save)
    write_report(report, out, "markdown", force=True)
    monkeypatch.setattr(atomic, "step_hook", None)
    assert len(saved) >= 4 and all((out / name).is_file() for name in saved)
    assert (out / "figures" / "mine.png").read_bytes() == b"my figure"
    assert _scratch(tmp_path) == []


def test_user_files_named_like_opcounts_survive_every_command(tmp_path, monkeypatch, generations):
    users = {".opcount-mine.txt": "a", ".opcount-arm.swap": "b", ".opcount-r.csv.1.abcdefgh.tmp": "c",
             ".~opcount.1.0.0123456789ab.00000000.tmp": "d", ".opcount-x.probe": "e"}
    out = tmp_path / "arm"
    write_generated(generations[0], out)
    for folder in (tmp_path, out):
        for name, text in users.items():
            (folder / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    for argv in (["generate", "--dof", "3", "--out", "arm", "--force"],
                 ["analyze", "--dof", "2", "-o", "a.csv", "--format", "csv"],
                 ["sweep", "--dof", "2..3", "-o", "s.csv", "--format", "csv", "--plot", "arm/s.png"]):
        result = runner.invoke(cli, argv)
        assert result.exit_code == 0, result.output
        for folder in (tmp_path, out):
            assert {n: (folder / n).read_text() for n in users} == users, argv
    assert remove_leftovers(tmp_path) == [] and remove_leftovers(out) == []
    assert {n: (out / n).read_text() for n in users} == users
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".~opcount.") and n not in users]


def test_stale_probes_of_killed_runs_go_with_the_next_run(tmp_path):
    # analyze -o killed at its writability probe (the audit's case), then run again.
    script = textwrap.dedent("""
        import os, signal, sys
        from opcount import paths
        paths.os.unlink = lambda path: os.kill(os.getpid(), signal.SIGKILL)
        sys.argv = ["opcount", "analyze", "--dof", "2", "-o", "a.csv", "--format", "csv"]
        from opcount.cli import main
        main()
    """)
    (tmp_path / ".opcount-mine.txt").write_text("mine")
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=ENV, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    assert len([n for n in os.listdir(tmp_path) if n.endswith(".probe")]) == 1
    proc = subprocess.run([sys.executable, "-m", "opcount", "analyze", "--dof", "2", "-o", "a.csv", "--format",
                           "csv"], cwd=tmp_path, env=ENV, timeout=120, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert sorted(os.listdir(tmp_path)) == [".opcount-mine.txt", "a.csv"]


# -- SIGKILL at every step of a commit --------------------------------------------------------------------

def _run_killed(argv, cwd, k, steps=("commit", "swap"), no_exchange=False, report=None) -> bool:
    """Run `opcount ARGV` in a forked child (the imports done once, in the parent) that kills itself
    with SIGKILL at the k-th step of its commit or swap (k = 0: never); True when it ran to its end."""
    pid = os.fork()
    if pid == 0:  # the child: no finally, no clean-up of pytest's runs after this
        status = 1
        try:
            os.chdir(cwd)
            seen = [0]

            def hook(step):
                if step.split(":")[0] in steps:
                    seen[0] += 1
                    if seen[0] == k:
                        os.kill(os.getpid(), signal.SIGKILL)

            atomic.step_hook = hook
            if no_exchange:
                def refuse(a, b):
                    raise OSError(errno.ENOSYS, "no renameat2")
                atomic.exchange = refuse
            if report is not None:
                import opcount.report
                opcount.report.build_report = lambda dof, progress=None: report
            with open(os.devnull, "w") as sink:
                sys.stdout = sys.stderr = sink
                cli.main(list(argv), standalone_mode=False)
            status = 0
        finally:
            os._exit(status)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 or os.WTERMSIG(status) == signal.SIGKILL, status
    return os.WIFEXITED(status)


def _outputs(root: Path, names) -> dict[str, bytes | None]:
    return {n: (root / n).read_bytes() if (root / n).is_file() else None for n in names}


_COMMITS = {
    # the two folders of sweep's outputs exercise the record in each (the first one's is the commit point)
    "sweep": (["sweep", "--dof", "2..3", "--form", "paper", "--format", "csv", "-o", "a/S.csv",
               "--plot", "b/S.png"], ["a/S.csv", "b/S.png"]),
    "simulate": (["simulate", "--backend", "python", "--dof", "1", "--duration", "0.01", "--controller", "distributed",
                  "--csv", "a/sim.csv", "--plot", "a/sim.png", "-o", "a/sim.txt"],
                 ["a/sim.csv", "a/sim.png", "a/sim.txt"]),
}


@pytest.mark.parametrize("command", sorted(_COMMITS))
def test_sigkill_at_every_step_of_a_multi_file_commit(tmp_path, command):
    argv, names = _COMMITS[command]
    for folder in (tmp_path / "warm", tmp_path):  # once in this process: the children inherit its imports
        for sub in ("a", "b"):
            (folder / sub).mkdir(parents=True)
    with pytest.MonkeyPatch.context() as m:
        m.chdir(tmp_path / "warm")
        assert CliRunner().invoke(cli, argv).exit_code == 0
    shutil.rmtree(tmp_path / "warm")
    assert _run_killed(argv, tmp_path, 0)  # the new outputs, for reference
    new = _outputs(tmp_path, names)
    old = {n: f"OLD {n}\n".encode() for n in names}
    k = 1
    while True:
        for name, data in old.items():
            (tmp_path / name).write_bytes(data)
        finished = _run_killed(argv, tmp_path, k)
        at_once = _outputs(tmp_path, names)
        for sub in ("a", "b"):
            remove_leftovers(tmp_path / sub)  # what the next run into these folders does first
        after = _outputs(tmp_path, names)
        assert after in (old, new), f"a mix after a kill at step {k}"
        assert at_once in (old, new) or after == new, f"lost at step {k}"
        assert _scratch(tmp_path) == [], f"leftovers after a kill at step {k}"
        if finished:
            break
        k += 1
    assert k >= len(names) + 2  # a record, every rename and the clean-up were each a place to die
    for name, data in old.items():  # and the next run itself, after a kill between two renames
        (tmp_path / name).write_bytes(data)
    assert not _run_killed(argv, tmp_path, 3)
    assert _run_killed(argv, tmp_path, 0) and _outputs(tmp_path, names) == new and _scratch(tmp_path) == []


@pytest.mark.parametrize("kind", ["generate", "generate-two-renames", "report"])
def test_sigkill_at_every_step_of_a_folder_swap(tmp_path, kind, built_report):
    if kind == "report":
        argv = ["report", "--dof", "2", "--out", "out", "--force"]
    else:
        argv = ["generate", "--dof", "3", "--out", "out", "--force"]
    no_exchange = kind == "generate-two-renames"
    out = tmp_path / "out"
    out.mkdir()
    if kind != "report":  # once in this process: the children inherit its imports
        assert CliRunner().invoke(cli, [*argv[:-3], "--out", str(tmp_path / "warm")]).exit_code == 0
        shutil.rmtree(tmp_path / "warm")
    assert _run_killed(argv, tmp_path, 0, report=built_report)
    new = _snapshot(out)
    old = {n: b"OLD " + n.encode() + (b"\nGenerated by opcount\n" if kind != "report" else b"") for n in new}
    old["notes.txt"] = b"mine\n"
    new["notes.txt"] = b"mine\n"
    k = 1
    while True:
        shutil.rmtree(out)
        for name, data in old.items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(data)
        finished = _run_killed(argv, tmp_path, k, no_exchange=no_exchange, report=built_report)
        at_once = _snapshot(out) if out.is_dir() else None
        remove_leftovers(tmp_path)  # what the next run into the parent folder does first
        after = _snapshot(out)
        assert after in (old, new), f"a mix after a kill at step {k}"
        assert at_once in (old, new, None), f"a mix visible at once after a kill at step {k}"
        assert _scratch(tmp_path) == [], f"leftovers after a kill at step {k}"
        if finished:
            break
        k += 1
    assert k >= 5


# -- two concurrent runs writing the same outputs -----------------------------------------------------------

# The same work (so the two commits come at about the same time), different outputs.
_RUNS = {label: ["sweep", "--dof", "2..3", "--form", "paper", "--add-cost", cost, "--format", "csv", "-o", "r.csv",
                 "--eta-plot", "p.png"] for label, cost in (("A", "1"), ("B", "3"))}
_ROUNDS = 20


def _worker(label, barrier, folder):
    os.chdir(folder)
    rng = random.Random(label)
    # Wide windows of random length inside the commit: without the lock the renames would interleave.
    atomic.step_hook = lambda step: time.sleep(rng.random() * 0.1) if step.startswith("commit:") else None
    status = 0
    try:
        for _ in range(_ROUNDS):
            barrier.wait(timeout=120)
            try:
                cli.main(_RUNS[label], standalone_mode=False)
            except BaseException:  # noqa: BLE001 - reported by the exit status
                status = 1
            barrier.wait(timeout=120)
            barrier.wait(timeout=120)  # the parent has looked
    finally:
        os._exit(status)


def test_two_concurrent_runs_leave_one_runs_outputs(tmp_path, monkeypatch):
    runner = CliRunner()
    refs = []
    for label in ("A", "B"):
        folder = tmp_path / label
        folder.mkdir()
        monkeypatch.chdir(folder)
        assert runner.invoke(cli, _RUNS[label]).exit_code == 0
        refs.append(_outputs(folder, ["r.csv", "p.png"]))
    assert refs[0] != refs[1] and all(v is not None for r in refs for v in r.values())
    shared = tmp_path / "shared"
    shared.mkdir()
    ctx = multiprocessing.get_context("fork")
    barrier = ctx.Barrier(3)
    workers = [ctx.Process(target=_worker, args=(label, barrier, shared)) for label in ("A", "B")]
    for w in workers:
        w.start()
    try:
        seen = []
        for _ in range(_ROUNDS):
            barrier.wait(timeout=120)
            barrier.wait(timeout=120)
            seen.append(_outputs(shared, ["r.csv", "p.png"]))
            barrier.wait(timeout=120)
    finally:
        for w in workers:
            w.join(timeout=120)
    assert [w.exitcode for w in workers] == [0, 0]
    mixed = [i for i, s in enumerate(seen) if s not in refs]
    assert not mixed, f"rounds with a mix of two runs' outputs: {mixed}"
    assert _scratch(shared) == []


# -- a signal at the very end of a run ------------------------------------------------------------------------

def test_a_signal_after_the_outputs_are_written_does_not_kill_the_run(tmp_path):
    script = textwrap.dedent("""
        import atexit, os, signal, sys
        from opcount import atomic
        def late(step):
            if step == "commit:done":
                os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C just after the last rename
        atomic.step_hook = late
        atexit.register(lambda: os.kill(os.getpid(), signal.SIGTERM))  # and SIGTERM on the way out
        sys.argv = ["opcount", "analyze", "--dof", "2", "-o", "a.csv", "--format", "csv"]
        from opcount.entry import main
        main()
    """)
    (tmp_path / "a.csv").write_text("OLD\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=ENV, timeout=120, capture_output=True,
                          text=True)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)
    assert "interrupted" not in proc.stderr and "Traceback" not in proc.stderr
    assert (tmp_path / "a.csv").read_text() != "OLD\n" and sorted(os.listdir(tmp_path)) == ["a.csv"]


# -- mounts inside the folder ---------------------------------------------------------------------------------

def _can_unshare() -> str | None:
    """Why a private mount namespace cannot be made here (None: it can)."""
    if not shutil.which("unshare") or not shutil.which("mount"):
        return "no unshare or mount command"
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs none /mnt 2>&1 || mount -t tmpfs none /tmp"],
                           capture_output=True, text=True, timeout=30)
    if probe.returncode != 0:
        return f"no privilege to mount in a private namespace: {(probe.stderr or probe.stdout).strip()[:100]}"
    return None


_IN_NAMESPACE = textwrap.dedent("""
    import json, os, subprocess, sys
    from pathlib import Path
    from opcount import atomic
    from opcount.codegen.perjoint import generate, write_generated
    from opcount.errors import InvalidInputError
    root = Path(sys.argv[1])
    found = {}

    def snap(folder):
        return {str(p.relative_to(folder)): p.read_bytes().hex() for p in sorted(folder.rglob("*")) if p.is_file()}

    def opcount(*argv):
        proc = subprocess.run([sys.executable, "-m", "opcount", *argv], capture_output=True, text=True, cwd=root)
        return [proc.returncode, proc.stderr.strip().splitlines()]

    for kind in ("bind", "tmpfs"):
        out, precious = root / f"{kind}gen", root / f"{kind}-precious"
        write_generated(generate(2), out)
        (out / "data").mkdir()
        precious.mkdir()
        (precious / "p.txt").write_text("precious")
        if kind == "bind":  # the audit's case: the same file system, so the same st_dev
            subprocess.run(["mount", "--bind", str(precious), str(out / "data")], check=True)
        else:
            subprocess.run(["mount", "-t", "tmpfs", "none", str(out / "data")], check=True)
            (out / "data" / "p.txt").write_text("precious")
        before = snap(out)
        found[kind] = {"generate": opcount("generate", "--dof", "3", "--out", out.name, "--force"),
                       "report": opcount("report", "--dof", "2", "--out", out.name, "--force"),
                       "unchanged": snap(out) == before, "data": (out / "data" / "p.txt").read_text()}

    point = root / "point"  # the folder itself a mount point
    point.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "none", str(point)], check=True)
    found["point"] = opcount("generate", "--dof", "2", "--out", "point")

    late = root / "late"  # a mount that appears after the check, while the new tree is built
    write_generated(generate(2), late)
    (late / "data").mkdir()
    def mount_late(step):
        if step == "swap:recorded":
            subprocess.run(["mount", "-t", "tmpfs", "none", str(late / "data")], check=True)
            (late / "data" / "p.txt").write_text("precious")
    atomic.step_hook = mount_late
    write_generated(generate(3), late, force=True)
    atomic.step_hook = None
    aside = [p for p in root.iterdir() if p.name.startswith(".~opcount") and p.name.endswith(".late") and p.is_dir()]
    found["late"] = {"joint_3": (late / "joint_3.c").is_file(), "aside": [p.name for p in aside],
                     "data": [(p / "data" / "p.txt").read_text() for p in aside],
                     "removed": atomic.remove_leftovers(root)}
    print(json.dumps(found))
""")


def test_a_mount_inside_the_folder_is_refused_and_its_data_kept(tmp_path):
    reason = _can_unshare()
    if reason:
        pytest.skip(reason)
    proc = subprocess.run(["unshare", "-rm", sys.executable, "-c", _IN_NAMESPACE, str(tmp_path)], env=ENV,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    for kind in ("bind", "tmpfs"):
        for command in ("generate", "report"):
            status, lines = found[kind][command]
            assert status == 2 and len(lines) == 1 and "data inside it is a mount point" in lines[0], (kind, lines)
        assert found[kind]["unchanged"] and found[kind]["data"] == "precious"
    assert (tmp_path / "bind-precious" / "p.txt").read_text() == "precious"  # seen from outside too
    status, lines = found["point"]
    assert status == 2 and len(lines) == 1 and "is a mount point" in lines[0]
    late = found["late"]
    # The new generation is in place; the old tree, holding the mount, was set aside and kept whole.
    assert late["joint_3"] and len(late["aside"]) == 1 and late["data"] == ["precious"] and late["removed"] == []
    # The namespace has ended and its mount with it: the next run takes the set-aside tree apart.
    assert (tmp_path / late["aside"][0] / "data").is_dir()
    removed = remove_leftovers(tmp_path)  # the record, after the tree it names was settled and removed
    assert len(removed) == 1 and removed[0].endswith(".swap.late") and _scratch(tmp_path) == []
    assert (tmp_path / "late" / "joint_3.c").is_file() and (tmp_path / "late" / "data").is_dir()


def test_replace_folder_refuses_a_mount_point_target_found_late(tmp_path, monkeypatch):
    # Without a namespace: the mount table says the folder is a mount point (as after a race).
    out = tmp_path / "out"
    out.mkdir()
    (out / "f.txt").write_text("mine")
    monkeypatch.setattr(atomic, "mounts_within", lambda folder: [os.path.realpath(folder)])
    with pytest.raises(InvalidInputError, match="is a mount point"):
        replace_folder(out, lambda staging, current: [])
    assert (out / "f.txt").read_text() == "mine" and _scratch(tmp_path) == []


def test_scratch_names_are_recognized_by_their_check_and_their_run():
    from opcount.scratch import parse_scratch, run_alive, scratch_name, this_run

    name = scratch_name("tmp", "r" * 300)  # a long target name is shortened: the name fits in 255 bytes
    assert len(name.encode()) <= 255 and parse_scratch(name).kind == "tmp" and not parse_scratch(name).stale()
    pid, start, rand = name.split(".")[2:5]
    forged = name.replace(rand, rand[::-1] if rand != rand[::-1] else "0" * 12)
    assert parse_scratch(forged) is None and parse_scratch(".opcount-" + name) is None
    assert parse_scratch(name.replace(".tmp.", ".old.", 1)) is None  # the check covers the kind too
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    run = (child.pid, __import__("opcount.scratch").scratch.process_start(child.pid))
    child.wait()
    assert not run_alive(*run) and run_alive(*this_run())
    assert not run_alive(os.getppid(), 1)  # a live pid with another start time: the pid was reused
