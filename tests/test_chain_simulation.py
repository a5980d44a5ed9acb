"""Closed-loop simulation of URDF chains: the generated plant against Pinocchio's aba.

The reference integrator is written here: classical RK4 on `pin.aba`, and for the closed loop the
Eq. 4 law by `pin.rnea` sampled every T_s and applied T_d = T_s later (the torque of the initial
state held until then), with the step rule of the simulation (ceil(T_s / 0.1 ms) equal steps).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner
from test_spatial import URDFS, pin_from_chain, pin_from_urdf

from opcount.analysis.analyze import analyze
from opcount.cli import cli as main
from opcount.errors import InvalidInputError, OpcountError
from opcount.model.urdf import chain_from_urdf
from opcount.simulation.chain import make_chain_plant
from opcount.simulation.simulate import Timing, default_scenario, simulate


@pytest.fixture(scope="module")
def ur5():
    path, base, tip = URDFS["ur5"]
    chain = chain_from_urdf(path, base=base, tip=tip)
    return chain, pin_from_urdf(path, chain)


def rk4(model, data, x, tau, h):
    n = model.nv

    def f(y):
        return np.concatenate([y[n:], pin.aba(model, data, y[:n], y[n:], tau)])

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_plant_step_matches_aba(ur5):
    chain, model = ur5
    data = model.createData()
    plant = make_chain_plant(chain)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.normal(size=(2, 6)) * 1.5
        tau = rng.normal(size=6) * 30
        qdd = pin.aba(model, data, q, qd, tau)
        # accelerations: 1e-9 relative to the largest (up to ~3e3 rad/s^2 at these states)
        np.testing.assert_allclose(plant.accel(q, qd, tau), qdd, rtol=0, atol=1e-9 * max(1, np.max(np.abs(qdd))))
        x = np.concatenate([q, qd])
        ref = rk4(model, data, x.copy(), tau, 1e-4)
        trace = np.empty((1, 12))
        assert plant.integrator(x, trace)(tau, 1e-4, 1, 0) == -1
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(trace[0], x)


def test_mass_matrix_matches_crba(ur5):
    chain, model = ur5
    data = model.createData()
    q = np.linspace(-1, 1, 6)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(make_chain_plant(chain).mass_matrix(q), M, rtol=0, atol=1e-9)


def reference_loop(model, scenario, ts, duration, h_max=1e-4):
    """Eq. 4 by rnea, sampled every ts, applied ts later, RK4 on aba: q at every period's end."""
    data = model.createData()
    kp, kv = np.array(scenario.kp), np.array(scenario.kv)
    x = scenario.initial_state()
    n = len(kp)
    steps = math.ceil(ts / h_max - 1e-9)
    held = None
    out = []
    for k in range(round(duration / ts)):
        q_des, qd_des, qdd_des = (np.array(v) for v in scenario.trajectory.at(k * ts))
        q, qd = x[:n], x[n:]
        u = qdd_des + kv * (qd_des - qd) + kp * (q_des - q)
        tau = pin.rnea(model, data, q, qd, u).copy()
        applied = tau if held is None else held  # until the first torque arrives: the initial one
        held = tau
        for _ in range(steps):
            x = rk4(model, data, x, applied, ts / steps)
        out.append(x[:n].copy())
    return np.array(out)


@pytest.mark.parametrize("controller", ["central", "distributed"])
def test_closed_loop_matches_aba_over_one_second(ur5, controller):
    chain, model = ur5
    scenario = default_scenario(chain, duration=1.0, initial_error=0.05)
    ts = 2e-3
    result = simulate(scenario, [controller], Timing(ts=ts, td=ts))
    run = result.run(controller)
    assert run.diverged is None and run.backend == "c"
    ref = reference_loop(model, scenario, ts, 1.0)
    ends = [int(np.argmin(np.abs(run.times - (k + 1) * ts))) for k in range(len(ref))]
    np.testing.assert_allclose(run.times[ends], ts * np.arange(1, len(ref) + 1), rtol=0, atol=1e-12)
    assert np.max(np.abs(run.q[ends] - ref)) < 1e-8
    # the loop did work: the initial error of 0.05 rad decays
    assert np.max(np.abs(run.error[-1])) < 1e-3


def test_costs_follow_the_chain_counts(ur5):
    chain, _ = ur5
    cse = [c.ops.cost(1, 4) for c in analyze(chain, "cse", control_law=True).controllers]
    tree = [c.ops.cost(1, 4) for c in analyze(chain, "tree", control_law=True).controllers]
    (central,) = [c.ops.cost(1, 4) for c in analyze(chain, "central", control_law=True).controllers]
    honest, paper = Timing(accounting="honest"), Timing(accounting="paper")
    assert honest.resolve("distributed", chain)[2] == max(cse)
    assert honest.resolve("central", chain)[2] == central
    assert paper.resolve("distributed", chain)[2] == max(tree)
    assert paper.resolve("central", chain)[2] == sum(tree)
    assert paper.resolve("pid", chain)[2] == 5 + 4 * 4
    assert honest.resolve("distributed", chain)[1] == pytest.approx(max(cse) * 1e-6)


