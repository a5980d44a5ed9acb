"""opcount.model.urdfxml: the URDF elements opcount reads, checked against urdfdom (through Pinocchio)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from opcount.errors import InvalidInputError
from opcount.model.urdfxml import origin_matrix, robot_from_xml

pin = pytest.importorskip("pinocchio")

angle = st.floats(-math.pi, math.pi, allow_nan=False)
length = st.floats(-2.0, 2.0, allow_nan=False)


def xml(body: str, name: str = "t"):
    return etree.fromstring(f'<robot name="{name}">{body}</robot>')


def one_joint(origin: str, extra: str = "") -> str:
    return ('<link name="a"/><link name="b"><inertial><mass value="1"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
            f'<joint name="j" type="revolute"><parent link="a"/><child link="b"/>{origin}<axis xyz="0 0 1"/>'
            f'<limit effort="1" velocity="1" lower="-1" upper="1"/>{extra}</joint>')


@settings(max_examples=40, deadline=None)
@given(st.tuples(length, length, length), st.tuples(angle, angle, angle))
def test_origin_is_the_placement_urdfdom_reads(xyz, rpy):
    text = one_joint(f'<origin xyz="{" ".join(map(repr, xyz))}" rpy="{" ".join(map(repr, rpy))}"/>')
    placement = pin.buildModelFromXML(f'<robot name="t">{text}</robot>').jointPlacements[1]
    m = robot_from_xml(xml(text)).joints[0].origin
    np.testing.assert_allclose(m[:3, :3], placement.rotation, rtol=0, atol=1e-14)
    np.testing.assert_allclose(m[:3, 3], placement.translation, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(m[3], [0, 0, 0, 1])
    np.testing.assert_allclose(origin_matrix(xyz, rpy), m, rtol=0, atol=0)


def test_fields_and_defaults():
    robot = robot_from_xml(xml(
        '<link name="a"/>'
        '<link name="b"><inertial><origin xyz="1 2 3"/><mass value="2.5"/>'
        '<inertia ixx="0.3" ixy="0.01" ixz="0.02" iyy="0.4" iyz="0.03" izz="0.5"/></inertial></link>'
        '<link name="c"><inertial><mass/></inertial></link>'
        '<joint name="j" type="prismatic"><parent link="a"/><child link="b"/>'
        '<limit effort="3" lower="-1" upper="2"/><dynamics damping="0.5"/><mimic joint="k"/></joint>'
        '<joint name="k" type="fixed"><parent link="b"/><child link="c"/><origin rpy="0 0 1.5"/>'
        '<axis xyz="0 1 0"/><dynamics friction="0.25" damping="0"/></joint>'
        '<material name="m"><color rgba="not numbers"/></material>', name="r"))
    assert robot.name == "r" and [link.name for link in robot.links] == ["a", "b", "c"]
    a, b, c = robot.links
    assert a.inertial is None
    np.testing.assert_array_equal(b.inertial.origin, [[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    assert b.inertial.mass == 2.5
    np.testing.assert_array_equal(b.inertial.inertia, [[0.3, 0.01, 0.02], [0.01, 0.4, 0.03], [0.02, 0.03, 0.5]])
    assert c.inertial.mass == 0.0 and c.inertial.inertia is None and c.inertial.origin is None
    j, k = robot.joints
    assert (j.name, j.type, j.parent, j.child) == ("j", "prismatic", "a", "b")
    assert j.origin is None and j.axis.tolist() == [1.0, 0.0, 0.0]
    assert (j.limit.effort, j.limit.velocity, j.limit.lower, j.limit.upper) == (3.0, None, -1.0, 2.0)
    assert (j.dynamics.damping, j.dynamics.friction) == (0.5, None)
    assert (j.mimic.joint, j.mimic.multiplier, j.mimic.offset) == ("k", 1.0, 0.0)
    assert k.limit is None and k.mimic is None and k.axis.tolist() == [0.0, 1.0, 0.0]
    assert (k.dynamics.damping, k.dynamics.friction) == (0.0, 0.25)
    np.testing.assert_allclose(k.origin[:3, :3], [[math.cos(1.5), -math.sin(1.5), 0],
                                                  [math.sin(1.5), math.cos(1.5), 0], [0, 0, 1]], atol=1e-16)


@pytest.mark.parametrize(
    "body, words",
    [
        ('<link/>', "a <link> on line 1 has no name"),
        ('<link name="a"/><joint type="fixed"/>', "a <joint> on line 1 has no name"),
        ('<link name="a"/><joint name="j" type="fixed"><child link="a"/></joint>', "joint 'j': no <parent link=...>"),
        (one_joint('<origin xyz="1 0"/>'), "joint 'j': <origin xyz> (line 1) must be 3 numbers, got '1 0'"),
        (one_joint('<origin rpy="0 0 x"/>'), "joint 'j': <origin rpy> (line 1) is not made of numbers: '0 0 x'"),
        (one_joint("", '<dynamics damping="1 2"/>'), "<dynamics damping> (line 1) must be one number"),
        ('<link name="b"><inertial><mass value="heavy"/></inertial></link>',
         "link 'b': <mass value> (line 1) is not made of numbers: 'heavy'"),
    ],
)
def test_malformed_elements_are_one_line(body, words):
    with pytest.raises(InvalidInputError) as exc:
        robot_from_xml(xml(body))
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_root_must_be_a_named_robot():
    with pytest.raises(InvalidInputError, match="root element is <'model'>"):
        robot_from_xml(etree.fromstring("<model/>"))
    with pytest.raises(InvalidInputError, match="<robot> has no name"):
        robot_from_xml(etree.fromstring("<robot/>"))
