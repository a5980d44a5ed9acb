"""Chains, their loaders (URDF, DH, TOML) and the refusal of bad input."""

import math
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import opcount
from opcount import inverse_dynamics
from opcount.dynamics.spatial import chain_inverse_dynamics
from opcount.errors import InvalidInputError
from opcount.model.chain import Chain, Joint, planar_chain
from opcount.model.dh import chain_from_dh, load_dh_toml
from opcount.model.families import planar_inertia_family, spatial_family
from opcount.model.urdf import chain_from_urdf

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA = ROBOTS / "panda_description" / "urdf" / "panda.urdf"


def one_line(excinfo):
    text = str(excinfo.value)
    assert text and "\n" not in text
    return text


# --- Joint and Chain validation --------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(mass=float("nan")), "NaN"),
        (dict(translation=(0, math.inf, 0)), "NaN or infinite"),
        (dict(mass=-1.0), "mass must be >= 0"),
        (dict(inertia=((1, 0.5, 0), (0, 1, 0), (0, 0, 1))), "not symmetric"),
        (dict(inertia=((1, 0, 0), (0, -1, 0), (0, 0, 1))), "positive semi-definite"),
        (dict(inertia=((1, 0, 0), (0, 1, 0), (0, 0, 3))), "triangle inequality"),
        (dict(axis=(0, 0, 2)), "unit vector"),
        (dict(rotation=((1, 0, 0), (0, 1, 0), (0, 0, 2))), "orthonormal"),
        (dict(rotation=((1, 0, 0), (0, 1, 0), (0, 0, -1))), "orthonormal"),  # a reflection
        (dict(kind="X"), "kind must be 'R' or 'P'"),
        (dict(viscous=-1), "viscous must be >= 0"),
        (dict(com=(1, 2)), "shape"),
    ],
)
def test_joint_refuses_bad_values(kwargs, words):
    args = dict(name="j", kind="R") | kwargs
    with pytest.raises(InvalidInputError) as exc:
        Joint(**args)
    assert words in one_line(exc)


def test_nearly_unit_axis_is_normalised():
    j = Joint("j", "R", axis=(0, 0, 1 + 5e-7))
    assert j.axis == (0.0, 0.0, 1.0)


def test_chain_refuses_empty_and_nan_gravity():
    with pytest.raises(InvalidInputError):
        Chain(())
    with pytest.raises(InvalidInputError) as exc:
        Chain((Joint("j", "R"),), gravity=(0, float("nan"), 0))
    assert "gravity" in one_line(exc)


@settings(max_examples=30, deadline=None)
@given(st.floats(0, 10), st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.integers(0, 2**32 - 1))
def test_inertial_parameters_are_pinocchios(mass, com, seed):
    rng = np.random.default_rng(seed)
    x, y, z = rng.uniform(0, 1, 3)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = rot @ np.diag([y + z, x + z, x + y]) @ rot.T
    j = Joint("j", "R", mass=mass, com=com, inertia=(inertia + inertia.T) / 2)
    m, mx, my, mz, xx, xy, xz, yy, yz, zz = j.inertial_parameters()
    # Pinocchio orders them m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz (about the frame origin).
    expected = pin.Inertia(mass, np.array(com), np.array(j.inertia)).toDynamicParameters()
    np.testing.assert_allclose([m, mx, my, mz, xx, xy, yy, xz, yz, zz], expected, atol=1e-12)


# --- factories -------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_planar_chain_gives_the_planar_programs_torques(n, seed):
    rng = np.random.default_rng(seed)
    masses, lengths = rng.uniform(0.5, 10, n), rng.uniform(0.5, 6, n)
    q, qd, qdd = rng.normal(size=(3, n))
    arm = opcount.PlanarArm(masses, lengths, 9.81)
    expected = inverse_dynamics(arm, q, qd, qdd)
    ours = chain_inverse_dynamics(planar_chain(masses, lengths, 9.81), q, qd, qdd)
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