def test_planar_only_controllers_are_refused(ur5):
    chain, _ = ur5
    with pytest.raises(InvalidInputError, match="not available for a chain"):
        simulate(default_scenario(chain, duration=0.01), ["paper"])


def test_a_chain_too_long_to_compile_is_refused_before_any_work(monkeypatch):
    import opcount.simulation.chain as chain_module
    from opcount.model.families import family_chain
    from opcount.simulation.simulate import MAX_COMPILED_CHAIN_DOF

    def no_generation(*args, **kwargs):
        raise AssertionError("generated C for a chain that is refused")

    monkeypatch.setattr(chain_module, "generate_chain", no_generation)
    chain = family_chain("spatial", MAX_COMPILED_CHAIN_DOF + 1)
    for controllers in (["pid"], ["central"]):  # the plant alone is generated C
        with pytest.raises(InvalidInputError) as exc:
            simulate(default_scenario(chain, duration=0.01), controllers)
        assert f"above {MAX_COMPILED_CHAIN_DOF}" in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("robot", ["ur5", "pendulum"])
def test_recursive_controller_runs_the_central_trajectory(robot):
    """The recursive split computes the same torques (every quantity once, in sweeps): at the same
    T_s and T_d its closed loop is the central controller's."""
    path, base, tip = URDFS[robot]
    chain = chain_from_urdf(path, base=base, tip=tip)
    scenario = default_scenario(chain, duration=0.5, initial_error=0.05)
    result = simulate(scenario, ["recursive", "central"], Timing(accounting="honest"))
    rec, cen = result.run("recursive"), result.run("central")
    assert rec.backend == "c" and rec.diverged is None and cen.diverged is None
    assert rec.td == cen.td  # no hop latency: the sweeps cost exactly the central controller's work
    np.testing.assert_allclose(rec.q, cen.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.tau, cen.tau, rtol=0, atol=1e-9 * max(1.0, np.abs(cen.tau).max()))


def test_recursive_delay_is_both_sweeps_and_their_hops(ur5):
    chain, _ = ur5
    steps = sum(c.ops.cost(1, 4) for c in analyze(chain, "recursive", control_law=True).controllers)
    T, H = 1e-6, 2e-5
    for accounting in ("honest", "paper"):
        ts, td, cost, basis = Timing(accounting, T, hop_latency=H).resolve("recursive", chain)
        assert cost == steps and td == pytest.approx(steps * T + 2 * (6 - 1) * H) and ts == td
        assert "10 hops" in basis


def test_divergence_is_a_status(ur5):
    chain, _ = ur5
    result = simulate(default_scenario(chain, duration=1.0, initial_error=0.1), ["central"],
                      Timing(td=0.3, ts=0.05), divergence_limit=0.5)
    run = result.run("central")
    assert run.diverged and "error above 0.5 rad" in run.diverged
    table = result.to_pandas()
    assert set(table["status"]) == {"diverged"} and set(table["rms_error"]) == {"diverged"}
    assert result.to_dict()["runs"][0]["rms_error"] is None


def test_panda_defaults_track_without_tuning():
    path, _, tip = URDFS["panda"]
    chain = chain_from_urdf(path, tip=tip)
    result = simulate(default_scenario(chain, duration=0.5), ["central", "distributed", "pid"],
                      Timing(accounting="honest"))
    for run in result.runs:
        assert run.diverged is None
    assert result.rms("central") < 1e-3 and result.rms("distributed") < 1e-3
    assert result.rms("pid") < 0.05
    # the plant is the chain's: Pinocchio's aba on the same chain (fingers locked, carried by link 7)
    model = pin_from_chain(chain)
    q = np.full(7, 0.3)
    qd = np.linspace(-1, 1, 7)
    tau = np.linspace(5, -5, 7)
    friction = np.array([j.viscous for j in chain.joints]) * qd
    np.testing.assert_allclose(make_chain_plant(chain).accel(q, qd, tau),
                               pin.aba(model, model.createData(), q, qd, tau - friction), rtol=0, atol=1e-9)


def test_cli_ur5_every_controller_json(tmp_path):
    path, _, tip = URDFS["ur5"]
    out = tmp_path / "ur5.json"
    done = CliRunner().invoke(main, ["simulate", "--urdf", str(path), "--tip", tip, "--duration", "0.05",
                                     "-c", "central", "-c", "distributed", "-c", "pid", "--format", "json",
                                     "-o", str(out), "--csv", str(tmp_path / "ur5.csv")])
    assert done.exit_code == 0, done.output
    data = json.loads(out.read_text())
    assert data["dof"] == 6 and data["accounting"] == "honest" and data["arm"]["chain"] == "ur5"
    assert [r["controller"] for r in data["runs"]] == ["central", "distributed", "pid"]
    assert all(r["status"] == "ok" and len(r["rms_error"]) == 6 for r in data["runs"])
    header = (tmp_path / "ur5.csv").read_text().splitlines()[0].split(",")
    assert "q6" in header and "tau6" in header


