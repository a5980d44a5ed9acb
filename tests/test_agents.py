"""Generated C agent programs in place of the Python-hosted nodes (`opcount.runtime.agents`).

Checked against what no one here wrote: a C compiler with -Wall -Wextra -Werror -pedantic and
under AddressSanitizer/UndefinedBehaviorSanitizer, the process table (/proc: the node processes
are the agent programs, and none is left), the torques of the same generated C called in one
process, and the Python-hosted node on the same wire (one C agent among Python nodes). Each run
is a handful of lock-step cycles over ipc or tcp on 127.0.0.1. Every test that builds an agent
skips, with the reason, where make, pkg-config or libzmq's headers are missing (CI installs
libzmq3-dev first where it can).
"""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from click.testing import CliRunner
from test_runtime import children, plan_counts
from test_spatial import URDFS

from opcount.cli import cli as main
from opcount.codegen.build import find_compiler
from opcount.codegen.perjoint import MARKER
from opcount.codegen.recursive import generate_recursive
from opcount.errors import InvalidInputError, OpcountError
from opcount.model.urdf import chain_from_urdf
from opcount.runtime import agents as agents_mod
from opcount.runtime.agentbuild import add_agents as with_agents
from opcount.runtime.agentbuild import build_agents
from opcount.runtime.agents import (
    INSTALL_HINT,
    SANITIZER_FLAGS,
    STRICT_AGENT_FLAGS,
    libzmq_missing,
)
from opcount.runtime.runner import run_controller
from opcount.runtime.supervisor import RunFault

CYCLES = 10


def _can_build() -> str | None:
    try:
        find_compiler()
    except OpcountError as exc:
        return str(exc)
    return libzmq_missing()


needs_libzmq = pytest.mark.skipif(_can_build() is not None, reason=f"agents not buildable here: {_can_build()}")


def agent_children() -> dict[int, str]:
    return {p: c for p, c in children().items() if "/agent_" in c or "opcount.runtime" in c}


def clean_run(run, dof: int) -> None:
    assert run.max_deviation <= 1e-12, run.max_deviation
    assert run.record.torques.shape == (run.cycles, dof)
    assert run.exit_codes == {j: 0 for j in range(1, dof + 1)}
    assert all(r["cycles"] == run.cycles for r in run.reports)
    assert not run.refused
    plan_counts(run)
    assert not agent_children()  # every agent reaped


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The 3R arm's recursive agents, built once with the strict flags."""
    if _can_build() is not None:
        pytest.skip(f"agents not buildable here: {_can_build()}")
    return build_agents(3, "recursive", tmp_path_factory.mktemp("agents") / "r3", cflags=STRICT_AGENT_FLAGS)


@pytest.fixture(scope="module")
def ur5():
    path, base, tip = URDFS["ur5"]
    return chain_from_urdf(path, base=base, tip=tip)


# --- the generated files ----------------------------------------------------------------------


def test_agent_files_carry_the_marker_and_escape_what_they_print():
    hostile = "opcount generate */ int evil; /* \\\n#define x"
    code = with_agents(generate_recursive(3, command=hostile), 3)
    names = set(code.files)
    assert {"opc_transport.h", "opc_wire.c", "opc_transport_zmq.c", "opc_agent.h", "opc_agent.c", "agents.mk",
            *(f"agent_{j}.c" for j in (1, 2, 3)), *(f"agent_{j}.conf" for j in (1, 2, 3))} <= names
    for name in names - set(generate_recursive(3).files):
        text = code.files[name]
        assert MARKER in text[:1000], name
        assert "int evil;" not in text.replace("* / int evil; / *", ""), name
        assert "\n#define x" not in text, name
    assert code.files["Makefile"].rstrip().endswith("include agents.mk")
    # the configuration: node 2 listens on its two incoming links and holds opc_arm_params (m, l, g)
    conf = dict(line.split(" ", 1) for line in code.files["agent_2.conf"].splitlines() if not line.startswith("#"))
    assert conf["node"] == "2" and len(conf["params"].split()) == 2 * 3 + 1
    assert [line.split()[1] for line in code.files["agent_2.conf"].splitlines() if line.startswith("in ")] == \
        ["1>2", "3>2"]


def test_agents_refused_for_forms_the_runtime_does_not_run():
    from opcount.codegen.perjoint import generate

    with pytest.raises(InvalidInputError, match="paper"):
        with_agents(generate(3, form="paper"), 3)
    with pytest.raises(InvalidInputError, match="layout"):
        with_agents(generate_recursive(3), 3, form="cse")
    with pytest.raises(InvalidInputError, match="joints"):
        with_agents(generate_recursive(3), 4)


