"""Independent references for the tests: a Pinocchio model of the planar arm and a
plain expression-tree operation counter (neither uses opcount's own counting), plus how
the tests draw arms and compare against the references."""

from __future__ import annotations

import numpy as np
import sympy as sp
from hypothesis import strategies as st

from opcount import PlanarArm


def pinocchio_arm(masses, lengths, gravity):
    """The paper's arm in Pinocchio: revolute z joints, point mass at each link tip."""
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for k, (m, l) in enumerate(zip(masses, lengths)):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(m, np.array([l, 0.0, 0.0]), np.zeros((3, 3))), pin.SE3.Identity())
        parent = jid
        placement = pin.SE3(np.eye(3), np.array([l, 0.0, 0.0]))
    model.gravity.linear = np.array([0.0, -gravity, 0.0])
    return model, model.createData()


def rnea(masses, lengths, gravity, q, qd, qdd):
    import pinocchio as pin

    model, data = pinocchio_arm(masses, lengths, gravity)
    return np.array(pin.rnea(model, data, np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)))


def naive_count(expr):
    """(adds, mults) of a SymPy tree by the paper's rules, written independently of
    opcount.counting.ops: n-ary + is n-1 additions, n-ary * is n-1 multiplications (a -1
    factor is a free unary minus), x**2 one multiplication."""
    if expr.is_Symbol or expr.is_Number:
        return 0, 0
    adds = mults = 0
    args = list(expr.args)
    if isinstance(expr, sp.Add):
        adds += len(args) - 1
    elif isinstance(expr, sp.Mul):
        factors = [a for a in args if a != -1]
        mults += len(factors) - 1
        args = factors
    elif isinstance(expr, sp.Pow):
        assert expr.exp == 2, expr
        mults += 1
        args = [expr.base]
    else:
        raise AssertionError(f"unexpected node {expr}")
    for a in args:
        da, dm = naive_count(a)
        adds += da
        mults += dm
    return adds, mults


def close(a, b, rel=1e-9):
    """a equals the reference b to `rel` relative to b's largest entry (floor 1: absolute below 1)."""
    scale = max(1.0, float(np.max(np.abs(b))))
    return np.allclose(a, b, rtol=0, atol=rel * scale)


def draw_arm_and_state(draw, n):
    """A random n-link arm (0.1..20 kg, 0.1..3 m, g 0..20) and a state q, qd, qdd, from hypothesis's `draw`."""
    masses = draw(st.lists(st.floats(0.1, 20.0), min_size=n, max_size=n))
    lengths = draw(st.lists(st.floats(0.1, 3.0), min_size=n, max_size=n))
    g = draw(st.floats(0.0, 20.0))
    vec = lambda lim: draw(st.lists(st.floats(-lim, lim), min_size=n, max_size=n))  # noqa: E731
    return PlanarArm(masses, lengths, g), vec(np.pi), vec(3.0), vec(5.0)
