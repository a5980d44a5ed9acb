"""Scalars per hop and rounds of every scheme, against counts made by hand from the physics.

Hand counts for the 3R arm (inverse dynamics: a joint's state is q_j, qd_j, qdd_j, 3 scalars;
with the control law of Eq. 4 it is q_j, qd_j, q_des_j, qd_des_j, qdd_des_j, 5 scalars: every
torque reads every joint's state, because the gravity direction in frame i depends on q_1..q_i,
omega_i on qd_1..qd_i, and tau_i on links i..N):

paper's scheme (tree, paper, paper-terms, cse), chain K1 - K2 - K3, states flooded:
    K1->K2: state 1               K2->K1: states 2, 3
    K2->K3: states 1, 2           K3->K2: state 3
    2 rounds (joint 3's state needs two hops to reach K1).
central at K1: K3->K2 state 3, K2->K1 states 2 and 3; K1->K2 tau_2 and tau_3, K2->K3 tau_3;
    4 rounds (2 in, 2 out).
recursive: forward, link 2 reads omega_1 = qd1, alpha_1 = qdd1 and a_1 (x, y) of link 1, and
    link 3 reads omega_2, alpha_2, a_2 of link 2; backward, link 2 reads f_3 = F_3 (x, y), n_3
    and the angle q_3 of R_3, link 1 reads f_2, n_2 and q_2: 4 scalars each way, 4 rounds.
bus: the paper's scheme broadcasts each joint's state once (3 messages, 9 scalars); central
    collects states 2 and 3 and broadcasts tau_2, tau_3 (3 messages, 8 scalars); recursive
    sends its 4 messages of 4 scalars.
"""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import rnea

from opcount import PlanarArm
from opcount.distributed.communication import build_plan, communication_plan, form_segments, run_plan
from opcount.errors import InvalidInputError, OpcountError
from opcount.export import to_json

PAPER_SCHEME = ("tree", "paper", "paper-terms", "cse")


def state(j, control_law=False):
    stems = ("q", "qd", "q_des", "qd_des", "qdd_des") if control_law else ("q", "qd", "qdd")
    return {f"{s}{j}" for s in stems}


def carried(plan, a, b):
    """Names of the scalars sent over link direction a -> b."""
    return {s.name for m in plan.messages if m.resource == ("link", a, b) for s in m.scalars}


@pytest.mark.parametrize("form", PAPER_SCHEME)
@pytest.mark.parametrize("control_law", [False, True])
def test_paper_scheme_three_links(form, control_law):
    plan = communication_plan(3, form, "chain", control_law)
    s = 5 if control_law else 3
    assert plan.scalars_on(("link", 1, 2)) == s
    assert plan.scalars_on(("link", 2, 1)) == 2 * s
    assert plan.scalars_on(("link", 2, 3)) == 2 * s
    assert plan.scalars_on(("link", 3, 2)) == s
    assert carried(plan, 1, 2) == state(1, control_law)
    assert carried(plan, 2, 1) == state(2, control_law) | state(3, control_law)
    assert carried(plan, 2, 3) == state(1, control_law) | state(2, control_law)
    assert carried(plan, 3, 2) == state(3, control_law)
    assert plan.rounds == 2


def test_central_three_links():
    plan = communication_plan(3, "central", "chain")
    assert carried(plan, 3, 2) == state(3)
    assert carried(plan, 2, 1) == state(2) | state(3)
    assert carried(plan, 1, 2) == {"n_2", "n_3"}  # tau_i is n_i
    assert carried(plan, 2, 3) == {"n_3"}
    assert plan.rounds == 4


@pytest.mark.parametrize("topology", ["chain", "bus"])
def test_recursive_three_links(topology):
    plan = communication_plan(3, "recursive", topology)
    if topology == "chain":
        assert carried(plan, 1, 2) == {"qd1", "qdd1", "a1x", "a1y"}
        assert carried(plan, 2, 3) == {"omega_2", "alpha_2", "a2x", "a2y"}
        assert carried(plan, 3, 2) == {"F3x", "F3y", "n_3", "q3"}
        assert carried(plan, 2, 1) == {"f2x", "f2y", "n_2", "q2"}
        assert [plan.messages_on(ch) for ch in plan.channels()] == [1, 1, 1, 1]
    else:
        assert plan.scalars_on(("bus",)) == 16
        assert plan.messages_on(("bus",)) == 4
    assert plan.rounds == 4


