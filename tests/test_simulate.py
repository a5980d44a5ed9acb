"""Closed-loop simulation: Eq. 5 in the limit, discrete-time effects (Eqs. 7-8), the baselines,
the CLI. Expectations come from the analytic error of Eq. 5 and from physics, not from runs."""

import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from opcount import PlanarArm, default_arm
from opcount.cli import cli
from opcount.codegen.build import Gains
from opcount.counting.forms import controller_counts
from opcount.errors import InvalidInputError
from opcount.simulation.controllers import controller_cost, python_law
from opcount.simulation.simulate import Timing, critically_damped_error, default_scenario, simulate, sweep_time_per_unit
from opcount.simulation.trajectory import default_trajectory


def random_arm(seed, n=6):
    rng = np.random.default_rng(seed)
    return PlanarArm(rng.uniform(0.5, 5.0, n), rng.uniform(0.3, 2.0, n), 9.81)


# --- Eq. 5: with T_d = 0 and a small T_s the error is the critically damped response ---------------

CASES = [  # arm, trajectory amplitude (rad), initial error (rad)
    pytest.param(default_arm(3), 0.5, 0.02, id="3R-paper"),
    pytest.param(random_arm(1), 0.1, 0.01, id="6R-random-1"),
    pytest.param(random_arm(2), 0.1, 0.01, id="6R-random-2"),
]


@pytest.mark.parametrize("arm, amplitude, e0", CASES)
def test_no_delay_follows_eq5_and_distributed_equals_central(arm, amplitude, e0):
    kp = 100.0
    scenario = default_scenario(arm, duration=1.5, kp=kp, initial_error=e0,
                                trajectory=default_trajectory(arm.dof, amplitude=amplitude))
    result = simulate(scenario, ["distributed", "central"], Timing(ts=1e-3, td=0.0))
    d, c = result.run("distributed"), result.run("central")
    assert d.backend == c.backend == "c"
    assert np.array_equal(d.times, c.times)
    assert np.max(np.abs(d.q - c.q)) < 1e-9
    expected = critically_damped_error(d.times, e0, 0.0, kp)
    assert np.max(np.abs(d.error - expected[:, None])) < 1e-4


@pytest.mark.parametrize("arm", [default_arm(3), random_arm(1)], ids=["3R-paper", "6R-random-1"])
def test_eq5_deviation_is_the_zero_order_hold(arm):
    # Halving T_s halves the deviation from Eq. 5: it is the sampling, first order in T_s. Here at
    # a larger initial error and, on 6R, the default 0.5 rad motion, where at 1 ms it is 2e-4 (3R)
    # and 2e-3 (6R): 1e-4 at 1 ms holds only for the smaller errors and motions above.
    kp, e0 = 100.0, 0.1
    devs = []
    for ts in (1e-3, 5e-4, 2.5e-4):
        result = simulate(default_scenario(arm, duration=1.0, kp=kp, initial_error=e0), ["distributed"],
                          Timing(ts=ts, td=0.0))
        r = result.run("distributed")
        devs.append(np.max(np.abs(r.error - critically_damped_error(r.times, e0, 0.0, kp)[:, None])))
    assert 1.8 < devs[0] / devs[1] < 2.2 and 1.8 < devs[1] / devs[2] < 2.2


def test_initial_rate_error_enters_eq5():
    kp, e0, ed0 = 64.0, 0.01, -0.05
    result = simulate(default_scenario(duration=1.0, kp=kp, initial_error=e0, initial_rate_error=ed0),
                      ["central"], Timing(ts=2.5e-4, td=0.0))
    r = result.run("central")
    assert np.max(np.abs(r.error - critically_damped_error(r.times, e0, ed0, kp)[:, None])) < 2e-5


# --- the zero-order hold and the delay --------------------------------------------------------------


def test_torque_switches_only_at_sample_plus_delay():
    ts, td = 1e-3, 3e-4
    r = simulate(default_scenario(duration=0.05), ["distributed"], Timing(ts=ts, td=td)).run("distributed")
    changes = np.flatnonzero(np.any(np.diff(r.tau, axis=0) != 0, axis=1)) + 1
    # a row's torque is the one held during the step ending there: a switch at t shows on the
    # first row after t, so the step start r.times[row - 1] is the switch time
    starts = r.times[changes - 1]
    phase = (starts - td) / ts
    assert len(changes) >= 45
    assert np.allclose(phase, np.round(phase), atol=1e-6)


def test_delay_longer_than_period_is_pipelined():
    r = simulate(default_scenario(duration=0.2), ["central"], Timing(ts=1e-3, td=2.5e-3)).run("central")
    assert r.diverged is None and r.samples == 200


# --- the baselines and the paper's claims --------------------------------------------------------


@pytest.fixture(scope="module")
def paper_scenario_run():
    return simulate(default_scenario(duration=5.0), ["distributed", "pid", "paper"], Timing(ts=1e-3))


