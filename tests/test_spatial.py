"""The chain Newton-Euler program against Pinocchio's rnea, and its operation counts.

Torques are evaluated from the program's own quantities (opcount.dynamics.numeric),
so what is checked is exactly what is counted.
"""

import dataclasses
import math
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opcount.counting.ops import dag_count
from opcount.dynamics.newton_euler import ArmSymbols
from opcount.dynamics.numeric import evaluate_program
from opcount.dynamics.spatial import chain_inverse_dynamics, derive_chain, derive_chain_program
from opcount.model.chain import Chain, Joint
from opcount.model.dh import chain_from_dh
from opcount.model.families import planar_inertia_family, spatial_family
from opcount.model.urdf import chain_from_urdf

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
DATA = Path(__file__).parent / "data"
URDFS = {
    "ur5": (ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf", None, "tool0"),
    "panda": (ROBOTS / "panda_description" / "urdf" / "panda.urdf", None, "panda_link8"),
    "panda_hand": (ROBOTS / "panda_description" / "urdf" / "panda.urdf", None, "panda_hand"),
    "iiwa": (DATA / "iiwa14.urdf", None, None),
    "pendulum": (ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_simple.urdf", None, None),
}
SLOW = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def close(ours, theirs):
    """1e-9 relative, with a floor of 1 N m."""
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


def random_body(rng):
    """Mass, centre of mass and a physically valid inertia (triangle inequality by construction)."""
    x, y, z = rng.uniform(0.01, 1.0, 3)
    axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = axes @ np.diag([y + z, x + z, x + y]) @ axes.T
    return float(rng.uniform(0.1, 5.0)), rng.uniform(-0.3, 0.3, 3), (inertia + inertia.T) / 2


def with_random_inertia(chain, rng, friction=False):
    joints = []
    for j in chain.joints:
        m, c, inertia = random_body(rng)
        extra = {}
        if friction:
            extra = dict(viscous=rng.uniform(0.1, 2), coulomb=rng.uniform(0.1, 2), armature=rng.uniform(0.1, 2))
        joints.append(dataclasses.replace(j, mass=m, com=c, inertia=inertia, **extra))
    return dataclasses.replace(chain, joints=tuple(joints))


def pin_from_chain(chain):
    """A Pinocchio model built joint by joint from the chain's placements (independent of opcount's maths)."""
    model = pin.Model()
    parent = 0
    for j in chain.joints:
        axis = np.array(j.axis)
        if j.kind == "R":
            jm = pin.JointModelRZ() if np.allclose(axis, [0, 0, 1]) else pin.JointModelRevoluteUnaligned(axis)
        else:
            jm = pin.JointModelPZ() if np.allclose(axis, [0, 0, 1]) else pin.JointModelPrismaticUnaligned(axis)
        placement = pin.SE3(np.array(j.rotation), np.array(j.translation))
        parent = model.addJoint(parent, jm, placement, j.name)
        model.appendBodyToJoint(parent, pin.Inertia(j.mass, np.array(j.com), np.array(j.inertia)), pin.SE3.Identity())
    model.gravity.linear = np.array(chain.gravity)
    model.armature = np.array([j.armature for j in chain.joints])
    return model


def pin_torques(model, chain, q, qd, qdd):
    tau = pin.rnea(model, model.createData(), q, qd, qdd)
    viscous = np.array([j.viscous for j in chain.joints])
    coulomb = np.array([j.coulomb for j in chain.joints])
    return tau + viscous * qd + coulomb * np.sign(qd)


def pin_from_urdf(path, chain):
    model = pin.buildModelFromUrdf(str(path))
    names = [j.name for j in chain.joints]
    lock = [model.getJointId(n) for n in model.names[1:] if n not in names]
    if lock:  # the Panda's fingers, rigid at their neutral position
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    assert list(model.names[1:]) == names
    model.gravity.linear = np.array(chain.gravity)
    return model


# --- URDF robots, random inertial parameters -------------------------------------------------


@pytest.mark.parametrize("robot", sorted(URDFS))
def test_urdf_robot_matches_rnea_with_random_inertia(robot):
    path, base, tip = URDFS[robot]
    chain = chain_from_urdf(path, base, tip, friction=False)
    rng = np.random.default_rng(sum(map(ord, robot)))
    model = pin_from_urdf(path, chain)
    for _ in range(3):
        randomized = with_random_inertia(chain, rng)
        for k, j in enumerate(randomized.joints, start=1):  # the same values on pin's side
            model.inertias[k] = pin.Inertia(j.mass, np.array(j.com), np.array(j.inertia))
        q, qd, qdd = rng.normal(size=(3, chain.dof)) * 2
        close(chain_inverse_dynamics(randomized, q, qd, qdd), pin_torques(model, randomized, q, qd, qdd))


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_urdf_robot_matches_rnea_with_file_inertia(robot):
    path, base, tip = URDFS[robot]
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)  # the Panda's fingers locked by Pinocchio, carried by opcount's link 7
    rng = np.random.default_rng(7)
    q, qd, qdd = rng.normal(size=(3, chain.dof))
    close(chain_inverse_dynamics(chain, q, qd, qdd), pin_torques(model, chain, q, qd, qdd))


def test_urdf_damping_is_viscous_friction():
    path, base, tip = URDFS["iiwa"]
    chain = chain_from_urdf(path, base, tip)
    assert all(j.viscous == 0.5 for j in chain.joints)
    model = pin_from_urdf(path, chain)
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.normal(size=(3, chain.dof))
    close(chain_inverse_dynamics(chain, q, qd, qdd), pin_torques(model, chain, q, qd, qdd))



# --- random chains ----------------------------------------------------------------------------


def _clear_of_snap(x: float, window: float = 1e-6) -> bool:
    """True unless `x` (or its sine/cosine, for an angle) is near, but not at, 0 or +-1: values within
    --snap (1e-9) of those are made exact on purpose, which would differ from Pinocchio's model."""
    return all(abs(v - k) == 0 or abs(v - k) > window for v in (x, math.sin(x), math.cos(x)) for k in (0, 1, -1))


def _floats(lo, hi):
    return st.floats(lo, hi).filter(_clear_of_snap)


def dh_rows(data, n):
    rows = []
    for _ in range(n):
        rows.append(dict(
            type=data.draw(st.sampled_from("RP")),
            alpha=data.draw(st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi]) | _floats(-3.2, 3.2)),
            a=data.draw(st.sampled_from([0.0]) | _floats(-1, 1)),
            d=data.draw(st.sampled_from([0.0]) | _floats(-1, 1)),
            theta=data.draw(st.sampled_from([0.0, math.pi / 2]) | _floats(-3.2, 3.2)),
        ))
    return rows


