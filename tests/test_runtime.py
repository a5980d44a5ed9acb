"""The distributed controller run for real: node processes, ZeroMQ messages, reaping, the wire format.

Checked against what no one here wrote: the process table (/proc), the torques of the same
generated C called in one process, Pinocchio's rnea for the UR5, and the Plan's own message list
counted at the receivers. Each run is a handful of cycles over ipc or tcp on 127.0.0.1.
"""

from __future__ import annotations

import json
import math
import os
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from test_spatial import URDFS, pin_from_urdf, pin_torques

from opcount.cli import cli as main
from opcount.distributed.communication import communication_plan
from opcount.errors import InvalidInputError
from opcount.model.urdf import chain_from_urdf
from opcount.runtime import wire
from opcount.runtime.runner import run_controller
from opcount.runtime.supervisor import RunFault, supervise

CYCLES = 12


def children(pid: int | None = None) -> dict[int, str]:
    """Live child processes of `pid` (default: this one) from /proc: pid -> command line."""
    pid = os.getpid() if pid is None else pid
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out[int(entry.name)] = cmd
    return out


def node_children() -> dict[int, str]:
    return {p: c for p, c in children().items() if "opcount.runtime" in c}


def neighbours_only(run) -> None:
    for m in run.messages:
        a, b = map(int, m["link"].split(">"))
        assert abs(a - b) == 1
    for r in run.reports:
        for link in (*r["sent"], *r["received"]):
            a, b = map(int, link.split(">"))
            assert abs(a - b) == 1 and r["node"] in (a, b)


def plan_counts(run) -> None:
    """Messages per link direction, counted by the sender and by the receiver, equal the Plan's."""
    assert run.messages
    for m in run.messages:
        assert m["sent"] == m["received"] == m["plan_per_cycle"] * run.cycles, m


# --- the wire format --------------------------------------------------------------------------


def test_frame_round_trip_and_layout():
    frame = wire.encode(wire.DATA, 2, 7, 41, [1.5, -2.0])
    magic, version, kind, sender, message, cycle, stamp, length = struct.unpack_from("<2sBBHHqqI", frame)
    assert (magic, version, kind, sender, message, cycle, length) == (b"OC", 1, wire.DATA, 2, 7, 41, 16)
    assert frame[28:] == struct.pack("<2d", 1.5, -2.0)
    msg = wire.decode(frame, wire.DATA, 2, 41, 7)
    assert msg.scalars() == (1.5, -2.0) and msg.stamp == stamp and abs(time.monotonic_ns() - stamp) < 10**9


@pytest.mark.parametrize("mangle, expect, reason", [
    (lambda f: f[:10], {}, "short"),
    (lambda f: b"XX" + f[2:], {}, "magic"),
    (lambda f: f[:2] + bytes([2]) + f[3:], {}, "version"),
    (lambda f: f + b"\0", {}, "length"),
    (lambda f: f, {"kind": wire.SAMPLE}, "kind"),
    (lambda f: f, {"scalars": 3}, "size"),
    (lambda f: f, {"cycle": 40}, "cycle"),
    (lambda f: f, {"message": 8}, "message"),
])
def test_decoder_refuses_with_a_reason(mangle, expect, reason):
    frame = mangle(wire.encode(wire.DATA, 2, 7, 41, [1.5, -2.0]))
    with pytest.raises(wire.WireError) as info:
        wire.decode(frame, **expect)
    assert info.value.reason == reason and reason in wire.REASONS


# --- lock-step runs ---------------------------------------------------------------------------


@pytest.mark.parametrize("form", ["recursive", "central", "cse"])
def test_lockstep_3r_equals_one_process_c_with_one_process_per_node(form):
    seen = {}

    def probe(nodes):
        seen["children"] = node_children()
        seen["pids"] = dict(nodes.pids)

    run = run_controller(3, form, cycles=CYCLES, probe=probe)
    # N node processes, children of this one, alive during the run, and the ones that reported
    nodes = seen["children"]
    assert len(nodes) == 3 and all("opcount.runtime.node" in c for c in nodes.values())
    assert set(nodes) == set(seen["pids"].values()) == {r["pid"] for r in run.reports}
    assert run.max_deviation <= 1e-12
    assert np.isfinite(run.record.torques).all() and run.record.torques.shape == (CYCLES, 3)
    plan_counts(run)
    neighbours_only(run)
    assert not run.refused
    assert all(r["cycles"] == CYCLES for r in run.reports)
    assert not node_children()  # every node reaped


def test_the_three_schemes_give_the_same_torques():
    """Different generated C (the recursive split, the central controller, the per-joint K_i)
    on the same reproducible lock-step trajectory: the same torques to rounding."""
    runs = {form: run_controller(3, form, cycles=CYCLES) for form in ("recursive", "central", "cse")}
    ref = runs["central"].record.torques
    for form, run in runs.items():
        np.testing.assert_allclose(run.record.torques, ref, rtol=1e-9, atol=1e-9, err_msg=form)


