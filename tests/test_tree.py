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


# -- the recursive split along the tree's edges ------------------------------------------------------

def _cost(ops) -> float:
    return ops.adds + 4 * ops.mults


@pytest.mark.parametrize("robot, tips", [
    ("talos_data/robots/talos_reduced.urdf", None),
    ("solo_description/robots/solo12.urdf", None),
    ("baxter_description/urdf/baxter.urdf", ["left_gripper", "right_gripper"]),
])
def test_the_recursive_split_of_a_tree_follows_its_edges(robot, tips):
    from opcount.counting.ops import dag_count
    from opcount.counting.recursive import recursive_scheme_of
    from opcount.dynamics.spatial import derive_chain
    from opcount.model.urdf_tree import tree_from_urdf

    tree = tree_from_urdf(robot_file(robot), tips=tips)
    program = derive_chain(tree).program
    scheme = recursive_scheme_of(program)
    # Every quantity is computed by exactly one controller: the split's sum is the central cost.
    assert sum(_cost(scheme.controller_ops(i)) for i in range(1, tree.dof + 1)) == _cost(dag_count(program.quantities))
    # A step receives only from its parent (forward) and its children (backward), and a root's
    # forward step and backward send are empty: the messages run along the tree's edges.
    for i in range(1, tree.dof + 1):
        parent = tree.parents[i - 1]
        if parent == 0:
            assert scheme.forward[i - 1].receives == () and scheme.backward[i - 1].sends == ()
        else:
            assert set(scheme.forward[i - 1].receives) <= set(scheme.forward[parent - 1].sends)
            assert set(scheme.backward[i - 1].sends) <= set(scheme.backward[parent - 1].receives)
        if not tree.children(i):
            assert scheme.forward[i - 1].sends == () and scheme.backward[i - 1].receives == ()
    # Branches run in parallel: the critical path lies between the deepest path's two steps and
    # that path's forward steps plus every backward step, well below the central cost.
    leaves = [i for i in range(1, tree.dof + 1) if not tree.children(i)]
    lower = max(_along(scheme, tree, leaf, "both") for leaf in leaves)
    upper = max(_along(scheme, tree, leaf, "forward") for leaf in leaves) + sum(
        _cost(step.ops) for step in scheme.backward)
    path = scheme.critical_path(_cost)
    assert lower <= path <= upper
    assert path < _cost(dag_count(program.quantities)) / 1.9


def _along(scheme, tree, leaf, steps) -> float:
    """The cost of the steps of every controller from `leaf` up to the base."""
    total, node = 0.0, leaf
    while node:
        total += _cost(scheme.forward[node - 1].ops)
        if steps == "both":
            total += _cost(scheme.backward[node - 1].ops)
        node = tree.parents[node - 1]
    return total


@settings(max_examples=10, deadline=None)
@given(random_trees())
def test_the_recursive_split_of_a_tree_run_as_isolated_controllers_gives_pinocchios_torques(case):
    # Each controller holds only its own memory and what its parent and children send it.
    from opcount.counting.recursive import recursive_scheme_of, run_scheme
    from opcount.dynamics.newton_euler import ArmSymbols
    from opcount.dynamics.spatial import derive_chain

    tree, seed = case
    derivation = derive_chain(tree)
    scheme = recursive_scheme_of(derivation.program)
    q, qd, qdd = _states(tree.dof, seed)
    S = ArmSymbols(tree.dof)
    values = dict(derivation.parameters)
    for k in range(tree.dof):
        values.update({S.q[k]: q[k], S.qd[k]: qd[k], S.qdd[k]: qdd[k]})
    tau = run_scheme(scheme, values)
    assert _relative(tau, _pin_tau(_pin_model(tree), tree, q, qd, qdd)) < 1e-9


def test_analyze_takes_a_whole_tree_and_compare_refuses_it_in_one_line(run):
    path = robot_file("solo_description/robots/solo12.urdf")
    res = run("analyze", "--urdf", str(path), "--form", "recursive", "--format", "json")
    assert res.exit_code == 0, res.output
    res = run("compare", "--urdf", str(path))
    assert res.exit_code == 2
    lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("note:")]
    assert len(lines) == 1 and "kinematic tree" in lines[0]


def test_a_chain_with_a_rotated_base_link_equals_pinocchio_with_the_upstream_joints_at_zero():
    # The audit's case: Baxter's left arm from its lower shoulder was 26 N m off with gravity
    # applied in the shoulder's own frame.
    from opcount.dynamics.spatial import chain_inverse_dynamics
    from opcount.model.urdf import chain_from_urdf

    path = robot_file("baxter_description/urdf/baxter.urdf")
    chain = chain_from_urdf(path, base="left_lower_shoulder", tip="left_gripper", friction=False)
    model = _file_model(path, chain)
    q, qd, qdd = _states(chain.dof, 4)
    assert _relative(chain_inverse_dynamics(chain, q, qd, qdd), _pin_tau(model, chain, q, qd, qdd)) < 1e-9


def test_no_friction_and_no_armature_leave_the_files_terms_out(run, tmp_path):
    from opcount.model.dh import chain_from_dh

    rows = [dict(type="R", alpha=0.0, a=0.3, d=0.0, theta=0.0, mass=1.0, viscous=0.5, coulomb=0.2, armature=0.1),
            dict(type="R", alpha=1.2, a=0.2, d=0.1, theta=0.0, mass=1.0)]
    chain = chain_from_dh(rows)
    bare = chain.without(friction=True, armature=True)
    assert all(j.viscous == j.coulomb == j.armature == 0 for j in bare.joints)
    assert chain.without() is chain
    path = tmp_path / "arm.toml"
    path.write_text("".join("[[joint]]\n" + "".join(f"{k} = {v!r}\n" if isinstance(v, str) else f"{k} = {float(v)}\n"
                                                    for k, v in r.items()) for r in rows).replace("'", '"'))
    full = run("analyze", "--dh", str(path), "--form", "central", "--format", "json")
    less = run("analyze", "--dh", str(path), "--form", "central", "--format", "json", "--no-friction", "--no-armature")
    assert full.exit_code == less.exit_code == 0, full.output + less.output
    import json

    assert json.loads(less.stdout)["centralized_cost"] < json.loads(full.stdout)["centralized_cost"]
    res = run("analyze", "--dof", "3", "--no-friction")
    assert res.exit_code == 2 and "--no-friction needs --urdf or --dh" in res.stderr


def test_chain_from_dh_takes_a_path_and_notes_angles_that_look_like_degrees():
    from opcount.model.dh import chain_from_dh

    path = Path(__file__).parent / "data" / "dh_random_modified_rrpr.toml"
    assert chain_from_dh(path).dof == 4
    chain = chain_from_dh([dict(type="R", alpha=90.0, a=0.1, d=0.0, theta=0.0, mass=1.0)])
    assert any("DH row 1" in n and "degrees" in n for n in chain.notes)
