"""Load balancing: never slower than the paper's scheme or the recursive split under the same
timing model; the MILP gives a valid lower bound; the schedules compute the right torques."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import rnea

from opcount import PlanarArm
from opcount.distributed.communication import run_plan
from opcount.distributed.loadbalance import balance, period_bound
from opcount.distributed.timing import TimingModel, time_form
from opcount.dynamics.newton_euler import derive_program
from opcount.errors import InvalidInputError
from opcount.export import to_json

models = st.builds(TimingModel, st.sampled_from([1, 2]), st.sampled_from([0, 1, 7, 40, 100, 500]),
                   st.sampled_from([0, 2]))


def metric(result, objective):
    return result.period if objective == "period" else result.latency


@settings(max_examples=30, deadline=None)
@given(dof=st.integers(1, 6), model=models, topology=st.sampled_from(["chain", "bus"]),
       objective=st.sampled_from(["period", "latency"]))
def test_never_slower_than_the_paper_scheme_or_recursive(dof, model, topology, objective):
    b = balance(dof, model, topology, objective=objective, exact=False)
    others = [time_form(dof, f, model, topology) for f in ("tree", "cse", "recursive", "central")]
    assert metric(b.timing, objective) <= min(metric(r, objective) for r in others)


@pytest.mark.parametrize("dof", [6, 12])
@pytest.mark.parametrize("hop", [0, 100])
def test_never_slower_at_the_reported_sizes(dof, hop):
    model = TimingModel(time_per_unit=1, hop_latency=hop)
    for objective in ("period", "latency"):
        b = balance(dof, model, objective=objective, exact=False)
        best = min(metric(time_form(dof, f, model), objective) for f in ("cse", "recursive"))
        assert metric(b.timing, objective) <= best
        if objective == "period":
            # Proven optimal: no controller can do less than ceil(C/N) of C = 72 N - 53 cost units, and
            # every link direction carries at least one message (H = 100).
            floor = math.ceil((72 * dof - 53) / dof) if hop == 0 else 100
            assert b.bound == floor and b.timing.period == floor and b.gap == 0


def test_three_links_free_communication_is_optimal():
    # 163 cost units over 3 controllers: no period below ceil(163 / 3) = 55 exists.
    b = balance(3, TimingModel(time_per_unit=1), objective="period", exact=True, time_limit=5)
    assert b.bound == 55 == math.ceil(163 / 3)
    assert b.timing.period == 55 and b.gap == 0
    assert b.heuristic is not None and b.heuristic_gap == b.heuristic[1] - 55
    assert b.eta_d == pytest.approx(163 / (3 * 55))
    assert b.timing.period < time_form(3, "recursive", TimingModel(time_per_unit=1)).period  # 72


@pytest.mark.parametrize("topology", ["chain", "bus"])
@pytest.mark.parametrize("hop", [0, 5, 100])
def test_milp_bound_is_below_every_single_copy_schedule(topology, hop):
    model = TimingModel(time_per_unit=1, hop_latency=hop, per_scalar=1)
    bound, status, nodes = period_bound(3, model, topology, time_limit=1)
    assert bound is not None
    b = balance(3, model, topology, objective="period", exact=False)
    for name, _, period in b.candidates:
        if name != "cse":  # the paper's scheme computes shared terms more than once: outside the bound
            assert bound <= period + 1e-9, name
    if status == "optimal":
        assert nodes is not None and len(nodes) == len(derive_program(3).quantities)


def test_single_copy_assignment_covers_every_quantity_once():
    b = balance(4, TimingModel(time_per_unit=1, hop_latency=3), objective="period", exact=False)
    computed = [q.name for t in b.timing.plan.computes for q in t.quantities]
    assert sorted(computed) == sorted(q.name for q in derive_program(4).quantities)
    costs = b.timing.controller_costs
    assert sum(costs) == time_form(4, "central", TimingModel(time_per_unit=1)).latency  # every quantity once: 235
    assert b.eta_d == pytest.approx(sum(costs) / (4 * max(costs)))


@settings(max_examples=15, deadline=None)
@given(st.data())
def test_balanced_schedules_compute_rnea(data):
    n = data.draw(st.integers(2, 5))
    vec = lambda lo, hi: data.draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n))  # noqa: E731
    arm = PlanarArm(vec(0.1, 20), vec(0.1, 3), 9.81)
    q, qd, qdd = vec(-np.pi, np.pi), vec(-3, 3), vec(-5, 5)
    model = data.draw(models)
    b = balance(n, model, data.draw(st.sampled_from(["chain", "bus"])),
                objective=data.draw(st.sampled_from(["period", "latency"])), exact=False)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    got = run_plan(b.timing.plan, arm, q, qd, qdd)
    assert np.allclose(got, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


def test_free_communication_latency_beats_central():
    # The shared program has parallel work (omega_i, l_i omega_i^2, ... of every link at once):
    # with free messages a list schedule finishes well before one controller doing all of it.
    for dof in (3, 6):
        b = balance(dof, TimingModel(time_per_unit=1), objective="latency")
        assert b.timing.latency < time_form(dof, "central", TimingModel(time_per_unit=1)).latency


def test_report_and_errors():
    b = balance(3, TimingModel(time_per_unit=1, hop_latency=100), objective="period", exact=True, time_limit=2)
    doc = json.loads(to_json(b.to_dict()))
    assert doc["strategy"] and doc["bound"] == 100 and doc["gap"] == 0
    assert list(b.to_pandas().columns) == ["strategy", "latency", "period"]
    with pytest.raises(InvalidInputError, match="objective"):
        balance(3, objective="throughput")


def test_balanced_schedule_does_not_depend_on_hash_seed_or_clock():
    # The MILP stops on a node count, and its rows are built in a fixed order: the same question
    # gives the same schedule in every process (sympy symbols hash differently per PYTHONHASHSEED).
    code = ("from opcount.distributed.loadbalance import balance; from opcount.distributed.timing import TimingModel; "
            "b = balance(3, TimingModel(time_per_unit=1, hop_latency=5), objective='period', exact=True); "
            "print(b.strategy, b.timing.latency, b.timing.period, b.assignment)")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("0", "1")}
    assert len(outs) == 1


@pytest.mark.parametrize("dof, topology, hop", [(3, "chain", 5), (4, "chain", 30), (5, "bus", 30)])
def test_schedules_do_not_depend_on_the_unit_of_time(dof, topology, hop):
    # The same arm timed in cost units or in 1e-12 s per unit: the same periods, in proportion.
    periods = []
    for unit in (1, 1e-6, 1e-12, 1e-200):
        b = balance(dof, TimingModel(time_per_unit=unit, hop_latency=hop * unit), topology, objective="period")
        periods.append(b.timing.period / unit)
    assert max(periods) - min(periods) <= 1e-9 * max(periods)


def test_remembered_plans_change_no_result_and_stay_within_their_budget(monkeypatch):
    # The balancer remembers each partition's loads per workload across timing models; a sweep
    # over hop latencies must find what a fresh balancer finds at each one.
    from opcount.distributed import loadbalance as lb
    from opcount.distributed.workload import planar_workload

    work = planar_workload(5, False)
    models = [TimingModel(time_per_unit=1e-6, hop_latency=h, per_scalar=1e-8) for h in (0, 1e-6, 3e-5)]
    warm = [balance(work, m, exact=False).to_dict() for m in models]
    cold = []
    for m in models:
        lb._REMEMBERED.pop(work, None)
        cold.append(balance(work, m, exact=False).to_dict())
    assert warm == cold
    monkeypatch.setattr(lb, "_PLAN_LOADS_BUDGET", 50)
    lb._REMEMBERED.pop(work, None)
    balance(work, models[1], exact=False)
    kept = lb._REMEMBERED[work]
    assert kept.records == sum(len(v) for v in kept.plans.values())
    assert kept.records <= 50 or len(kept.plans) == 1