@pytest.fixture(scope="module")
def ur5():
    path, base, tip = URDFS["ur5"]
    return chain_from_urdf(path, base=base, tip=tip), path


@pytest.mark.parametrize("form", ["recursive", "central"])
def test_lockstep_ur5_over_tcp_matches_one_process_c_and_pinocchio(ur5, form):
    chain, path = ur5
    run = run_controller(chain, form, transport="tcp", cycles=6)
    assert run.max_deviation <= 1e-12
    plan_counts(run)
    neighbours_only(run)
    assert len({r["pid"] for r in run.reports}) == 6
    # Eq. 4 by Pinocchio: tau = rnea(q, qd, u), u = qdd_des + kv (qd_des - qd) + kp (q_des - q)
    from opcount.simulation.simulate import default_scenario

    sc = default_scenario(chain)
    model = pin_from_urdf(path, chain)
    kp, kv = np.array(sc.kp), np.array(sc.kv)
    for k in range(run.cycles):
        q, qd, q_des, qd_des, qdd_des = run.record.samples[k]
        u = qdd_des + kv * (qd_des - qd) + kp * (q_des - q)
        np.testing.assert_allclose(run.record.torques[k], pin_torques(model, chain, q, qd, u), rtol=1e-8, atol=1e-8)
    assert not node_children()


def test_wrong_frames_on_a_link_are_counted_not_fatal():
    """Frames of a wrong version, size and cycle pushed onto K2's inbound link: refused, counted,
    and the run's torques are still the one-process C's."""
    import zmq

    def inject(nodes):
        ctx = zmq.Context.instance()
        sock = ctx.socket(zmq.PUSH)
        sock.setsockopt(zmq.LINGER, 1000)
        sock.connect(nodes.endpoints[2]["links"]["1>2"])
        good = wire.encode(wire.DATA, 1, 1, 0, [0.0] * 4)
        sock.send(good[:2] + bytes([9]) + good[3:])  # version 9
        sock.send(wire.encode(wire.DATA, 1, 1, 0, [0.0] * 3))  # 3 scalars, the Plan says 4
        sock.send(wire.encode(wire.DATA, 1, 1, 999, [0.0] * 4))  # a cycle that is not now
        time.sleep(0.2)
        sock.close()

    run = run_controller(3, "recursive", cycles=CYCLES, probe=inject)
    k2 = run.reports[1]["errors"]
    assert (k2["version"], k2["size"], k2["cycle"]) == (1, 1, 1)
    assert run.max_deviation <= 1e-12
    plan_counts(run)


# --- faults and reaping ------------------------------------------------------------------------


def test_a_node_that_fails_to_start_is_reported_and_every_process_reaped(tmp_path):
    configs = [{"library": str(tmp_path / "missing.so"), "cdef": "typedef struct { double m; } opc_arm_params;",
                "params": "", "gains": {}, "actions": [["sample"]], "incoming": [], "outgoing": [],
                "sample_names": []} for _ in range(2)]
    with pytest.raises(RunFault, match=r"node K\d exited with status 3"):
        supervise(configs, "ipc", lambda nodes: None, startup=20)
    assert not node_children()


def test_an_exception_in_the_loop_reaps_every_node():
    def boom(nodes):
        assert len(node_children()) == 3
        raise RuntimeError("the plant broke")

    from opcount.runtime import runner

    with pytest.raises(RuntimeError, match="plant broke"):
        real = runner.lockstep
        try:
            runner.lockstep = lambda nodes, *a, **k: boom(nodes)
            run_controller(3, "cse", cycles=2)
        finally:
            runner.lockstep = real
    assert not node_children()


@pytest.mark.parametrize("kwargs, words", [
    (dict(transport="inproc"), "unknown transport"),
    (dict(ts=0.0), "T_s must be a positive"),
    (dict(ts=math.nan), "T_s must be a positive"),
    (dict(clock="wall"), "unknown clock"),
    (dict(form="paper"), "is not run"),
    (dict(cycles=0), "cycles must be"),
])
def test_bad_run_options(kwargs, words):
    with pytest.raises(InvalidInputError, match=words):
        run_controller(3, **{"cycles": 2, **kwargs})
    assert not node_children()


# --- real time ----------------------------------------------------------------------------------


def test_realtime_run_applies_every_torque_and_counts_misses():
    run = run_controller(3, "recursive", clock="realtime", ts=4e-3, cycles=25)
    assert run.record.clock == "realtime" and run.reference is None
    assert (run.record.arrived > 0).all() and np.isfinite(run.record.torques).all()
    assert run.cycles + run.record.skipped == 25 and run.cycles >= 2
    assert isinstance(run.record.misses, int) and 0 <= run.record.misses <= 3 * run.cycles  # torques, not cycles
    ticks = np.round(run.record.times / 4e-3)
    assert (np.diff(ticks) >= 1).all() and np.allclose(run.record.times, ticks * 4e-3)  # sampled on the clock
    assert all(r["cycles"] == run.cycles for r in run.reports)
    plan_counts(run)
    assert not node_children()


# --- calibration and the CLI ----------------------------------------------------------------------


