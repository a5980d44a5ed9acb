"""Latency and period: brute-force longest paths over the explicit task graph, and hand-derived
formulas for the 3R arm.

Hand formulas (T seconds per cost unit, H per hop, S per scalar; costs K1 = 45, K2 = 72,
K3 = 46 under the recursive split, 163 for the paper's K1 and the central controller, 125 and
79 for the paper's K2 and K3 with shared terms; see tests/test_recursive.py and
tests/test_communication.py for the messages):

chain, recursive: four 4-scalar messages and all 163 units in sequence
    latency = 163 T + 4 H + 16 S,        period = max(72 T, H + 4 S)
chain, central at K1: in 3 then 6 scalars, out 2 then 1 torques
    latency = 163 T + 4 H + 12 S,        period = max(163 T, H + 6 S)
chain, cse: K1 waits for two hops (3 then 6 scalars); K2, K3 finish earlier
    latency = 163 T + 2 H + 9 S,         period = max(163 T, H + 6 S)
bus, central: two 3-scalar state messages, one after the other, then a 2-torque broadcast
    latency = 163 T + 3 H + 8 S,         period = max(163 T, 3 H + 8 S)
bus, cse: three 3-scalar broadcasts (d = H + 3 S each), K1's two first
    latency = max(2 d + 163 T, 3 d + 125 T),  period = max(163 T, 3 d)
"""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from opcount.distributed.communication import communication_plan
from opcount.distributed.schedules import compare_timing, timing_sweep
from opcount.distributed.timing import TimingModel, task_graph, time_form, time_plan
from opcount.errors import InvalidInputError

FORMS = ("tree", "paper", "paper-terms", "cse", "central", "recursive")


def brute_force_longest(graph):
    """Enumerate every path from a task with no predecessor to a torque-delivering task."""
    n = len(graph.tasks)
    succ = {i: [] for i in range(n)}
    has_pred = set()
    for a, b in graph.edges:
        succ[a].append(b)
        has_pred.add(b)
    sinks = set(graph.sinks)
    best = 0
    count = 0

    def walk(node, length):
        nonlocal best, count
        length += graph.durations[node]
        if node in sinks:
            best = max(best, length)
            count += 1
        for nxt in succ[node]:
            walk(nxt, length)

    for src in range(n):
        if src not in has_pred:
            walk(src, 0)
    return best, count


def check_schedule(graph):
    """The list schedule respects data dependencies and runs one task at a time per resource."""
    finish = [s + d for s, d in zip(graph.start, graph.durations)]
    for i, preds in enumerate(graph.data_preds):
        assert all(graph.start[i] >= finish[p] for p in preds)
        assert graph.start[i] >= 0
    by_resource = {}
    for i, t in enumerate(graph.tasks):
        by_resource.setdefault(t.resource, []).append(i)
    for tasks in by_resource.values():
        for a, b in itertools.combinations(tasks, 2):
            assert finish[a] <= graph.start[b] or finish[b] <= graph.start[a]
    return max(finish[i] for i in graph.sinks)


models = st.builds(TimingModel, st.integers(0, 5), st.integers(0, 300), st.integers(0, 20))


@settings(max_examples=40, deadline=None)
@given(dof=st.integers(1, 3), form=st.sampled_from(FORMS), topology=st.sampled_from(["chain", "bus"]),
       model=models)
def test_critical_path_is_the_brute_force_longest_path(dof, form, topology, model):
    result = time_form(dof, form, model, topology)
    longest, paths = brute_force_longest(result.graph)
    assert paths >= dof
    assert result.latency == longest
    assert check_schedule(result.graph) == longest
    # the reported critical path is a path of the graph with that length
    index = {t.name: i for i, t in enumerate(result.graph.tasks)}
    path = [index[n] for n in result.critical_path]
    edges = set(result.graph.edges)
    assert all((a, b) in edges for a, b in zip(path, path[1:]))
    assert sum(result.graph.durations[i] for i in path) == longest


@settings(max_examples=10, deadline=None)
@given(model=models, topology=st.sampled_from(["chain", "bus"]), objective=st.sampled_from(["period", "latency"]))
def test_balanced_critical_path_is_the_brute_force_longest_path(model, topology, objective):
    from opcount.distributed.loadbalance import balance

    result = balance(3, model, topology, objective=objective, exact=False).timing
    assert result.latency == brute_force_longest(result.graph)[0] == check_schedule(result.graph)


