"""The derived program's torques against Pinocchio's rnea (an oracle no one here wrote)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import close, draw_arm_and_state, rnea

from opcount import PlanarArm, inverse_dynamics
from opcount.dynamics.evaluate import control_torques


@st.composite
def arms_and_states(draw, min_dof=1, max_dof=12):
    return draw_arm_and_state(draw, draw(st.integers(min_dof, max_dof)))


@settings(max_examples=60, deadline=None)
@given(arms_and_states())
def test_tree_matches_pinocchio(case):
    arm, q, qd, qdd = case
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    for form in ("tree", "cse", "central"):
        assert close(inverse_dynamics(arm, q, qd, qdd, form=form), expected)


@settings(max_examples=30, deadline=None)
@given(arms_and_states(min_dof=3, max_dof=10))
def test_paper_form_exact_only_on_the_last_two_joints(case):
    arm, q, qd, qdd = case
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    paper = inverse_dynamics(arm, q, qd, qdd, form="paper")
    # The last two joints carry no force from beyond i+1: there the paper is right (that joint 1
    # is wrong is shown below, on states where the missing weight is known).
    assert close(paper[-2:], expected[-2:])


@pytest.mark.parametrize("dof", range(3, 9))
def test_paper_form_joint1_differs_by_the_missing_weight(dof):
    # Static arm held straight out: the paper's joint 1 misses the weight of links 3..N.
    arm = PlanarArm([1.0] * dof, [1.0] * dof, 9.81)
    zero = np.zeros(dof)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, zero, zero, zero)
    paper = inverse_dynamics(arm, zero, zero, zero, form="paper")
    assert close(inverse_dynamics(arm, zero, zero, zero), expected)
    assert abs(paper[0] - expected[0]) > 0.1 * abs(expected[0])


def test_paper_form_exact_for_two_links():
    arm = PlanarArm([3.0, 2.0], [1.0, 0.5], 9.81)
    q, qd, qdd = [0.3, -0.7], [1.0, 2.0], [0.5, -1.5]
    assert close(inverse_dynamics(arm, q, qd, qdd, form="paper"), rnea(arm.masses, arm.lengths, 9.81, q, qd, qdd))


@settings(max_examples=30, deadline=None)
@given(arms_and_states(), st.data())
def test_control_law_is_rnea_of_commanded_acceleration(case, data):
    arm, q, qd, qdd_des = case
    n = arm.dof
    vec = lambda lo, hi: np.array(data.draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n)))  # noqa: E731
    q_des, qd_des, kp, kv = vec(-3, 3), vec(-3, 3), vec(0, 100), vec(0, 20)
    u = np.array(qdd_des) + kv * (qd_des - np.array(qd)) + kp * (q_des - np.array(q))
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, u)
    got = control_torques(arm, q, qd, q_des, qd_des, qdd_des, kp, kv, form="tree")
    assert close(got, expected)


def test_api_bad_arguments_raise_opcount_errors():
    from opcount.errors import InvalidInputError

    arm = PlanarArm([1.0, 1.0], [1.0, 1.0], 9.81)
    zero = [0.0, 0.0]
    for call in (lambda: inverse_dynamics(arm, [0.0], zero, zero),
                 lambda: inverse_dynamics(arm, [[0.0, 0.0]], zero, zero),
                 lambda: inverse_dynamics(arm, "ab", zero, zero),
                 lambda: inverse_dynamics(arm, zero, zero, zero, form="nope")):
        with pytest.raises(InvalidInputError):
            call()
    # one rule for non-finite states: NaN is refused like infinity (check_vector)
    for bad in (np.nan, np.inf):
        with pytest.raises(InvalidInputError, match="non-finite"):
            inverse_dynamics(arm, [bad, 0.0], zero, zero)


def test_api_arm_and_weights_reject_non_numbers():
    from opcount import analyze
    from opcount.errors import InvalidInputError

    for call in (lambda: PlanarArm(5, 5), lambda: PlanarArm(None, None), lambda: PlanarArm([10**400], [1.0]),
                 lambda: PlanarArm([1.0], [1.0], 10**400), lambda: analyze(3, add_cost=10**400),
                 lambda: inverse_dynamics(PlanarArm([1.0], [1.0]), [np.inf], [0.0], [0.0])):
        with pytest.raises(InvalidInputError):
            call()
