"""The timing model and the load balancer on general serial chains (`opcount compare --urdf/--dh`
with --hop-latency and friends).

Expectations come from the timing model's documented rules (`opcount.distributed.timing`: a
compute task takes cost * T, a message H + S * scalars, latency is the longest path from the
sample to the last torque, period the busiest resource) applied by hand to counts of the chain's
program, and from Pinocchio for what the distributed plans compute:

* central, free messages: one controller computes the whole program once, so latency = period
  = dag_count(program) * T;
* recursive on a chain of controllers: K_1.fwd, message, K_2.fwd, ..., K_N.fwd, K_N.bwd,
  message, ..., K_1.bwd run strictly in sequence (each step waits for its neighbour's message,
  and each torque is computed at its own joint), so latency = (sum of every step's cost) * T
  + 2 (N - 1) H + S * (scalars the steps receive), and the period is the larger of the busiest
  controller's cost * T and the busiest link's H + S * scalars.
"""

import json
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from opcount.cli import cli
from opcount.counting.ops import dag_count
from opcount.counting.recursive import recursive_scheme_of
from opcount.distributed.communication import communication_plan, execute_plan
from opcount.distributed.loadbalance import balance
from opcount.distributed.schedules import compare_timing, timing_sweep
from opcount.distributed.timing import TimingModel, time_form
from opcount.distributed.workload import chain_workload, workload
from opcount.dynamics.spatial import derive_chain
from opcount.errors import InvalidInputError
from opcount.model.families import spatial_family
from opcount.model.urdf import chain_from_urdf

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
PENDULUM = ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_simple.urdf"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
CHAIN_FORMS = ("tree", "cse", "central", "recursive")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def pendulum():
    return chain_from_urdf(PENDULUM)


def cost(quantities):
    return dag_count(quantities).cost(1, 4)


@pytest.mark.parametrize("control_law", [False, True])
@pytest.mark.parametrize("which", ["pendulum", "spatial3"])
def test_central_latency_with_free_messages_is_the_whole_program(pendulum, which, control_law):
    chain = pendulum if which == "pendulum" else spatial_family(3)
    program = derive_chain(chain, control_law=control_law).program
    total = cost(program.quantities)
    for T in (1, 3):
        r = time_form(chain_workload(chain, control_law), "central", TimingModel(T, 0, 0))
        assert (r.latency, r.period) == (total * T, total * T)
        assert r.controller_costs == (total,) + (0,) * (chain.dof - 1)


@pytest.mark.parametrize("model", [TimingModel(1, 0, 0), TimingModel(3, 100, 0), TimingModel(1, 7, 2),
                                   TimingModel(1, 1000, 0), TimingModel(2, 5, 40)])
@pytest.mark.parametrize("which", ["pendulum", "spatial3", "spatial4"])
def test_recursive_latency_and_period_by_hand(pendulum, which, model):
    chain = {"pendulum": pendulum, "spatial3": spatial_family(3), "spatial4": spatial_family(4)}[which]
    n = chain.dof
    scheme = recursive_scheme_of(derive_chain(chain).program)
    T, H, S = model.time_per_unit, model.hop_latency, model.per_scalar
    steps = scheme.forward + scheme.backward
    received = sum(len(s.receives) for s in steps)
    r = time_form(chain_workload(chain), "recursive", model)
    assert r.latency == sum(cost(s.quantities) for s in steps) * T + 2 * (n - 1) * H + S * received
    assert r.rounds == 2 * (n - 1)
    busiest_cpu = max(cost(scheme.forward[k].quantities + scheme.backward[k].quantities) for k in range(n))
    busiest_link = max(len(s.receives) for s in steps)
    assert r.period == max(busiest_cpu * T, H + S * busiest_link)
    # one message per link direction and sweep
    assert len(r.plan.messages) == 2 * (n - 1)