def test_missing_libzmq_is_said_in_one_line_with_the_install(tmp_path, monkeypatch):
    """Without libzmq for pkg-config, both opcount and make agents say how to install it."""
    if subprocess.run(["sh", "-c", "command -v make && command -v pkg-config"], capture_output=True).returncode:
        pytest.skip("make or pkg-config missing")
    code = with_agents(generate_recursive(2), 2)
    for name, text in code.files.items():
        (tmp_path / name).write_text(text)
    env = {**os.environ, "PKG_CONFIG_LIBDIR": str(tmp_path / "none"), "PKG_CONFIG_PATH": ""}
    done = subprocess.run(["make", "-s", "-C", str(tmp_path), "agents"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode != 0
    assert "apt-get install libzmq3-dev" in done.stderr.splitlines()[0]
    monkeypatch.setenv("PKG_CONFIG_LIBDIR", str(tmp_path / "none"))
    monkeypatch.setenv("PKG_CONFIG_PATH", "")
    assert libzmq_missing() == INSTALL_HINT
    with pytest.raises(agents_mod.AgentsUnavailable, match="apt-get install libzmq3-dev"):
        build_agents(2, "recursive", tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_cli_generate_agents(tmp_path):
    out = tmp_path / "g"
    result = CliRunner().invoke(main, ["generate", "--dof", "3", "--form", "recursive", "--agents", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "agent_3.c").is_file() and (out / "agents.mk").is_file() and (out / "agent_1.conf").is_file()
    bad = CliRunner().invoke(main, ["generate", "--dof", "3", "--form", "paper", "--agents", "--out",
                                    str(tmp_path / "p")])
    assert bad.exit_code == 2 and "recursive or cse" in bad.output and not (tmp_path / "p").exists()


# --- built and run ----------------------------------------------------------------------------


@needs_libzmq
def test_lockstep_3r_recursive_agents_replace_the_python_nodes(built):
    seen = {}

    def probe(nodes):
        seen["children"] = agent_children()
        seen["pids"] = dict(nodes.pids)

    run = run_controller(3, "recursive", cycles=300, agents=built, probe=probe)
    # 300 cycles: each REPORT (every action's stamps) is a frame longer than an agent's 64 KiB buffer
    # the three node processes are the agent programs, children of this one, and they reported
    procs = seen["children"]
    assert sorted(c.split()[0] for c in procs.values()) == [str(p) for p in built.programs]
    assert set(procs) == set(seen["pids"].values()) == {r["pid"] for r in run.reports}
    assert run.nodes == "c" and all(r.get("agent") == "c" for r in run.reports)
    clean_run(run, 3)


@needs_libzmq
def test_one_c_agent_among_python_nodes_over_tcp(built):
    """K_2 as the C program, K_1 and K_3 Python-hosted: one wire format, the same torques."""
    run = run_controller(3, "recursive", transport="tcp", cycles=CYCLES, agents=built, agent_nodes={2})
    assert [r.get("agent", "python") for r in run.reports] == ["python", "c", "python"]
    assert run.nodes == "c at K2"
    clean_run(run, 3)


@needs_libzmq
@pytest.mark.parametrize("form", ["cse", "central"])
def test_lockstep_3r_per_joint_and_central_agents(tmp_path, form):
    agents = build_agents(3, form, tmp_path / form)
    clean_run(run_controller(3, form, cycles=CYCLES, agents=agents), 3)


@needs_libzmq
def test_lockstep_ur5_agents_over_tcp(tmp_path, ur5):
    agents = build_agents(ur5, "recursive", tmp_path / "ur5", cflags=STRICT_AGENT_FLAGS)
    clean_run(run_controller(ur5, "recursive", transport="tcp", cycles=6, agents=agents), 6)


@needs_libzmq
@pytest.mark.parametrize("robot, transport", [("3r", "ipc"), ("ur5", "tcp")])
def test_agents_under_address_and_undefined_behaviour_sanitizers(tmp_path, monkeypatch, ur5, robot, transport):
    arm = 3 if robot == "3r" else ur5
    logs = tmp_path / "logs"
    logs.mkdir()
    # reports (a leak at exit too) go to files the test reads, not to the supervisor's stderr files
    monkeypatch.setenv("ASAN_OPTIONS", f"log_path={logs}/asan:detect_leaks=1")
    monkeypatch.setenv("UBSAN_OPTIONS", f"log_path={logs}/ubsan:print_stacktrace=1")
    try:
        agents = build_agents(arm, "recursive", tmp_path / "san", cflags=SANITIZER_FLAGS,
                              ldflags="-fsanitize=address,undefined")
    except OpcountError as exc:
        if "sanitize" in str(exc) or "asan" in str(exc).lower():
            pytest.skip(f"the compiler has no ASan/UBSan here: {str(exc)[:200]}")
        raise
    assert all(b"__asan_init" in p.read_bytes() and b"__ubsan_handle" in p.read_bytes() for p in agents.programs)
    run = run_controller(arm, "recursive", transport=transport, cycles=6, agents=agents)
    assert not list(logs.iterdir()), [p.read_text()[:2000] for p in logs.iterdir()]
    clean_run(run, arm if isinstance(arm, int) else arm.dof)


@needs_libzmq
def test_a_killed_agent_is_reported_and_every_process_reaped(built):
    def kill_k2(nodes):
        os.kill(nodes.pids[2], signal.SIGKILL)

    with pytest.raises(RunFault, match=r"K2 exited with status -9"):
        run_controller(3, "recursive", cycles=CYCLES, agents=built, probe=kill_k2, timeout=1.0)
    assert not agent_children()


@needs_libzmq
def test_a_bad_configuration_is_one_line_and_exit_2(built, tmp_path):
    program = str(built.programs[0])
    conf = built.folder / "agent_1.conf"
    cases = [([program], "usage"), ([program, str(tmp_path / "none.conf")], "cannot read"),
             ([program, str(conf), "node=2"], "node 1"), ([program, str(conf), "kp=1"], "kp and kv"),
             ([program, str(conf), "params=1 2"], "params"), ([program, str(conf), "timeout=-1"], "seconds"),
             ([program, str(conf), "colour=blue"], "unknown setting"), ([program, str(conf), "in=4>1 x"], "4>1")]
    for argv, words in cases:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=20)
        assert done.returncode == 2, (argv, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (argv, done.stderr)


@needs_libzmq
def test_cli_run_agents_c():
    result = CliRunner().invoke(main, ["run", "--dof", "2", "--agents-c", "--cycles", "5", "--no-calibrate",
                                       "--format", "json"])
    assert result.exit_code == 0, result.output
    import json

    doc = json.loads(result.stdout[result.stdout.index("{"):])
    assert doc["nodes"] == "c" and doc["cycles"] == 5 and doc["max_deviation"] <= 1e-12
    bad = CliRunner().invoke(main, ["run", "--dof", "2", "--agents-c", "--form", "tree", "--cycles", "2",
                                    "--no-calibrate"])
    assert bad.exit_code == 2 and "C agents run" in bad.output


# --- late and lost messages ---------------------------------------------------------------------


@needs_libzmq
def test_injected_loss_is_counted_exactly_and_held_by_the_documented_rule(built):
    """Drop 20 % of K_1 -> K_2's messages: K_2 waits its deadline, then uses the link's last values
    (misses = 3 in a row at most). Dropped (sender) = missed (receiver) exactly; the cycles with a
    loss are exactly the cycles whose torques differ from the one-process C on the same samples,
    and every other cycle equals it. (The other nodes keep the long timeout: a hold delays K_2's
    own messages by its deadline, which a downstream deadline as short would count as a miss too.)"""
    cycles = 40
    run = run_controller(3, "recursive", cycles=cycles, agents=built, agent_settings={
        2: {"misses": 3, "deadline": 0.05}, 1: {"drop": "1>2 0.2 2"}})
    dropped, missed = run.losses["dropped"].get("1>2", 0), run.losses["missed"].get("1>2", 0)
    assert 0 < dropped == missed < cycles
    sent = {m["link"]: m for m in run.messages}["1>2"]
    assert sent["sent"] + dropped == sent["received"] + missed == cycles
    import numpy as np

    off = np.abs(run.record.torques - run.reference).max(axis=1) > 1e-12
    assert int(off.sum()) == missed
    assert run.exit_codes == {1: 0, 2: 0, 3: 0} and not agent_children()
    assert run.summary()["lost"] == {"dropped": {"1>2": dropped}, "missed": {"1>2": missed}}


@needs_libzmq
def test_all_messages_lost_is_the_fault_path(built):
    with pytest.raises(RunFault, match=r"K2 faulted: .*link 1>2"):
        run_controller(3, "recursive", cycles=20, agents=built, timeout=2.0, agent_settings={
            2: {"misses": 3, "deadline": 0.05}, 1: {"drop": "1>2 1"}})
    assert not agent_children()