@settings(max_examples=50, deadline=None)
@given(model=models)
def test_hand_formulas_three_links(model):
    T, H, S = model.time_per_unit, model.hop_latency, model.per_scalar
    r = time_form(3, "recursive", model)
    assert (r.latency, r.period) == (163 * T + 4 * H + 16 * S, max(72 * T, H + 4 * S))
    c = time_form(3, "central", model)
    assert (c.latency, c.period) == (163 * T + 4 * H + 12 * S, max(163 * T, H + 6 * S))
    p = time_form(3, "cse", model)
    assert (p.latency, p.period) == (163 * T + 2 * H + 9 * S, max(163 * T, H + 6 * S))
    bc = time_form(3, "central", model, "bus")
    assert (bc.latency, bc.period) == (163 * T + 3 * H + 8 * S, max(163 * T, 3 * H + 8 * S))
    d = H + 3 * S
    bp = time_form(3, "cse", model, "bus")
    assert (bp.latency, bp.period) == (max(2 * d + 163 * T, 3 * d + 125 * T), max(163 * T, 3 * d))


def test_rounds_and_critical_compute():
    r = time_form(3, "recursive", TimingModel(time_per_unit=1, hop_latency=10))
    assert (r.rounds, r.critical_compute) == (4, 163)
    assert r.bottleneck == "K2"
    p = time_form(3, "cse", TimingModel(time_per_unit=1, hop_latency=10))
    assert (p.rounds, p.critical_compute) == (2, 163)
    c = time_form(3, "central", TimingModel(time_per_unit=1, hop_latency=10))
    assert c.eta_d == pytest.approx(1 / 3)  # one controller does all, the others relay


def test_free_communication_the_paper_scheme_is_no_faster_than_central():
    # With messages free, the paper's K1 computes everything the central controller does.
    for dof in (2, 3, 6, 12):
        m = TimingModel(time_per_unit=1)
        assert time_form(dof, "cse", m).latency == time_form(dof, "central", m).latency
        assert time_form(dof, "tree", m).latency >= time_form(dof, "cse", m).latency


def test_compare_names_only_correct_forms_best():
    c = compare_timing(3, TimingModel(time_per_unit=1, hop_latency=100), forms=FORMS, balance=False)
    assert c.best_latency == "cse"
    assert c.best_period == "recursive"
    frame = c.to_pandas()
    assert list(frame["form"]) == list(FORMS)
    assert dict(zip(frame["form"], frame["correct"]))["paper"] is False
    # ties are all named
    tie = compare_timing(3, TimingModel(time_per_unit=1), forms=("cse", "central"), balance=False)
    assert tie.best_latency == "cse, central"


def test_sweep_table():
    sweep = timing_sweep(3, [0, 50, 100], TimingModel(time_per_unit=1), forms=("cse", "recursive"), balance=False)
    assert list(sweep.columns) == ["hop_latency", "form", "latency", "period"]
    assert len(sweep) == 6
    rec = sweep[sweep.form == "recursive"]
    assert list(rec.latency) == [163, 363, 563]


def test_bad_models():
    for kwargs in ({"time_per_unit": -1}, {"hop_latency": float("nan")}, {"per_scalar": "x"}):
        with pytest.raises(InvalidInputError):
            TimingModel(**kwargs)


def test_graph_resource_edges_follow_the_schedule():
    g = task_graph(communication_plan(3, "cse", "bus"), TimingModel(time_per_unit=1, hop_latency=10))
    on_bus = [i for i in g.sequence if g.tasks[i].resource == ("bus",)]
    assert [g.resource_pred[i] for i in on_bus] == [None, *on_bus[:-1]]
    r = time_plan(communication_plan(3, "cse", "bus"), TimingModel(time_per_unit=1, hop_latency=10))
    assert dict(r.busy)[("bus",)] == 30 and r.period == 163


def test_paper_form_counts_as_correct_only_up_to_two_links():
    for dof, expected in ((1, True), (2, True), (3, False)):
        c = compare_timing(dof, TimingModel(time_per_unit=1), forms=("paper", "paper-terms", "cse"), balance=False)
        assert list(c.to_pandas()["correct"]) == [expected, expected, True]
        # paper-terms is not charged for its precomputed terms: never named best
        assert "paper-terms" not in c.best_latency and "paper-terms" not in c.best_period
        assert any("wrong torques" in n for n in c.notes) == (not expected)


def test_compare_timing_reports_progress_over_every_scheme():
    seen = []

    def progress(steps):
        seen.extend(steps)
        return steps

    compare_timing(3, TimingModel(time_per_unit=1), forms=("cse", "recursive"), progress=progress, exact=False)
    assert seen == [("form", "cse"), ("form", "recursive"), ("balance", "period"), ("balance", "latency")]