def test_calibrated_prediction_prices_the_same_plan():
    from opcount.distributed.timing import time_plan
    from opcount.distributed.workload import workload

    run = run_controller(3, "recursive", cycles=CYCLES, calibration="auto")
    cal = run.measurement.calibration
    assert cal["hop_latency"] > 0 and cal["time_per_unit"] > 0
    plan = communication_plan(workload(3, True), "recursive", control_law=True)
    from opcount.runtime.calibrate import Calibration

    c = Calibration(**cal)
    expected = float(time_plan(plan, c.model).latency) + c.hop(5) + c.hop(1)
    assert run.measurement.predicted["latency"] == pytest.approx(expected)
    s = run.summary()
    assert s["latency_ratio"] == pytest.approx(s["latency_median"] / expected)
    assert set(run.measurement.compute) == {t.name for t in plan.computes}
    assert {k for k in run.measurement.transit if not k.startswith("sample")} == {m.name for m in plan.messages}


def test_cli_run_json_and_csv(tmp_path):
    out, csv = tmp_path / "run.json", tmp_path / "run.csv"
    res = CliRunner().invoke(main, ["run", "--dof", "3", "--form", "cse", "--cycles", "5", "--no-calibrate",
                                    "--format", "json", "-o", str(out), "--csv", str(csv)])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    assert doc["max_deviation"] == 0 and doc["cycles"] == 5 and len(doc["node_pids"]) == 3
    assert all(m["received"] == 5 * m["plan_per_cycle"] for m in doc["messages"])
    assert len(csv.read_text().strip().splitlines()) == 6
    assert not node_children()


@pytest.mark.parametrize("args, words", [
    (["--transport", "inproc"], "unknown transport"),
    (["--ts", "0"], "positive"),
    (["--ts", "-1e-3"], "positive"),
    (["--cycles", "0"], "between 1 and"),
    (["--clock", "wall"], "unknown clock"),
    (["--dof", "30"], "at most 24"),
    (["--cycles", "3", "--duration", "1"], "not both"),
])
def test_cli_run_bad_input_one_line_exit_2(tmp_path, args, words):
    out = tmp_path / "out.json"
    res = CliRunner().invoke(main, ["run", "--no-calibrate", "-o", str(out), *args])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines() if hasattr(res, "stderr") else res.output.strip().splitlines()
    assert len(lines) == 1 and words in lines[0]
    assert not out.exists()
    assert not node_children()


def test_ctrl_c_stops_opcount_run_and_every_node(tmp_path):
    """SIGINT to `opcount run` while its nodes run: it exits with 128 + 2 and no node survives."""
    import signal
    import subprocess
    import sys

    # Outside the checkout: `python -m` puts the working folder first on sys.path, and the source
    # tree is not the installed package (its templates install as opcount.templates).
    proc = subprocess.Popen([sys.executable, "-m", "opcount", "run", "--cycles", "10000000", "--no-calibrate",
                             "--format", "json"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        nodes = {}
        while time.monotonic() < deadline and len(nodes) < 3 and proc.poll() is None:
            nodes = {p: c for p, c in children(proc.pid).items() if "opcount.runtime.node" in c}
            time.sleep(0.05)
        if len(nodes) < 3:  # say why: the run ended, or its nodes did not show in time
            if proc.poll() is None:
                proc.kill()
            _, err = proc.communicate(timeout=30)
            raise AssertionError(f"the nodes never started (exit {proc.returncode}): {err[-2000:]}")
        time.sleep(0.3)  # cycles running
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1
    for pid in nodes:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]


def test_lockstep_dh_chain_with_a_prismatic_joint():
    from opcount.model.dh import load_dh_toml

    chain = load_dh_toml(Path(__file__).parent / "data" / "dh_random_standard_rprr.toml")
    run = run_controller(chain, "cse", cycles=5)
    assert run.dof == 4 and run.max_deviation <= 1e-12
    plan_counts(run)
    neighbours_only(run)


def test_a_plan_that_omits_what_the_c_reads_is_refused_before_anything_runs():
    """Drop one scalar from the recursive plan's K1 -> K2 message: the generated opc_fwd_1 struct
    has a field for it, so the assignment refuses the plan, naming the struct field."""
    from dataclasses import replace

    from opcount.distributed.workload import workload
    from opcount.runtime.assignment import PlanMismatch, node_programs
    from opcount.runtime.library import controller_library

    work = workload(3, True)
    plan = communication_plan(work, "recursive", control_law=True)
    lib = controller_library(3, "recursive")
    assert node_programs(plan, work, lib)  # the real plan passes
    tasks = list(plan.tasks)
    k = next(i for i, t in enumerate(tasks) if t.name == "1>2:K2.fwd")
    dropped = tasks[k].scalars[-1]
    tasks[k] = replace(tasks[k], scalars=tasks[k].scalars[:-1])
    with pytest.raises(PlanMismatch, match=rf"opc_fwd_1\.{dropped.name}"):
        node_programs(replace(plan, tasks=tuple(tasks)), work, lib)
