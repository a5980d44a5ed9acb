"""The recursive split: counts from the physics by hand, torques against Pinocchio's rnea."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import close, draw_arm_and_state, rnea

from opcount import PlanarArm
from opcount.analysis.analyze import analyze
from opcount.counting import recursive as rec
from opcount.counting.forms import FORMS, controller_counts
from opcount.counting.ops import OpCount
from opcount.dynamics.evaluate import inverse_dynamics
from opcount.errors import OpcountError

# Hand count of one interior link i (1 < i < N), from the recursion, paper's conventions:
#   omega_i = omega_{i-1} + qd_i                       1 add
#   alpha_i = alpha_{i-1} + qdd_i                      1 add
#   p_ix = c_i a_{i-1,x} + s_i a_{i-1,y}                1 add, 2 mults   (and the same for p_iy)
#   l_i omega_i^2                                       2 mults
#   l_i alpha_i                                         1 mult
#   a_ix = p_ix - l omega^2, a_iy = p_iy + l alpha      2 adds
#   F_i = m_i a_i                                       2 mults
#   r_i = R_{i+1} f_{i+1}                               2 adds, 4 mults
#   f_i = r_i + F_i                                     2 adds
#   n_i = n_{i+1} + l_i r_iy + l_i F_iy                 2 adds, 2 mults
# total: 12 adds, 15 mults.
INTERIOR = OpCount(adds=12, mults=15)
# Link 1: omega_1 = qd_1, alpha_1 = qdd_1 are inputs; p_1 = (s_1 g, c_1 g) 2 mults; 2 + 1 mults for the
# centripetal and tangential terms; a_1: 2 adds; only F_1y and r_1y feed n_1 (f_1 is the base reaction,
# unused): 1 mult + (1 add, 2 mults); n_1: 2 adds, 2 mults. Total 5 adds, 10 mults.
FIRST = OpCount(adds=5, mults=10)
# Link N: omega, alpha 2 adds; p_N 2 adds 4 mults; terms 3 mults; a_N 2 adds; F_N 2 mults; n_N = l_N F_Ny 1 mult.
LAST = OpCount(adds=6, mults=10)
# The control law adds u_i = qdd_des_i + kv_i (qd_des_i - qd_i) + kp_i (q_des_i - q_i): 4 adds, 2 mults.
U = OpCount(adds=4, mults=2)


def test_recursive_is_a_form():
    assert "recursive" in FORMS


@pytest.mark.parametrize("control_law", [False, True])
def test_counts_match_the_hand_count_for_every_n(control_law):
    extra = U if control_law else OpCount()
    for dof in range(3, 41):
        ops = [c.ops for c in controller_counts(dof, "recursive", control_law)]
        assert ops[0] == FIRST + extra
        assert ops[-1] == LAST + extra
        assert set(ops[1:-1]) == {INTERIOR + extra}, dof  # one constant for every interior joint


def test_two_and_one_links():
    assert [c.ops for c in controller_counts(2, "recursive")] == [FIRST, LAST]
    # N = 1: p_1y, tang_1, a_1y, F_1y, n_1 = l_1 F_1y: 1 add, 4 mults (a_1x feeds nothing).
    assert [c.ops for c in controller_counts(1, "recursive")] == [OpCount(adds=1, mults=4)]


def test_every_quantity_once_sum_is_the_central_controller():
    for dof in (1, 2, 3, 7, 16):
        for control_law in (False, True):
            total = sum((c.ops for c in controller_counts(dof, "recursive", control_law)), OpCount())
            assert total == controller_counts(dof, "central", control_law)[0].ops


def test_eta_d_at_least_0_9_from_eight_joints():
    # Costs with weights 1/4: K_1 = 45, interior 72, K_N = 46, so eta_d = (72 N - 53) / (72 N) for N >= 3.
    assert analyze(2, "recursive").eta_d == pytest.approx(91 / (2 * 46))
    for dof in range(3, 61):
        r = analyze(dof, "recursive")
        assert r.joint_costs == [45] + [72] * (dof - 2) + [46]
        assert r.eta_d == pytest.approx((72 * dof - 53) / (72 * dof))
        assert (r.eta_d >= 0.9) == (dof >= 8)


def test_trig_per_controller():
    # K_i rotates with its own angle (p_i = R_i^T a_{i-1}) and with the next one (r_i = R_{i+1} f_{i+1}).
    assert [c.trig for c in controller_counts(5, "recursive")] == [4, 4, 4, 4, 2]


def test_control_law_part():
    assert [c.ops for c in rec.control_law_part(6)] == [U] * 6


def test_messages_of_a_four_link_chain():
    scheme = rec.recursive_scheme(4)
    names = lambda syms: {s.name for s in syms}  # noqa: E731
    fwd = [names(s.receives) for s in scheme.forward]
    bwd = [names(s.receives) for s in scheme.backward]
    # forward: what link i reads of link i-1 (omega_1, alpha_1 are the inputs qd1, qdd1)
    assert fwd == [set(), {"qd1", "qdd1", "a1x", "a1y"}, {"omega_2", "alpha_2", "a2x", "a2y"},
                   {"omega_3", "alpha_3", "a3x", "a3y"}]
    # backward: f_{i+1}, n_{i+1} and the angle of R_{i+1}; f_N is F_N itself
    assert bwd == [{"f2x", "f2y", "n_2", "q2"}, {"f3x", "f3y", "n_3", "q3"}, {"F4x", "F4y", "n_4", "q4"}, set()]
    assert [names(s.sends) for s in scheme.forward[:-1]] == fwd[1:]


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_chain_of_isolated_controllers_matches_rnea(data):
    n = data.draw(st.integers(1, 12))
    arm, q, qd, qdd = draw_arm_and_state(data.draw, n)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    assert close(rec.run_recursive(arm, q, qd, qdd), expected)
    assert close(inverse_dynamics(arm, q, qd, qdd, form="recursive"), expected)


@settings(max_examples=30, deadline=None)
@given(st.data())
def test_recursive_control_law_is_rnea_of_the_commanded_acceleration(data):
    n = data.draw(st.integers(1, 12))
    arm, q, qd, qdd_des = draw_arm_and_state(data.draw, n)
    vec = lambda lo, hi: np.array(data.draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n)))  # noqa: E731
    q_des, qd_des, kp, kv = vec(-3, 3), vec(-3, 3), vec(0, 100), vec(0, 20)
    u = np.array(qdd_des) + kv * (qd_des - np.array(qd)) + kp * (q_des - np.array(q))
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, u)
    assert close(rec.run_recursive_control(arm, q, qd, q_des, qd_des, qdd_des, kp, kv), expected)


def test_a_controller_sees_only_what_it_is_sent(monkeypatch):
    # Drop one scalar from K_2's forward message: K_2 must fail, not read a shared global.
    scheme, funcs = rec._compiled(3, False)
    fwd2 = scheme.forward[1]
    trimmed = dataclasses.replace(fwd2, receives=tuple(s for s in fwd2.receives if s.name != "a1x"))
    broken = dataclasses.replace(scheme, forward=(scheme.forward[0], trimmed, scheme.forward[2]))
    monkeypatch.setattr(rec, "_compiled", lambda dof, cl: (broken, funcs))
    arm = PlanarArm([1.0] * 3, [1.0] * 3, 9.81)
    with pytest.raises(KeyError, match="a1x"):
        rec.run_recursive(arm, [0.1] * 3, [0.2] * 3, [0.3] * 3)


def test_a_split_needing_a_far_controller_is_rejected(monkeypatch):
    # If link 2 read link 4's quantities directly, the split would not be a chain recursion.
    prog = rec.derive_program(4, "correct", False)
    moved = tuple(dataclasses.replace(q, link=4) if q.name == "F3x" else q for q in prog.quantities)
    fake = dataclasses.replace(prog, quantities=moved)
    monkeypatch.setattr(rec, "derive_program", lambda dof, variant, cl: fake)
    rec.recursive_scheme.cache_clear()
    try:
        with pytest.raises(OpcountError, match="not all held"):
            rec.recursive_scheme(4)
    finally:
        rec.recursive_scheme.cache_clear()