def test_balanced_schedules_beat_the_plain_forms_and_respect_the_work_bound(pendulum):
    work = chain_workload(pendulum)
    total = cost(work.program.quantities)
    model = TimingModel(1, 10, 1)
    plain = {f: time_form(work, f, model) for f in ("cse", "recursive", "central")}
    period = balance(work, model, objective="period")
    latency = balance(work, model, objective="latency")
    assert period.timing.period <= min(r.period for r in plain.values())
    assert latency.timing.latency <= min(r.latency for r in plain.values())
    # some controller does at least half the work, so no period is below total/2
    assert period.timing.period >= -(-total // 2)
    assert period.bound is not None and period.bound <= period.timing.period
    # single-copy: every quantity on exactly one controller
    names = sorted(name for name, _ in period.assignment)
    assert names == sorted(q.name for q in work.program.quantities)


@pytest.mark.parametrize("topology", ["chain", "bus"])
def test_every_chain_plan_computes_pinocchios_torques(topology):
    """Each controller with its own memory and the plan's messages only: a missing scalar is a KeyError."""
    chain = chain_from_urdf(UR5, tip="tool0")
    d = derive_chain(chain)
    work = chain_workload(chain)
    model = pin.buildModelFromUrdf(str(UR5))
    plans = [communication_plan(work, f, topology) for f in CHAIN_FORMS]
    timing = TimingModel(1, 50, 1)
    plans += [balance(work, timing, topology, objective=o).timing.plan for o in ("period", "latency")]
    rng = np.random.default_rng(11)
    q, qd, qdd = rng.uniform(-1, 1, size=(3, chain.dof))
    values = dict(d.parameters)
    for k in range(chain.dof):
        values.update({f"q{k + 1}": q[k], f"qd{k + 1}": qd[k], f"qdd{k + 1}": qdd[k]})
    theirs = pin.rnea(model, model.createData(), q, qd, qdd)
    for plan in plans:
        ours = execute_plan(plan, work, values)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * max(1.0, np.abs(theirs).max()),
                                   err_msg=plan.form)


def test_compare_timing_takes_a_chain_and_names_it(pendulum):
    model = TimingModel(1, 10, 0)
    c = compare_timing(pendulum, model, balance=False)
    assert [r.form for r in c.results] == list(CHAIN_FORMS)
    doc = c.to_dict()
    assert doc["model"]["name"] == pendulum.name and doc["model"]["kind"] == "chain"
    assert c.notes[0].startswith("model: ") and "geometry numeric" in c.notes[0]
    same = compare_timing(chain_workload(pendulum), model, balance=False)
    assert [(r.latency, r.period) for r in same.results] == [(r.latency, r.period) for r in c.results]
    sweep = timing_sweep(pendulum, [0, 10, 20], model, forms=("central", "recursive"), balance=False)
    assert len(sweep) == 6 and set(sweep["form"]) == {"central", "recursive"}


def test_workload_refuses_what_does_not_apply(pendulum):
    with pytest.raises(InvalidInputError, match="planar arm only"):
        compare_timing(pendulum, forms=("paper",))
    with pytest.raises(InvalidInputError, match="control_law=True"):
        time_form(chain_workload(pendulum), "central", control_law=True)
    with pytest.raises(InvalidInputError, match="Chain"):
        workload(3, numeric_inertia=True)
    assert workload(3) is workload(3)  # plans are cached per workload: one object per arm


def test_cli_pendulum_table_csv_and_plot(tmp_path):
    res = run("compare", "--urdf", PENDULUM, "--hop-latency", "1e-6")
    assert res.exit_code == 0, res.output
    assert "opcount compare: 2dof_planar (2 joints): geometry numeric" in res.stdout
    assert "controllers on a chain" in res.stdout and "balanced-latency" in res.stdout
    plot, csv = tmp_path / "t.svg", tmp_path / "t.csv"
    res = run("compare", "--urdf", PENDULUM, "--control-law", "--topology", "bus", "--per-scalar", "1e-7",
              "--plot", plot, "--format", "csv", "-o", csv)
    assert res.exit_code == 0, res.output
    assert plot.stat().st_size > 0
    lines = [line for line in csv.read_text().splitlines() if not line.startswith("#")]
    assert lines[0].startswith("form,") and [line.split(",")[0] for line in lines[1:]] == [
        *CHAIN_FORMS, "balanced-period", "balanced-latency"]


def test_cli_pendulum_json_is_one_document():
    """The MILP bound runs for N = 2: HiGHS must not print into the JSON."""
    res = run("compare", "--urdf", PENDULUM, "--hop-latency", "1e-6", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["balanced_period"]["bound_status"] == "optimal"


def test_cli_ur5_json():
    res = run("compare", "--urdf", UR5, "--tip", "tool0", "--hop-latency", "1e-6", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["model"]["name"] == "ur5" and doc["dof"] == 6
    forms = {f["form"]: f for f in doc["forms"]}
    assert list(forms) == [*CHAIN_FORMS, "balanced-period", "balanced-latency"]
    assert forms["recursive"]["rounds"] == 10
    assert forms["balanced-period"]["period"] <= min(forms[f]["period"] for f in ("cse", "central", "recursive"))


@pytest.mark.parametrize("args, words", [
    (["--form", "paper"], "planar arm only"),
    (["--form", "paper-terms", "--plot", "x.png"], "planar arm only"),
    (["--dof", "3"], "--dof does not apply"),
    (["--hop-latency", "-1"], "hop latency"),
])
def test_cli_bad_input_is_one_line(args, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run("compare", "--urdf", PENDULUM, "--hop-latency", "1e-6", *args)
    assert res.exit_code == 2 and res.stdout == ""
    assert words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "x.png").exists()