def dh_pose(rows, convention, q):
    """Direct product of the DH transforms (the textbook formulas, no Chain involved)."""
    def rz(t):
        return pin.SE3(pin.utils.rotate("z", t), np.zeros(3))

    def rx(t):
        return pin.SE3(pin.utils.rotate("x", t), np.zeros(3))

    def tz(x):
        return pin.SE3(np.eye(3), np.array([0.0, 0.0, x]))

    def tx(x):
        return pin.SE3(np.eye(3), np.array([x, 0.0, 0.0]))

    pose = pin.SE3.Identity()
    for row, qi in zip(rows, q):
        theta = row["theta"] + (qi if row["type"] == "R" else 0.0)
        d = row["d"] + (qi if row["type"] == "P" else 0.0)
        if convention == "modified":
            pose = pose * rx(row["alpha"]) * tx(row["a"]) * rz(theta) * tz(d)
        else:
            pose = pose * rz(theta) * tz(d) * tx(row["a"]) * rx(row["alpha"])
    return pose


@SLOW
@given(st.data())
def test_dh_kinematics_is_the_textbook_product(data):
    n = data.draw(st.integers(1, 5))
    convention = data.draw(st.sampled_from(["standard", "modified"]))
    rows = dh_rows(data, n)
    com = data.draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))
    rows[-1]["com"] = com
    q = data.draw(st.lists(st.floats(-3, 3), min_size=n, max_size=n))
    chain = chain_from_dh(rows, convention=convention)
    model = pin_from_chain(chain)
    d = model.createData()
    pin.forwardKinematics(model, d, np.array(q))
    last = d.oMi[n]
    if convention == "standard":  # DH frame N sits at the end of link N: one more trailing transform
        last = last * pin.SE3(pin.utils.rotate("x", rows[-1]["alpha"]), np.array([rows[-1]["a"], 0.0, 0.0]))
    expected = dh_pose(rows, convention, q)
    np.testing.assert_allclose(last.homogeneous, expected.homogeneous, atol=1e-9)
    # The row's centre of mass is given in DH frame N: the chain moved it into its joint frame.
    np.testing.assert_allclose(d.oMi[n].act(np.array(chain.joints[-1].com)), expected.act(np.array(com)), atol=1e-9)