def test_planar_chain_refuses_what_planar_arm_refuses():
    with pytest.raises(InvalidInputError):
        planar_chain([1, -1], [1, 1])


def test_families_have_full_inertia_and_dof():
    for chain in (planar_inertia_family(3), spatial_family(5)):
        assert all(all(v != 0 for v in j.inertial_parameters()) for j in chain.joints)
    assert planar_inertia_family(3).dof == 3 and spatial_family(5).dof == 5
    alphas = [np.arctan2(j.rotation[2][1], j.rotation[2][2]) for j in spatial_family(4).joints]
    np.testing.assert_allclose(alphas, [0, math.pi / 2, -math.pi / 2, math.pi / 2])


# --- URDF --------------------------------------------------------------------------------------

URDF_HEAD = '<?xml version="1.0"?>\n<robot name="t">\n'


def write(tmp_path, body, name="t.urdf"):
    path = tmp_path / name
    path.write_text(URDF_HEAD + body + "</robot>\n")
    return path


def link(name, inertial=True, rpy="0 0 0"):
    if not inertial:
        return f'<link name="{name}"/>\n'
    return (f'<link name="{name}"><inertial><origin xyz="0.1 0.2 0.3" rpy="{rpy}"/><mass value="2"/>'
            '<inertia ixx="0.3" ixy="0.01" ixz="0.02" iyy="0.4" iyz="0.03" izz="0.5"/></inertial></link>\n')


def joint(name, parent, child, kind="revolute", extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0.1 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 1 0"/>'
            f'<limit effort="1" velocity="1" lower="-1" upper="1"/>{extra}</joint>\n')  # urdfdom wants limits


def test_fixed_joints_merge_like_pinocchio(tmp_path):
    body = (link("base") + link("a", rpy="0.5 0.1 -0.3") + link("b", rpy="0.2 0.4 0.6") + link("c")
            + link("d", inertial=False) + link("side", rpy="1 2 3")
            + joint("j1", "base", "a") + joint("fix", "a", "b", "fixed") + joint("j2", "b", "c", "continuous")
            + joint("j3", "c", "d", "prismatic") + joint("glued", "a", "side", "fixed"))
    path = write(tmp_path, body)
    chain = chain_from_urdf(path, tip="d")  # "side" is a second leaf
    assert [j.name for j in chain.joints] == ["j1", "j2", "j3"] and [j.kind for j in chain.joints] == ["R", "R", "P"]
    assert any("link d has no <inertial>" in note for note in chain.notes)
    assert any("fixed joint fix merged" in note for note in chain.notes)
    model = pin.buildModelFromUrdf(str(path))
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.normal(size=(3, 3))
    # Pinocchio's continuous joint takes (cos q, sin q) as its configuration.
    q_pin = np.concatenate(
        [[math.cos(x), math.sin(x)] if model.joints[k + 1].nq == 2 else [x] for k, x in enumerate(q)]
    )
    expected = pin.rnea(model, model.createData(), q_pin, qd, qdd)
    np.testing.assert_allclose(chain_inverse_dynamics(chain, q, qd, qdd), expected, atol=1e-9)


def test_urdf_base_and_tip_select_a_sub_chain():
    chain = chain_from_urdf(UR5, base="shoulder_link", tip="wrist_2_link")
    assert [j.name for j in chain.joints] == ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint"]


@pytest.mark.parametrize(
    "body, kwargs, words",
    [
        (link("a") + link("b") + link("c") + joint("j1", "a", "b") + joint("j2", "a", "c"), {}, "several leaf links"),
        (link("a") + link("b") + joint("j1", "a", "b"), dict(tip="nope"), "unknown tip link 'nope'; links are"),
        (link("a") + link("b") + joint("j1", "a", "b"), dict(base="nope"), "unknown base link"),
        (link("a") + link("b") + joint("j1", "a", "b", "floating"), {}, "joint j1 is floating"),
        (link("a") + link("b") + joint("j1", "a", "b", "planar"), {}, "joint j1 is planar"),
        (link("a") + link("b") + link("c") + joint("j1", "a", "b")
         + joint("j2", "b", "c", extra='<mimic joint="j1"/>'), {}, "joint j2 mimics j1"),
        (link("a") + link("b") + joint("j1", "a", "b", "fixed"), {}, "no movable joint"),
        (link("a") + link("b") + joint("j1", "a", "zz"), {}, "unknown link"),
    ],
)
def test_urdf_refuses_bad_chains(tmp_path, body, kwargs, words):
    with pytest.raises(InvalidInputError) as exc:
        chain_from_urdf(write(tmp_path, body), **kwargs)
    assert words in one_line(exc)