@pytest.mark.parametrize("args, message", [
    (["-c", "paper"], "planar arm's only"),
    (["--dof", "3"], "describe the planar arm"),
    (["--backend", "python"], "generated C only"),
    (["--numeric-inertia"], "do not apply"),
    (["--kp", "1,2"], "need 1 or 6 values"),
    (["--snap", "1e-6"], "default snap"),
])
def test_cli_bad_input_one_line(args, message):
    path, _, tip = URDFS["ur5"]
    done = CliRunner().invoke(main, ["simulate", "--urdf", str(path), "--tip", tip, "--duration", "0.01", *args])
    assert done.exit_code == 2
    lines = done.output.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.output


def test_cli_simulates_the_recursive_controller(tmp_path):
    path = URDFS["pendulum"][0]
    done = CliRunner().invoke(main, ["simulate", "--urdf", str(path), "--duration", "0.05", "-c", "recursive",
                                     "-c", "central", "--hop-latency", "1e-4", "--format", "json"])
    assert done.exit_code == 0, done.output
    runs = {r["controller"]: r for r in json.loads(done.stdout)["runs"]}
    assert runs["recursive"]["status"] == "ok"
    assert runs["recursive"]["td"] == pytest.approx(runs["central"]["td"] + 2 * 1e-4)


def test_chain_pid_loop_in_c_equals_the_python_loop(ur5):
    from dataclasses import replace

    from opcount.simulation import simulate as sim
    from opcount.simulation.controllers import make_controller

    chain, _ = ur5
    scenario = default_scenario(chain, duration=0.05, initial_error=0.02)
    plant = make_chain_plant(chain)
    pid, _ = make_controller("pid", chain, scenario.kp, scenario.kv, scenario.resolved_pid_gains())
    assert pid.backend == "c"
    ts = td = 21e-6
    c_run = sim._run(pid, plant, scenario, ts, td, 1e-4, 10.0, None)
    py_run = sim._run(replace(pid, backend="python"), plant, scenario, ts, td, 1e-4, 10.0, None)
    np.testing.assert_allclose(c_run[0], py_run[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(c_run[1], py_run[1], rtol=0, atol=1e-12)
    assert c_run[3] is None and py_run[3] is None and c_run[4] == py_run[4]


def test_chain_library_is_kept_in_the_cache(ur5, tmp_path, monkeypatch):
    from opcount.simulation.chain import chain_library

    chain, model = ur5
    monkeypatch.setenv("OPCOUNT_CACHE", str(tmp_path))
    chain_library.cache_clear()
    try:
        q = np.linspace(-0.5, 0.5, 6)
        first = make_chain_plant(chain).mass_matrix(q)
        kept = sorted(p.name for p in tmp_path.iterdir())
        assert [n.rsplit(".", 1)[1] for n in kept] == ["cdef", "so"] and all(n.startswith("chain-central-6-")
                                                                               for n in kept)
        chain_library.cache_clear()
        np.testing.assert_array_equal(make_chain_plant(chain).mass_matrix(q), first)  # loaded from the cache
        assert str(tmp_path) in str(chain_library(chain, "central")[0].path)
    finally:
        chain_library.cache_clear()


def test_prismatic_joints_are_named_with_their_units():
    from opcount.model.dh import chain_from_dh

    rows = [dict(type="R", alpha=0.0, a=0.5, d=0.0, theta=0.0, mass=2.0),
            dict(type="P", alpha=math.pi / 2, a=0.0, d=0.2, theta=0.0, mass=1.0)]
    chain = chain_from_dh(rows)
    result = simulate(default_scenario(chain, duration=0.02), ["central"])
    assert any("joint 2 prismatic" in n and "in m (not rad)" in n for n in result.notes), result.notes
    assert not any("prismatic" in n for n in simulate(default_scenario(family_chain_rr(), duration=0.02),
                                                      ["central"]).notes)


def family_chain_rr():
    from opcount.model.families import family_chain

    return family_chain("spatial", 2)


def test_a_struct_field_without_a_value_is_an_error_not_a_zero(ur5, monkeypatch):
    # Every field of the generated parameter struct must be filled from the derivation; one the
    # derivation no longer names (here: the masses) would otherwise simulate massless links.
    import opcount.simulation.chain as sim_chain

    chain, _ = ur5
    real = sim_chain.derive_chain

    def without_masses(*args, **kwargs):
        derived = real(*args, **kwargs)
        kept = tuple((s, v) for s, v in derived.parameters if not s.name.startswith("m_"))
        return type("Derived", (), {"parameters": kept})()

    compiled, _ = sim_chain.chain_library(chain, "central")
    monkeypatch.setattr(sim_chain, "derive_chain", without_masses)
    with pytest.raises(OpcountError, match=r"no value for parameter field\(s\) m\b"):
        sim_chain._parameters(compiled, chain)