def test_pid_clearly_worse_than_distributed(paper_scenario_run):
    r = paper_scenario_run
    assert r.rms("pid") > 10 * r.rms("distributed")


def test_paper_form_error_is_its_omission(paper_scenario_run):
    r = paper_scenario_run
    assert r.rms("paper") > 100 * r.rms("distributed")
    # joint 1 of the paper misses the weight of link 3 and beyond: gravity alone makes it wrong
    assert r.run("paper").rms_error()[0] > 1e-2


def test_paper_form_is_harmless_for_two_links():
    # The paper's balance is exact for N <= 2, so its controller tracks like the correct one.
    arm = PlanarArm([10, 10], [5, 6])
    r = simulate(default_scenario(arm, duration=2.0), ["distributed", "paper"], Timing(ts=1e-3, td=0.0))
    assert np.max(np.abs(r.run("paper").q - r.run("distributed").q)) < 1e-9


def test_paper_accounting_distributed_beats_central():
    # 5 us per cost unit: T_d of 7.4 ms (distributed) against 11.4 ms (central)
    r = simulate(default_scenario(duration=5.0), ["distributed", "central"],
                 Timing(accounting="paper", time_per_unit=5e-6))
    d, c = r.run("distributed"), r.run("central")
    tree = [x.ops.cost(1, 4) for x in controller_counts(3, "tree", control_law=True)]
    assert d.td == pytest.approx(max(tree) * 5e-6) and c.td == pytest.approx(sum(tree) * 5e-6)
    assert d.ts == d.td and c.ts == c.td
    assert r.rms("distributed") < r.rms("central")
    assert any("distributed T_d" in n and "central T_d" in n for n in r.notes)


def test_honest_accounting_states_both_delays():
    r = simulate(default_scenario(duration=2.0), ["distributed", "central"],
                 Timing(accounting="honest", time_per_unit=5e-6))
    d, c = r.run("distributed"), r.run("central")
    # joint 1's cse controller computes every quantity: it is the central controller's work
    assert d.cost == controller_cost("central", 3, "honest").cost
    assert d.td == c.td
    assert r.rms("distributed") == pytest.approx(r.rms("central"), rel=1e-9)
    (line,) = [n for n in r.notes if "distributed T_d" in n]
    assert "central T_d" in line and line.count("RMS error") == 2


def test_pid_delay_is_its_own_cost():
    r = simulate(default_scenario(duration=0.01), ["pid"], Timing(time_per_unit=1e-6))
    assert r.run("pid").td == pytest.approx(21e-6)  # 5 adds + 4 mults * 4


def test_pid_on_a_long_arm_is_unstable_only_when_sampled_coarsely():
    # Default PID gains are sized on M_ii; the effective inertia 1/(M^-1)_ii of the 6R arm is up
    # to 100x smaller, so kv T_s / J_eff > 2 at 1 kHz. At 100 kHz the same loop is stable. The
    # plant step follows the fast mode, so the divergence is the sampling, not the integrator.
    s = default_scenario(default_arm(6), duration=0.1)
    fast = simulate(s, ["pid"], Timing(ts=1e-5, td=0.0)).run("pid")
    slow = simulate(s, ["pid"], Timing(ts=1e-3, td=0.0)).run("pid")
    assert fast.diverged is None and slow.diverged
    assert fast.plant_step < 1e-4 and slow.plant_step == fast.plant_step


def test_divergence_is_reported_not_numbered():
    # 20 us per unit: the central controller waits 45 ms, far beyond what kp = 100 tolerates
    r = simulate(default_scenario(duration=10.0), ["distributed", "central"], Timing(time_per_unit=2e-5))
    assert r.run("distributed").diverged is None
    assert r.run("central").diverged
    frame = r.to_pandas()
    rows = frame[frame.controller == "central"]
    assert set(rows.rms_error) == {"diverged"} and set(rows.max_error) == {"diverged"}
    assert rows.status.str.startswith("diverged").all()
    doc = r.to_dict()
    (central,) = [x for x in doc["runs"] if x["controller"] == "central"]
    assert central["rms_error"] is None and central["status"] == "diverged"
    json.dumps(doc)


def test_python_fallback_matches_c():
    s = default_scenario(duration=0.3, initial_error=0.05)
    c = simulate(s, ["distributed", "central", "paper"], Timing(ts=1e-3, td=2e-4))
    p = simulate(s, ["distributed", "central", "paper"], Timing(ts=1e-3, td=2e-4), backend="python")
    assert p.plant_backend == "python"
    for name in ("distributed", "central", "paper"):
        assert p.run(name).backend == "python"
        assert np.max(np.abs(p.run(name).q - c.run(name).q)) < 1e-9