@SLOW
@given(st.data())
def test_random_dh_chain_matches_rnea(data):
    n = data.draw(st.integers(1, 5))
    convention = data.draw(st.sampled_from(["standard", "modified"]))
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    rows = dh_rows(data, n)
    for row in rows:
        m, c, inertia = random_body(rng)
        row.update(mass=m, com=c.tolist(), inertia=inertia.tolist())
    chain = chain_from_dh(rows, convention=convention, gravity=rng.normal(size=3) * 5)
    model = pin_from_chain(chain)
    q, qd, qdd = rng.normal(size=(3, n))
    close(chain_inverse_dynamics(chain, q, qd, qdd), pin_torques(model, chain, q, qd, qdd))
    close(chain_inverse_dynamics(chain, q, qd, qdd, numeric_inertia=True), pin_torques(model, chain, q, qd, qdd))


@SLOW
@given(st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_unaligned_axes_match_rnea(n, seed):
    rng = np.random.default_rng(seed)
    joints = []
    for k in range(n):
        axis = rng.normal(size=3)
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot *= np.sign(np.linalg.det(rot))
        m, c, inertia = random_body(rng)
        joints.append(Joint(f"j{k}", str(rng.choice(["R", "P"])), axis=axis / np.linalg.norm(axis), rotation=rot,
                            translation=rng.normal(size=3), mass=m, com=c, inertia=inertia))
    chain = Chain(tuple(joints), gravity=(0.0, 0.0, -9.81))
    q, qd, qdd = rng.normal(size=(3, n))
    close(chain_inverse_dynamics(chain, q, qd, qdd), pin_torques(pin_from_chain(chain), chain, q, qd, qdd))


@SLOW
@given(st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_friction_and_armature_match(n, seed):
    rng = np.random.default_rng(seed)
    rows = [dict(type=str(rng.choice(["R", "P"])), alpha=float(rng.choice([0, math.pi / 2, -math.pi / 2])),
                 a=float(rng.uniform(-1, 1)), d=float(rng.uniform(-1, 1)), theta=0.0) for _ in range(n)]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified"), rng, friction=True)
    q, qd, qdd = rng.normal(size=(3, n))
    expected = pin_torques(pin_from_chain(chain), chain, q, qd, qdd)
    close(chain_inverse_dynamics(chain, q, qd, qdd), expected)
    close(chain_inverse_dynamics(chain, q, qd, qdd, numeric_inertia=True), expected)
    d = derive_chain(chain)
    names = {s.name for s in d.program.inputs}
    assert {f"{p}_{i}" for p in ("fv", "fc", "Ia") for i in range(1, n + 1)} <= names
    assert d.sign_inputs == {sp.Symbol(f"sgn_{i}", real=True) for i in range(1, n + 1)}


def test_unmodelled_friction_adds_no_symbols():
    program = derive_chain_program(spatial_family(3))
    assert not {s.name for s in program.inputs} & {"fv_1", "fc_1", "Ia_1", "sgn_1"}


def test_symbolic_geometry_evaluates_to_the_same_torques():
    chain = with_random_inertia(spatial_family(4), np.random.default_rng(5))
    d = derive_chain(chain, symbolic_geometry=True)
    assert {"px_2", "pz_1", "g_z"} <= {s.name for s, _ in d.parameters}
    rng = np.random.default_rng(6)
    q, qd, qdd = rng.normal(size=(3, 4))
    values = dict(d.parameters) | state_values(4, q, qd, qdd)
    close(evaluate_program(d.program, values), pin_torques(pin_from_chain(chain), chain, q, qd, qdd))


def state_values(n, q, qd, qdd):
    S = ArmSymbols(n)
    values = {}
    for k in range(n):
        values |= {S.q[k]: q[k], S.qd[k]: qd[k], S.qdd[k]: qdd[k], S.s[k]: math.sin(q[k]), S.c[k]: math.cos(q[k])}
    return values


def test_control_law_replaces_the_acceleration():
    chain = with_random_inertia(spatial_family(3), np.random.default_rng(8))
    d = derive_chain(chain, control_law=True)
    S = ArmSymbols(3)
    rng = np.random.default_rng(9)
    q, qd, q_des, qd_des, qdd_des, kp, kv = rng.normal(size=(7, 3))
    u = qdd_des + kv * (qd_des - qd) + kp * (q_des - q)
    values = dict(d.parameters) | state_values(3, q, qd, np.zeros(3))
    for k in range(3):
        values |= {S.q_des[k]: q_des[k], S.qd_des[k]: qd_des[k], S.qdd_des[k]: qdd_des[k], S.kp[k]: kp[k],
                   S.kv[k]: kv[k]}
    assert "u_1" in d.program.by_name and not set(S.qdd) & set(d.program.inputs)
    close(evaluate_program(d.program, values), pin_torques(pin_from_chain(chain), chain, q, qd, u))


# --- program structure -----------------------------------------------------------------------


def test_program_shape():
    chain = chain_from_dh([dict(type="R", alpha=0, a=0, d=0, theta=0, mass=1),
                           dict(type="P", alpha=math.pi / 2, a=0.3, d=0, theta=0, mass=1)], convention="modified")
    p = derive_chain_program(chain)
    assert p.dof == 2 and p.variant == "correct" and len(p.outputs) == 2
    assert {s.name for s in p.trig_inputs} == {"s1", "c1"}  # only revolute joints have trig inputs
    used = set(p.outputs)
    for qty in reversed(p.quantities):
        assert qty.expr != 0
        if qty.symbol in used:
            used |= set(qty.operands)
    assert all(qty.symbol in used for qty in p.quantities)  # nothing unused survives
    assert all(1 <= qty.link <= 2 and qty.description for qty in p.quantities)


def test_quantity_names_are_unique():
    rng = np.random.default_rng(2)
    joints = [Joint(f"j{k}", "RP"[k % 2], axis=(0.6, 0.8, 0.0), translation=rng.normal(size=3), mass=1.0)
              for k in range(12)]
    for chain in (spatial_family(12), Chain(tuple(joints))):
        for flags in ({}, dict(symbolic_geometry=True, control_law=True)):
            names = [qty.name for qty in derive_chain_program(chain, **flags).quantities]
            assert len(names) == len(set(names))


def test_snapping_reports_the_largest_deviation():
    d = derive_chain(chain_from_dh([dict(type="R", alpha=math.pi / 2, a=0, d=0, theta=0, mass=1)] * 2,
                                   convention="modified"))
    assert 0 < d.max_snap < 1e-15  # cos(pi/2) is 6e-17, not 0
    unsnapped = derive_chain(chain_from_dh([dict(type="R", alpha=math.pi / 2, a=0, d=0, theta=0, mass=1)] * 2,
                                           convention="modified"), snap=0.0)
    assert dag_count(unsnapped.program.quantities).mults > dag_count(d.program.quantities).mults


# Speed (a 7-DOF URDF analysed in under 2 s, a 50-DOF family member in seconds) is measured by
# benchmarks/bench_chain_analyze.py, not asserted here: the machine running the tests may be loaded.


# --- operation counts against SymPyBotics' published figures ----------------------------------

PUMA_ALPHA = (0.0, -math.pi / 2, 0.0, math.pi / 2, -math.pi / 2, math.pi / 2)
PUMA_A = (0.0, 0.0, 0.4318, -0.0203, 0.0, 0.0)
PUMA_D = (0.0, 0.2435, -0.0934, 0.4331, 0.0, 0.0)


def puma_chain():
    rows = [dict(type="R", alpha=al, a=a, d=d, theta=0.0, mass=1.0) for al, a, d in zip(PUMA_ALPHA, PUMA_A, PUMA_D)]
    return chain_from_dh(rows, convention="modified", name="PUMA 560")


def test_puma_counts_beat_sympybotics():
    program = derive_chain_program(puma_chain())
    assert sum(1 for s in program.inputs if s.name.startswith(("m_", "mx_", "XX_", "ZZ_"))) == 4 * 6
    ops = dag_count(program.quantities)
    assert ops.mults < 378 and ops.adds < 319  # SymPyBotics' PUMA 560 benchmark


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_planar_counts_beat_sympybotics(n):
    program = derive_chain_program(planar_inertia_family(n), symbolic_geometry=True)
    assert {f"px_{i}" for i in range(2, n + 1)} <= {s.name for s in program.inputs}  # lengths symbolic
    ops = dag_count(program.quantities)
    assert ops.mults < 40 * n - 30 and ops.adds < 31 * n - 28  # SymPyBotics' planar n-R figures


@pytest.mark.parametrize("robot, tip", [("ur5", "forearm_link"), ("panda", "panda_link4")])
def test_a_tip_inside_the_arm_locks_the_rest_as_pinocchio_does(robot, tip):
    path = URDFS[robot][0]
    chain = chain_from_urdf(path, None, tip, friction=False)
    model = pin_from_urdf(path, chain)  # every joint past the tip locked at 0 by buildReducedModel
    rng = np.random.default_rng(11)
    q, qd, qdd = rng.normal(size=(3, chain.dof))
    close(chain_inverse_dynamics(chain, q, qd, qdd), pin_torques(model, chain, q, qd, qdd))
    locked = [n for n in chain.notes if "locked at 0" in n]
    assert locked and all(n.endswith(f"carried by link {tip}") for n in locked[:1])