def test_floating_joint_off_the_chain_is_fine(tmp_path):
    body = (link("a") + link("b") + link("c") + joint("j1", "a", "b") + joint("free", "b", "c", "floating"))
    chain = chain_from_urdf(write(tmp_path, body), tip="b")
    assert chain.dof == 1 and any("free" in note for note in chain.notes)


def test_urdf_refuses_malformed_xml_and_missing_files(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(URDF_HEAD + '<link name="a">')
    with pytest.raises(InvalidInputError) as exc:
        chain_from_urdf(bad)
    assert "not well-formed XML" in one_line(exc)
    with pytest.raises(InvalidInputError) as exc:
        chain_from_urdf(tmp_path / "none.urdf")
    assert "not found" in one_line(exc)
    with pytest.raises(InvalidInputError) as exc:
        chain_from_urdf(write(tmp_path, link("a") + link("b") + joint("j", "a", "b").replace("0 1 0", "1 0")))
    assert "axis" in one_line(exc)


def test_panda_arm_with_its_fingers_locked():
    chain = chain_from_urdf(PANDA, tip="panda_hand")
    assert [j.name for j in chain.joints] == [f"panda_joint{k}" for k in range(1, 8)]
    assert sum("finger" in note and "locked at 0" in note for note in chain.notes) == 2
    dropped = chain_from_urdf(PANDA, tip="panda_hand", off_chain="drop")
    assert sum("finger" in note and "dropped" in note for note in dropped.notes) == 2
    # The fingers' mass in the file (0.015 kg each) rides on link 7 unless dropped.
    assert chain.joints[-1].mass == pytest.approx(dropped.joints[-1].mass + 0.03)


def test_off_chain_must_be_lock_or_drop():
    with pytest.raises(InvalidInputError) as exc:
        chain_from_urdf(PANDA, tip="panda_hand", off_chain="keep")
    assert "off_chain" in one_line(exc)


# --- DH -----------------------------------------------------------------------------------------


def test_dh_conventions_describe_the_same_arm_differently():
    # A 2-R planar arm: standard rows (a on the row of its own link), modified (a on the next row).
    std = chain_from_dh([dict(type="R", alpha=0, a=1.0, d=0, theta=0), dict(type="R", alpha=0, a=2.0, d=0, theta=0)])
    mod = chain_from_dh([dict(type="R", alpha=0, a=0, d=0, theta=0), dict(type="R", alpha=0, a=1.0, d=0, theta=0)],
                        convention="modified")
    assert [j.translation for j in std.joints] == [j.translation for j in mod.joints]


def test_dh_offsets_enter_the_placement():
    (j,) = chain_from_dh([dict(type="P", alpha=0, a=0, d=0.5, theta=math.pi / 2)], convention="modified").joints
    np.testing.assert_allclose(j.translation, [0, 0, 0.5])
    np.testing.assert_allclose(j.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize(
    "rows, kwargs, words",
    [
        ([dict(type="R", alpha=0, a=0, d=0)], {}, "DH row 1: missing ['theta']"),
        ([dict(type="R", alpha=0, a=0, d=0, theta=0, colour=1)], {}, "unknown keys ['colour']"),
        ([dict(type="R", alpha=0, a=0, d=0, theta=0)], dict(convention="craig"), "unknown DH convention"),
        ([dict(type="Q", alpha=0, a=0, d=0, theta=0)], {}, "'type' must be 'R' or 'P'"),
        ([dict(type="R", alpha="x", a=0, d=0, theta=0)], {}, "'alpha' must be a number"),
        ([dict(type="R", alpha=0, a=0, d=0, theta=0, mass=-1)], {}, "mass must be >= 0"),
        ([dict(type="R", alpha=0, a=0, d=0, theta=0, inertia=[1, 0, 0, -1, 0, 1])], {}, "positive semi-definite"),
        ([dict(type="R", alpha=0, a=0, d=0, theta=0, inertia=[1, 2])], {}, "'inertia' must be 6 numbers"),
        ([], {}, "non-empty list"),
    ],
)
def test_dh_refuses_bad_rows(rows, kwargs, words):
    with pytest.raises(InvalidInputError) as exc:
        chain_from_dh(rows, **kwargs)
    assert words in one_line(exc)


def test_dh_toml_round_trip(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text('name = "two"\nconvention = "modified"\ngravity = [0, 0, -9.8]\n'
                    '[[joint]]\ntype = "R"\nalpha = 0.0\na = 0.0\nd = 0.1\ntheta = 0.0\nmass = 2.0\n'
                    'com = [0.1, 0, 0]\ninertia = [0.1, 0, 0, 0.1, 0, 0.1]\nviscous = 0.5\n'
                    '[[joint]]\ntype = "P"\nalpha = 1.5707963267948966\na = 0.3\nd = 0.0\ntheta = 0.0\n')
    chain = load_dh_toml(path)
    assert chain.name == "two" and chain.dof == 2 and chain.gravity == (0.0, 0.0, -9.8)
    assert chain.joints[0].viscous == 0.5 and chain.joints[1].kind == "P"


@pytest.mark.parametrize(
    "text, words",
    [
        ("x = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
        ("[[joint]]\ntype = 'R'\n", "missing"),
        ("name = 'a'\n", "no [[joint]] rows"),
        ("oops = 1\n[[joint]]\n", "unknown keys ['oops']"),
        ("convention = 'dh'\n[[joint]]\ntype='R'\nalpha=0\na=0\nd=0\ntheta=0\n", "unknown DH convention"),
        ("= broken", "not valid TOML"),
    ],
)
def test_dh_toml_refuses_bad_files(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InvalidInputError) as exc:
        load_dh_toml(path)
    assert words in one_line(exc)


def test_dh_toml_missing_file(tmp_path):
    with pytest.raises(InvalidInputError) as exc:
        load_dh_toml(tmp_path / "none.toml")
    assert "not found" in one_line(exc)


def test_urdf_loading_needs_no_mesh_library():
    # opcount.model.urdfxml reads links, joints and inertials itself: reading the Panda (meshes
    # named in its visuals) imports no URDF or mesh package.
    import subprocess
    import sys

    code = (f"from opcount.model.urdf import chain_from_urdf\nimport sys\n"
            f"chain_from_urdf({str(PANDA)!r}, tip='panda_hand')\n"
            "assert not {m.split('.')[0] for m in sys.modules} & {'yourdfpy', 'trimesh', 'urdf_parser_py'}\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_dh_row_without_mass_is_massless_with_a_note():
    chain = chain_from_dh([dict(type="R", alpha=0.0, a=1.0, d=0.0, theta=0.0, mass=2.0),
                           dict(type="R", alpha=0.0, a=1.0, d=0.0, theta=0.0, name="elbow")])
    assert chain.joints[1].mass == 0.0
    assert chain.notes == ("DH row 2 (elbow) gives no mass: link 2 is massless",)


def test_a_one_joint_chain_is_one_joint():
    chain = chain_from_dh([dict(type="P", alpha=0.0, a=0.0, d=0.0, theta=0.0, mass=1.0)], name="slider")
    assert chain.label == "slider (1 joint)"
    assert chain_from_dh([dict(type="R", alpha=0.0, a=1.0, d=0.0, theta=0.0, mass=1.0)] * 2).label.endswith(
        "(2 joints)")