def test_python_law_joint_matches_compiled_generated_code():
    from opcount.simulation.controllers import c_law

    arm = random_arm(5, 4)
    rng = np.random.default_rng(0)
    args = [rng.normal(size=4).tolist() for _ in range(5)]
    kp, kv = [100.0] * 4, [20.0] * 4
    for form in ("cse", "paper"):
        py, cc = python_law(arm, form, kp, kv), c_law(arm, form, kp, kv)
        assert np.allclose(py.joints(*args), cc.joints(*args), rtol=1e-12, atol=1e-9)
        assert np.allclose(py.central(*args), cc.central(*args), rtol=1e-12, atol=1e-9)
        assert cc.joint(2, *args) == pytest.approx(cc.joints(*args)[1], rel=1e-15)


def test_no_compiler_falls_back_and_says_so(monkeypatch):
    from opcount.simulation import controllers as controllers
    from opcount.simulation import plant as plant

    monkeypatch.setenv("CC", "/nonexistent/cc")
    plant._c_library.cache_clear()
    controllers._compiled.cache_clear()
    try:
        r = simulate(default_scenario(duration=0.05), ["distributed", "central"], Timing(ts=1e-3))
    finally:
        monkeypatch.undo()
        plant._c_library.cache_clear()
        controllers._compiled.cache_clear()
    assert r.plant_backend == "python"
    assert all(run.backend == "python" for run in r.runs)
    assert any("plant" in n and "Python" in n for n in r.notes)
    assert any("distributed" in n and "Python" in n for n in r.notes)


def test_sweep_rms_grows_with_delay():
    s = default_scenario(duration=2.0)
    sweep = sweep_time_per_unit(s, [1e-6, 4e-6], ["distributed", "central"], Timing())
    frame = sweep.to_pandas()
    for name in ("distributed", "central"):
        rows = frame[frame.controller == name]
        assert list(rows.td_ms) == sorted(rows.td_ms)
        assert float(rows.rms_error.iloc[0]) < float(rows.rms_error.iloc[1])


# --- the CLI ----------------------------------------------------------------------------------------


def run_cli(*args):
    return CliRunner().invoke(cli, ["simulate", *args], catch_exceptions=False)


def test_cli_json_csv_and_plot(tmp_path):
    series_path, fig_path = tmp_path / "series.csv", tmp_path / "fig.png"
    res = run_cli("--duration", "0.5", "--ts", "1e-3", "--format", "json", "--csv", str(series_path),
                  "--plot", str(fig_path))
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert {r["controller"] for r in doc["runs"]} == {"distributed", "central", "pid", "paper"}
    series = pd.read_csv(series_path)
    assert set(series.controller) == {"distributed", "central", "pid", "paper"}
    assert {"t", "q_des1", "q1", "error1", "tau1"} <= set(series.columns)
    assert fig_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    assert matplotlib.image.imread(fig_path).shape[0] > 100


@pytest.mark.parametrize("fmt", ["table", "markdown", "csv"])
def test_cli_formats(fmt):
    res = run_cli("--duration", "0.2", "--ts", "1e-3", "-c", "distributed", "-c", "pid", "--format", fmt)
    assert res.exit_code == 0
    assert "distributed" in res.stdout and "pid" in res.stdout


def test_cli_sweep_plot(tmp_path):
    fig_path = tmp_path / "sweep.svg"
    res = run_cli("--duration", "0.5", "-c", "distributed", "-c", "central", "--sweep-time-per-unit", "1e-6,2e-6",
                  "--plot", str(fig_path), "--format", "csv")
    assert res.exit_code == 0
    frame = pd.read_csv(io.StringIO(res.stdout), comment="#")
    assert len(frame) == 4
    assert fig_path.read_text().lstrip().startswith("<?xml")


def test_cli_diverged_prints_no_number():
    res = run_cli("-c", "central", "--time-per-unit", "2e-5", "--duration", "10", "--format", "csv")
    assert res.exit_code == 0
    frame = pd.read_csv(io.StringIO(res.stdout), comment="#")
    # CSV headers carry units
    assert set(frame["rms_error [rad]"]) == {"diverged"} and set(frame["max_error [rad]"]) == {"diverged"}
    assert "central diverged" in res.stderr
    assert "--accounting honest" in res.stderr  # says what to try


@pytest.mark.parametrize("args, message", [
    (["--duration", "-1"], "duration"),
    (["--ts", "0"], "T_s"),
    (["--ts", "-1e-3"], "T_s"),
    (["--masses", "1,2", "--lengths", "1"], "length"),
    (["--kp", "1,2"], "kp"),
    (["--td", "-1"], "T_d"),
    (["--plot", "fig.txt"], "png"),
    (["--time-per-unit", "0"], "T_s"),
    (["--duration", "abc"], "number"),
    (["--amplitude", "1,2"], "amplitude"),
    (["--pid-kp", "1"], "pid"),
    (["--sweep-time-per-unit", "1e-6,-1"], "positive"),
])
def test_cli_bad_input_one_line_exit_2(args, message):
    res = CliRunner().invoke(cli, ["simulate", *args])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message.lower() in lines[0].lower(), lines
    assert "Traceback" not in res.output


