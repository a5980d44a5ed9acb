"""Kinematic trees: one model (`Chain` with ``parents``) for serial arms, humanoids, quadrupeds and
dual arms, its Newton-Euler derivation over the tree checked against Pinocchio's `rnea`.

Robots from example-robot-data (Talos, Solo12, Baxter) and random trees (hypothesis: random
branching, revolute and prismatic joints, random inertial parameters), each built for Pinocchio
directly from the same numbers, not through opcount's loader.
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from opcount.errors import InvalidInputError
from opcount.model.chain import Chain, Joint

pin = pytest.importorskip("pinocchio")

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"


def robot_file(relative: str) -> Path:
    path = ROBOTS / relative
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relative}")
    return path


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)


def _pin_tau(model, tree: Chain, q, qd, qdd) -> np.ndarray:
    """Pinocchio's rnea on `model`, its joints matched to the tree's by name."""
    data = model.createData()
    qp, vp, ap = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
    order = []
    for k, j in enumerate(tree.joints):
        jm = model.joints[model.getJointId(j.name)]
        if jm.nq == 2:  # a continuous joint: (cos, sin)
            qp[jm.idx_q:jm.idx_q + 2] = [np.cos(q[k]), np.sin(q[k])]
        else:
            qp[jm.idx_q] = q[k]
        vp[jm.idx_v], ap[jm.idx_v] = qd[k], qdd[k]
        order.append(jm.idx_v)
    assert model.nv == tree.dof
    return pin.rnea(model, data, qp, vp, ap)[order]


def _file_model(path, tree: Chain):
    """Pinocchio's model of the file, joints the tree does not keep locked at 0."""
    full = pin.buildModelFromUrdf(str(path))
    keep = {j.name for j in tree.joints}
    lock = [jid for jid in range(1, full.njoints) if full.names[jid] not in keep]
    return pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full


def _relative(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("robot, base, tips, dof, depth", [
    ("talos_data/robots/talos_reduced.urdf", None, None, 32, 10),
    ("solo_description/robots/solo12.urdf", None, None, 12, 3),
    ("baxter_description/urdf/baxter.urdf", None, ["left_gripper", "right_gripper"], 14, 7),
    # A base inside the robot, rotated in the world: gravity must stay the world's.
    ("baxter_description/urdf/baxter.urdf", "left_lower_shoulder", ["left_gripper"], 5, 5),
    ("talos_data/robots/talos_reduced.urdf", "base_link", ["leg_left_6_link"], 6, 6),
])
def test_tree_torques_equal_pinocchio(robot, base, tips, dof, depth):
    from opcount.dynamics.spatial import chain_inverse_dynamics
    from opcount.model.urdf_tree import tree_from_urdf

    path = robot_file(robot)
    tree = tree_from_urdf(path, base=base, tips=tips, friction=False)
    assert (tree.dof, tree.depth) == (dof, depth)
    model = _file_model(path, tree)
    for seed in range(2):
        q, qd, qdd = _states(tree.dof, seed)
        assert _relative(chain_inverse_dynamics(tree, q, qd, qdd), _pin_tau(model, tree, q, qd, qdd)) < 1e-9


def test_a_leg_seen_from_a_rotated_base_link_gets_the_worlds_gravity():
    # Baxter's left arm from its lower shoulder: the shoulder is rotated in the world, so gravity
    # in its frame is not (0, 0, -9.81).
    from opcount.model.urdf_tree import tree_from_urdf

    tree = tree_from_urdf(robot_file("baxter_description/urdf/baxter.urdf"), base="left_lower_shoulder",
                          tips=["left_gripper"])
    assert np.linalg.norm(tree.gravity) == pytest.approx(9.81)
    assert abs(tree.gravity[2] + 9.81) > 1e-3


def test_mimic_joints_are_refused_by_name_and_locked_when_not_kept():
    from opcount.model.urdf_tree import tree_from_urdf

    path = robot_file("baxter_description/urdf/baxter.urdf")
    with pytest.raises(InvalidInputError, match="mimic"):
        tree_from_urdf(path)
    tree = tree_from_urdf(path, tips=["left_gripper", "right_gripper"])
    assert not any("finger" in j.name for j in tree.joints)


def test_parents_are_checked():
    j = Joint("a", "R")
    with pytest.raises(InvalidInputError, match="parent of joint 2"):
        Chain((j, Joint("b", "R")), parents=(0, 2))
    with pytest.raises(InvalidInputError, match="parents must be"):
        Chain((j,), parents=(0, 0))
    assert Chain((j, Joint("b", "R"))).serial
    assert Chain((j, Joint("b", "R")), parents=(0, 0)).children(0) == (1, 2)


# -- random trees, built for Pinocchio from the same numbers -------------------------------------------

def _rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@st.composite
def random_trees(draw):
    n = draw(st.integers(1, 7))
    parents = tuple(draw(st.integers(0, i - 1)) for i in range(1, n + 1))
    kinds = [draw(st.sampled_from("RRP")) for _ in range(n)]
    seed = draw(st.integers(0, 2**31))
    aligned = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    rng = np.random.default_rng(seed)
    joints = []
    for k in range(n):
        axis = np.eye(3)[rng.integers(3)] if aligned[k] else rng.normal(size=3)
        points = rng.normal(size=(4, 3)) * 0.2  # a physical inertia: that of four point masses
        inertia = sum(w * (r @ r * np.eye(3) - np.outer(r, r)) for w, r in zip(rng.uniform(0.1, 1, 4), points))
        joints.append(Joint(f"j{k + 1}", kinds[k], axis=axis / np.linalg.norm(axis), rotation=_rotation(rng),
                            translation=rng.uniform(-0.5, 0.5, 3), mass=rng.uniform(0.1, 3),
                            com=rng.uniform(-0.2, 0.2, 3), inertia=inertia))
    gravity = rng.normal(size=3) * 5
    return Chain(tuple(joints), gravity=tuple(gravity), name="random tree", parents=parents), seed


def _pin_model(tree: Chain):
    model = pin.Model()
    model.gravity = pin.Motion(np.array([*tree.gravity, 0.0, 0.0, 0.0]))
    ids = [0]
    for k, j in enumerate(tree.joints):
        axis = np.array(j.axis)
        jm = pin.JointModelRevoluteUnaligned(axis) if j.kind == "R" else pin.JointModelPrismaticUnaligned(axis)
        placement = pin.SE3(np.array(j.rotation), np.array(j.translation))
        jid = model.addJoint(ids[tree.parents[k]], jm, placement, j.name)
        model.appendBodyToJoint(jid, pin.Inertia(j.mass, np.array(j.com), np.array(j.inertia)), pin.SE3.Identity())
        ids.append(jid)
    return model


@settings(max_examples=25, deadline=None)
@given(random_trees())
def test_random_trees_equal_pinocchio(case):
    from opcount.dynamics.spatial import chain_inverse_dynamics

    tree, seed = case
    q, qd, qdd = _states(tree.dof, seed)
    assert _relative(chain_inverse_dynamics(tree, q, qd, qdd), _pin_tau(_pin_model(tree), tree, q, qd, qdd)) < 1e-9