def test_recursive_control_law_sends_the_commanded_acceleration():
    plan = communication_plan(3, "recursive", "chain", control_law=True)
    assert carried(plan, 1, 2) == {"qd1", "u_1", "a1x", "a1y"}
    assert carried(plan, 3, 2) == {"F3x", "F3y", "n_3", "q3"}


def test_bus_three_links():
    paper = communication_plan(3, "cse", "bus")
    assert (paper.messages_on(("bus",)), paper.scalars_on(("bus",))) == (3, 9)
    assert paper.rounds == 1
    central = communication_plan(3, "central", "bus")
    assert (central.messages_on(("bus",)), central.scalars_on(("bus",))) == (3, 8)
    assert central.rounds == 2  # a state in, the torques out


@pytest.mark.parametrize("dof", range(2, 9))
def test_chain_traffic_for_any_n(dof):
    # Generalising the hand count: across link k the paper's scheme carries states 1..k outward and
    # k+1..N inward; central carries states k+1..N in and torques k+1..N out; recursive 4 each way.
    paper = communication_plan(dof, "cse")
    central = communication_plan(dof, "central")
    recursive = communication_plan(dof, "recursive")
    for k in range(1, dof):
        assert paper.scalars_on(("link", k, k + 1)) == 3 * k
        assert paper.scalars_on(("link", k + 1, k)) == 3 * (dof - k)
        assert central.scalars_on(("link", k + 1, k)) == 3 * (dof - k)
        assert central.scalars_on(("link", k, k + 1)) == dof - k
        assert recursive.scalars_on(("link", k, k + 1)) == 4
        assert recursive.scalars_on(("link", k + 1, k)) == 4
    assert paper.rounds == dof - 1
    assert central.rounds == recursive.rounds == 2 * (dof - 1)


def test_compute_depth_three_links():
    # Hand counts (tests/test_recursive.py): K1 = 45, interior 72, K_N = 46 cost units; every quantity
    # is an ancestor of tau_1, so the paper's K1 and the central controller both do 163, and the
    # recursive sweeps run all steps one after another: 163 again.
    for form in ("cse", "central", "recursive"):
        assert communication_plan(3, form).compute_depth() == 45 + 72 + 46


def test_one_link_sends_nothing():
    for form in ("cse", "central", "recursive"):
        plan = communication_plan(1, form)
        assert plan.messages == () and plan.rounds == 0 and plan.channels() == []


def test_tables_and_json():
    plan = communication_plan(3, "recursive")
    frame = plan.to_pandas()
    assert list(frame["scalars"]) == [4, 4, 4, 4]
    assert list(frame["direction"]) == ["out", "in", "out", "in"]
    doc = json.loads(to_json(plan.to_dict()))
    assert doc["rounds"] == 4 and len(doc["links"]) == 4


def test_bad_topology_and_order():
    with pytest.raises(InvalidInputError, match="topology"):
        communication_plan(3, "cse", "ring")
    with pytest.raises(InvalidInputError):
        communication_plan(3, "nope")
    segments = form_segments(3, "recursive")
    with pytest.raises(OpcountError, match="computed nowhere"):
        build_plan(3, list(reversed(segments)))  # backward steps before the values they read


@settings(max_examples=25, deadline=None)
@given(st.data())
def test_every_plan_delivers_the_right_torques(data):
    # Each node with its own memory; only the plan's messages move values between them.
    n = data.draw(st.integers(1, 6))
    vec = lambda lo, hi: data.draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n))  # noqa: E731
    arm = PlanarArm(vec(0.1, 20), vec(0.1, 3), data.draw(st.floats(0, 20)))
    q, qd, qdd = vec(-np.pi, np.pi), vec(-3, 3), vec(-5, 5)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    topology = data.draw(st.sampled_from(["chain", "bus"]))
    for form in ("tree", "cse", "central", "recursive"):
        got = run_plan(communication_plan(n, form, topology), arm, q, qd, qdd)
        assert np.allclose(got, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))