def test_cli_bad_input_keeps_existing_files(tmp_path):
    keep = tmp_path / "keep.csv"
    keep.write_text("precious\n")
    res = CliRunner().invoke(cli, ["simulate", "--duration", "-1", "--csv", str(keep), "--plot",
                                   str(tmp_path / "p.png")])
    assert res.exit_code == 2
    assert keep.read_text() == "precious\n"
    assert not (tmp_path / "p.png").exists()


def test_defaults_are_documented_values():
    s = default_scenario()
    assert s.arm == default_arm(3)
    assert s.kv == tuple(2 * math.sqrt(k) for k in s.kp)
    t = s.trajectory
    assert t.amplitude == (0.5,) * 3 and t.frequency == (0.2,) * 3


# --- guards: bad input and too much work get one line, before anything is built or run -------------


def _no_work(monkeypatch):
    """Make compiling the plant or running a controller fail the test: a guard must come first."""
    from opcount.simulation import simulate as sim

    def refuse(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(sim, "make_plant", refuse)
    monkeypatch.setattr(sim, "_run", refuse)


def one_error_line(res):
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert "Traceback" not in res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("opcount: error: "), lines
    return lines[0]


@pytest.mark.parametrize("args, words", [
    (["--ts", "1e-12"], ["1e+13 controller samples", "limit 2,000,000", "--ts"]),
    (["--ts", "1e-8", "--duration", "0.1"], ["1e+07 controller samples", "--ts", "--duration"]),
    (["--td", "1e-300"], ["controller samples", "limit"]),
    (["--time-per-unit", "1e-300"], ["controller samples", "limit"]),
    (["--td", "5e-324"], ["more than 1e308 controller samples"]),  # T_s below float resolution
    (["--kv", "1e12"], ["plant steps", "limit 10,000,000 for n = 3", "reduced", "gains"]),
    (["--kp", "1e300", "-c", "distributed"], ["plant steps", "reduced", "gains"]),
    (["--plant-step", "1e-300", "--ts", "1e-3"], ["plant steps", "--plant-step"]),
    (["--ts", "1e-3", "--plant-step", "1e-7"], ["1e+08 plant steps", "--plant-step"]),
    (["--sweep-time-per-unit", "1e-6,1e-300"], ["at 1e-300 s per unit", "controller samples"]),
])
def test_cli_too_much_work_is_refused_before_any_work(monkeypatch, args, words):
    _no_work(monkeypatch)
    line = one_error_line(CliRunner().invoke(cli, ["simulate", *args]))
    assert all(w.lower() in line.lower() for w in words), line


def test_work_limits_are_exact_and_admit_the_documented_runs():
    from opcount.simulation.simulate import MAX_SAMPLES, _check_all, check_work, max_plant_steps

    s = default_scenario(duration=1.0)
    check_work("pid", s, 1.0 / MAX_SAMPLES, 1e-4, 1e-4)  # exactly the limit
    with pytest.raises(InvalidInputError, match="2e\\+06 controller samples"):
        check_work("pid", s, 1.0 / (MAX_SAMPLES + 1), 1e-4, 1e-4)
    assert max_plant_steps(3) == 10_000_000 and max_plant_steps(6) == 5_000_000
    # README and tests: the 10 s default runs (pid at 47.6 kHz), --ts 1e-3, the 6R pid at 100 kHz
    everything = ("distributed", "central", "pid", "paper", "recursive")
    for timing in (Timing(), Timing("honest"), Timing(ts=1e-3), Timing(time_per_unit=2e-5)):
        _check_all(default_scenario(), everything, timing, 1e-4)
    _check_all(default_scenario(default_arm(6), duration=0.1), ["pid"], Timing(ts=1e-5, td=0.0), 1e-4)


@pytest.mark.parametrize("args, words, absent", [
    (["--kp", "-1"], ["kp", ">= 0", "-1"], "math"),
    (["--kp", "-1", "-c", "pid", "--ts", "1e-3"], ["kp", ">= 0"], "math"),
    (["--kp", "1e300"], ["pid gains", "overflow"], "overflowerror"),
    (["-c", "pid", "--ts", "1e-3", "--pid-kp", "-1", "--pid-kv", "1", "--pid-ki", "1"],
     ["pid gains", ">= 0", "pid kp = -1"], "math"),
    (["-c", "pid", "--ts", "1e-3", "--pid-kp", "1", "--pid-kv", "1", "--pid-ki", "-2"],
     ["pid gains", "pid ki = -2"], "math"),
    # T_s = T_d = 0: the hint names the input that made it zero
    (["--td", "0"], ["--td 0", "a positive --td"], "time per unit"),
    (["--time-per-unit", "0"], ["time per unit of 0", "--time-per-unit"], "--td 0"),
    (["-c", "pid", "--add-cost", "0", "--mul-cost", "0"], ["cost of 0 units", "cost weights"], "time per unit"),
    (["-c", "recursive", "--time-per-unit", "0"], ["hop latency", "--hop-latency"], "--td 0"),
    # list options name the option as typed, once
    (["--sweep-time-per-unit", "1e-6,x"], ["'--sweep-time-per-unit'", "'x' is not a number"], "--sweep:"),
    (["--sweep-time-per-unit", ""], ["'--sweep-time-per-unit'"], "--sweep:"),
    (["--sweep-time-per-unit", "0"], ["'--sweep-time-per-unit'", "positive"], "--sweep:"),
    (["--kp", "1,x"], ["'--kp'", "'x' is not a number"], "--kp: "),
])
def test_cli_bad_gains_timing_and_lists_one_clear_line(monkeypatch, args, words, absent):
    _no_work(monkeypatch)
    line = one_error_line(CliRunner().invoke(cli, ["simulate", *args]))
    assert all(w.lower() in line.lower() for w in words), line
    assert absent.lower() not in line.lower(), line


def test_api_rejects_negative_gains():
    with pytest.raises(InvalidInputError, match="kp = -1"):
        default_scenario(kp=-1.0)
    with pytest.raises(InvalidInputError, match="kv = -2"):
        default_scenario(kv=-2.0)
    with pytest.raises(InvalidInputError, match="pid kv = -1"):
        default_scenario(pid_gains=(1.0, -1.0, 1.0))


def test_delay_below_float_resolution_runs():
    r = simulate(default_scenario(duration=0.02), ["distributed"], Timing(ts=1e-3, td=1e-320)).run("distributed")
    assert r.diverged is None and r.samples == 20


@pytest.mark.parametrize("accounting, words", [
    ("paper", ["199 units", "under either accounting", "inlined trees", "central: 2276 units"]),
    ("honest", ["199 units", "under either accounting", "honest central"]),
])
def test_recursive_states_its_cost_basis(accounting, words):
    r = simulate(default_scenario(duration=0.02), ["recursive"], Timing(accounting, ts=1e-3))
    (line,) = [n for n in r.notes if n.startswith("recursive: T_d from")]
    assert all(w in line for w in words), line
    fixed = simulate(default_scenario(duration=0.02), ["recursive"], Timing(accounting, ts=1e-3, td=1e-4))
    assert any(n.startswith("recursive: T_d from --td") for n in fixed.notes)


def test_progress_bars_are_labelled_by_controller(monkeypatch):
    import importlib

    labels = []

    def track(iterable, total, description):
        labels.append(description)
        return iterable

    monkeypatch.setattr(importlib.import_module("opcount.cli.simulate"), "track", track)
    res = run_cli("--duration", "0.02", "--ts", "1e-3", "-c", "distributed", "-c", "pid", "--format", "csv")
    assert res.exit_code == 0, res.output
    res = run_cli("--duration", "0.02", "-c", "distributed", "-c", "central", "--sweep-time-per-unit", "1e-5,2e-5",
                  "--format", "csv")
    assert res.exit_code == 0, res.output
    names = ("distributed", "central", "pid")
    assert len(labels) == 6 and all(sum(n in d for n in names) == 1 for d in labels), labels
    assert [n for d in labels for n in names if n in d] == ["distributed", "pid", "distributed", "central",
                                                            "distributed", "central"]
    assert "1e-05 s per unit" in labels[2] and "2e-05 s per unit" in labels[5]


# --- bounds, the mass matrix, clashing outputs, a broken environment, the API boundary -------------


@pytest.mark.filterwarnings("error")  # a numpy warning would fail the run
@pytest.mark.parametrize("args, words", [
    (["--time-per-unit", "1e308", "-c", "distributed"], ["time per unit", "at most 1e+12"]),
    (["--sweep-time-per-unit", "1e308", "-c", "distributed"], ["time per unit", "at most 1e+12"]),
    (["--ts", "1e13"], ["T_s", "at most 1e+12"]),
    (["--td", "1e308"], ["T_d", "at most 1e+12"]),
    (["--hop-latency", "1e308", "-c", "recursive"], ["hop latency", "at most"]),
    (["--frequency", "1e308", "-c", "central"], ["frequency", "1e+06 hz"]),
    (["--offset", "1e308", "-c", "central"], ["offset", "1000 rad"]),
    (["--amplitude", "-2e3"], ["amplitude", "1000 rad"]),
    (["--phase", "1e4"], ["phase", "1000 rad"]),
    (["--initial-error", "1e300"], ["initial error", "1000 rad"]),
    (["--initial-rate-error", "1e11"], ["initial rate error", "1e+10 rad/s"]),
])
def test_cli_absurd_times_and_trajectories_refused(monkeypatch, args, words):
    _no_work(monkeypatch)
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--duration", "1", *args]))
    assert all(w.lower() in line.lower() for w in words), line


@pytest.mark.filterwarnings("error")
def test_runs_at_the_bounds_are_finite_and_quiet():
    s = default_scenario(duration=0.01, trajectory=default_trajectory(3, amplitude=1e3, frequency=1e6, offset=1e3),
                         initial_error=1e3, initial_rate_error=1e10)
    r = simulate(s, ["central", "pid"], Timing(time_per_unit=1e12, add_cost=1e12, mul_cost=1e12, ts=1e-3))
    assert all(math.isfinite(run.td) and np.isfinite(run.q_des).all() for run in r.runs)
    r.to_pandas()
    assert simulate(s, ["central"], Timing(ts=1e-3, td=1e12)).run("central").td == 1e12


@pytest.mark.parametrize("args", [
    ["--lengths", "1e-170,1,1", "-c", "pid"],
    ["--dof", "1", "--lengths", "1e-200", "-c", "pid"],
    ["--dof", "1", "--lengths", "1e-200", "-c", "central"],
])
def test_cli_singular_mass_matrix_one_line(monkeypatch, args):
    _no_work(monkeypatch)
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--duration", "1", *args]))
    assert "mass matrix of this arm is singular to double precision" in line, line


@pytest.mark.parametrize("args", [
    ["--csv", "x.png", "--plot", "x.png"],
    ["--csv", "a.csv", "--output", "a.csv"],
    ["--plot", "p.svg", "-o", "./p.svg"],
    ["--csv", "link.csv", "--output", "real.csv"],  # a symlink to the other
])
def test_cli_two_outputs_on_one_file_refused(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "real.csv").write_text("keep\n")
    (tmp_path / "link.csv").symlink_to("real.csv")
    _no_work(monkeypatch)
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--duration", "0.1", *args]))
    assert "name the same file" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]
    assert (tmp_path / "real.csv").read_text() == "keep\n"


@pytest.fixture
def fresh_builds(monkeypatch, tmp_path_factory):
    """The plant and the controllers built anew: their in-process caches emptied before and after,
    and an empty on-disk cache folder."""
    from opcount.simulation import controllers as controllers
    from opcount.simulation import plant as plant

    for f in (plant._c_library, controllers._compiled):
        f.cache_clear()
    monkeypatch.setenv("OPCOUNT_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield monkeypatch
    monkeypatch.undo()
    for f in (plant._c_library, controllers._compiled):
        f.cache_clear()


@pytest.mark.parametrize("cache", ["file", "/proc/opcount-x"])
def test_unusable_cache_folder_one_line_or_python_fallback(tmp_path, fresh_builds, cache):
    from opcount.simulation import simulate as sim

    cache = tmp_path / "file" if cache == "file" else cache
    (tmp_path / "file").write_text("")
    fresh_builds.setenv("OPCOUNT_CACHE", str(cache))
    fresh_builds.setattr(sim, "_run", lambda *a: (_ for _ in ()).throw(AssertionError("ran")))
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--duration", "0.01", "--ts", "1e-3", "-c", "pid",
                                                   "--backend", "c"]))
    assert f"cache folder OPCOUNT_CACHE={cache} is unusable" in line, line
    fresh_builds.undo()
    fresh_builds.setenv("OPCOUNT_CACHE", str(cache))
    r = simulate(default_scenario(duration=0.01), ["pid"], Timing(ts=1e-3))
    assert r.plant_backend == "python" and any("cache folder" in n and "Python" in n for n in r.notes)


def test_compiler_that_writes_no_library_is_a_build_error(tmp_path, fresh_builds):
    from opcount.codegen.build import BuildError, compile_folder
    from opcount.codegen.perjoint import generate, write_generated
    from opcount.simulation.plant import compile_shared

    fresh_builds.setenv("OPCOUNT_CACHE", str(tmp_path / "cache"))
    fresh_builds.setenv("CC", "gcc -fsyntax-only")
    with pytest.raises(BuildError, match="exited 0 but produced no library"):
        compile_shared("int f(void) { return 0; }\n", "opcount-test")
    write_generated(generate(1), tmp_path / "c")
    with pytest.raises(BuildError, match="produced no library"):
        compile_folder(tmp_path / "c", tmp_path / "lib.so")
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--duration", "0.01", "--ts", "1e-3", "-c", "pid",
                                                   "--backend", "c"]))
    assert "produced no library" in line, line


def _joint_control_bad():
    from opcount.codegen.build import ControlInputs, Gains
    from opcount.simulation.controllers import _compiled

    x = ControlInputs(*[[0.0] * 3] * 5)
    _compiled(3, "cse").joint_control("1", default_arm(3), Gains([1.0] * 3, [1.0] * 3), x)


@pytest.mark.parametrize("call, message", [
    (lambda: Timing(time_per_unit="a"), "time per unit must be a number"),
    (lambda: Timing(time_per_unit=1e13), "at most 1e\\+12"),
    (lambda: Timing(add_cost=float("nan")), "add cost"),
    (lambda: Timing(add_cost=-1), "add cost"),
    (lambda: Timing(mul_cost="x"), "mul cost"),
    (lambda: Timing(ts="1e-3x"), "T_s"),
    (lambda: Timing(accounting=None), "accounting"),
    (lambda: simulate(default_scenario(duration=0.01), ["pid"], backend="x"), "unknown backend 'x'"),
    (lambda: simulate(default_scenario(duration=0.01), ["pid"], timing=None), "timing must be a Timing"),
    (lambda: simulate(None), "scenario must be a Scenario"),
    (lambda: simulate(default_scenario(duration=0.01), ["pid"], plant_step="a"), "plant step"),
    (lambda: sweep_time_per_unit(default_scenario(duration=0.01), 1e-6), "sequence of numbers"),
    (lambda: default_scenario(arm=3), "arm must be a PlanarArm"),
    (lambda: default_scenario(duration="long"), "duration"),
    (lambda: default_scenario(pid_gains=1), "pid gains: need \\(kp, kv, ki\\)"),
    (lambda: default_scenario(kp=None), "kp"),
    (lambda: Gains([-1, 1, 1], [1, 1, 1]), "kp must be finite and >= 0"),
    (lambda: Gains([1, 1, 1], [1, float("inf"), 1]), "kv must be finite"),
    (lambda: Gains(1, 1), "sequence of numbers"),
    (_joint_control_bad, "joint must be 1..3, got '1'"),
])
def test_api_bad_arguments_raise_invalid_input(call, message):
    with pytest.raises(InvalidInputError, match=message):
        call()


def test_api_timing_values_are_checked_numbers():
    t = Timing(time_per_unit=2e-6, ts=1e-3, add_cost=1.0)
    with pytest.raises(InvalidInputError, match="time per unit must be a number, got '2e-6'"):
        Timing(time_per_unit="2e-6")  # text is not a number in the API (issue 18); the CLI converts its options
    assert t.time_per_unit == 2e-6 and t.ts == 1e-3 and t.add_cost == 1 and isinstance(t.add_cost, int)
    assert Timing(add_cost=0, mul_cost=0, td=1e-3).add_cost == 0  # weights of 0 are fine with T_d fixed
    assert simulate(default_scenario(duration=0.01), "pid", Timing(ts=1e-3)).runs[0].controller == "pid"


def test_load_folder_of_the_recursive_form(tmp_path):
    from opcount.codegen.build import load_folder
    from opcount.codegen.recursive import RecursiveLibrary
    from opcount.simulation.controllers import _compiled

    res = CliRunner().invoke(cli, ["generate", "--dof", "2", "--form", "recursive", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    lib = load_folder(tmp_path / "r")
    assert isinstance(lib, RecursiveLibrary) and lib.dof == 2
    arm, kp, kv = PlanarArm([2.0, 3.0], [1.0, 0.5], 9.81), [100.0, 50.0], [20.0, 10.0]
    x = [0.1, -0.2], [0.3, 0.1], [0.0, 0.1], [0.2, 0.0], [1.0, -1.0]
    from opcount.codegen.build import ControlInputs, Gains

    expected = _compiled(2, "cse").central_control(arm, Gains(kp, kv), ControlInputs(*x))
    assert np.allclose(lib.torques(arm, kp, kv, *x), expected, rtol=1e-12, atol=1e-9)
    with pytest.raises(InvalidInputError, match="recursive form"):
        load_folder(tmp_path / "r", cc="gcc")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "opcount_arm.h").write_text("int x;\n")
    (tmp_path / "other" / "a.c").write_text("int x;\n")
    with pytest.raises(InvalidInputError, match="declares no opc_inputs"):
        load_folder(tmp_path / "other")


# --- the PID loop in C (opcount.simulation.pidloop) against the Python step ----------------------


@pytest.mark.parametrize("ts, td, e0", [
    (21e-6, 21e-6, 0.05),   # the default: T_d = T_s = its own cost, one RK4 step per sample
    (1e-3, 3.5e-3, 0.05),   # T_d > T_s: several torques in flight; diverges (a delay of 3.5 periods)
    (1e-3, 2e-4, 0.0),      # T_d < T_s: two segments per period, several RK4 steps each
    (1e-3, 0.0, 0.02),
])
def test_pid_c_loop_equals_the_python_step(ts, td, e0):
    from opcount.simulation.controllers import PIDController
    from opcount.simulation.plant import make_plant
    from opcount.simulation.simulate import _plant_step, _run

    s = default_scenario(duration=0.2, initial_error=e0)
    gains = s.resolved_pid_gains()
    plant = make_plant(s.arm, "c")
    h = _plant_step("pid", s, gains, 1e-4)
    slow = _run(PIDController(*gains), plant, s, ts, td, h, 1.0, None)
    fast = _run(PIDController(*gains, backend="c"), plant, s, ts, td, h, 1.0, None)
    for a, b in zip(slow[:3], fast[:3]):  # times, states, torques
        assert a.shape == b.shape
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
    assert fast[3:] == slow[3:]  # the same divergence message (or None) and number of samples
    if td == 3.5e-3:
        assert slow[3] is not None and slow[3].startswith("error above 1 rad")


def test_pid_runs_in_c_by_default_and_in_python_on_request():
    r = simulate(default_scenario(duration=0.01), ["pid"])
    assert r.run("pid").backend == "c"
    p = simulate(default_scenario(duration=0.01), ["pid"], backend="python")
    assert p.run("pid").backend == "python"
    # different plants (C and Python RK4), the same law: equal to rounding
    np.testing.assert_allclose(r.run("pid").q, p.run("pid").q, rtol=1e-9, atol=1e-12)


# --- what a simulation builds -------------------------------------------------------------------


def test_each_controller_compiles_only_what_it_calls(fresh_builds):
    from opcount.codegen.build import part_sources
    from opcount.codegen.perjoint import generate
    from opcount.simulation import controllers

    code = generate(3)
    assert part_sources(code, "central") == ["central.c", "opcount_trig.c"]
    assert part_sources(code, "joints") == ["joint_1.c", "joint_2.c", "joint_3.c", "opcount_trig.c"]
    assert part_sources(code, "all") is None
    arm = random_arm(2, 3)
    rng = np.random.default_rng(1)
    args = [rng.normal(size=3).tolist() for _ in range(5)]
    kp, kv = [100.0] * 3, [20.0] * 3
    seen = []

    def progress(it, total, label):
        seen.append((total, label))
        yield from it

    central, _ = controllers.make_controller("central", arm, kp, kv, progress=progress)
    distributed, _ = controllers.make_controller("distributed", arm, kp, kv, progress=progress)
    assert controllers._compiled.cache_info().currsize == 2  # two libraries: central.c, and the joints
    assert (2, "compiling the central controller (N = 3)") in seen
    assert (4, "compiling the joint controllers (N = 3)") in seen
    lib_c = controllers._compiled(3, "cse", "central")
    assert not hasattr(lib_c.lib, "opc_joint_1_control")  # joint files were not compiled
    with pytest.raises(InvalidInputError, match="without the joint controllers"):
        _ = lib_c.joint_functions
    law = python_law(arm, "cse", kp, kv)
    assert np.allclose(central(None, 1e-3, *args)[0], law.central(*args), rtol=1e-12, atol=1e-9)
    assert np.allclose(distributed(None, 1e-3, *args)[0], law.joints(*args), rtol=1e-12, atol=1e-9)


def test_compiled_controllers_beyond_the_limit_are_refused_up_front(monkeypatch):
    from opcount.simulation import simulate as sim

    monkeypatch.setattr(sim, "MAX_COMPILED_DOF", 2)
    arm = default_arm(3)
    with pytest.raises(InvalidInputError, match="N = 3 is above 2.*--backend python"):
        simulate(default_scenario(arm, duration=0.01), ["central"], Timing(ts=1e-3))
    # PID compiles no controller, and the Python backend compiles nothing
    simulate(default_scenario(arm, duration=0.01), ["pid"], Timing(ts=1e-3))
    simulate(default_scenario(arm, duration=0.01), ["central"], Timing(ts=1e-3), backend="python")
    line = one_error_line(CliRunner().invoke(cli, ["simulate", "--dof", "3", "--duration", "0.01", "--ts", "1e-3",
                                                   "-c", "distributed"]))
    assert "above 2" in line and "docs/build_times.md" in line


def test_controller_libraries_are_reused_from_the_cache_folder(fresh_builds):
    from opcount.codegen import build
    from opcount.simulation import controllers

    arm, kp, kv = default_arm(2), [100.0] * 2, [20.0] * 2
    args = [[0.1, -0.2], [0.3, 0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    first = controllers.c_law(arm, "cse", kp, kv, part="central").central(*args)
    controllers._compiled.cache_clear()  # a new process, as far as the in-memory cache knows
    fresh_builds.setattr(build, "compile_folder", lambda *a, **k: (_ for _ in ()).throw(AssertionError("built")))
    again = controllers.c_law(arm, "cse", kp, kv, part="central").central(*args)
    assert again == first
    assert len(list(Path(os.environ["OPCOUNT_CACHE"]).glob("controllers-cse-central-2-*.so"))) == 1
