"""The parts of a URDF ``<robot>`` element that opcount reads, as plain data.

`robot_from_xml` turns a parsed ``<robot>`` element (lxml) into a `Robot`: its links with their
``<inertial>``, and its joints with type, parent, child, ``<origin>``, ``<axis>``, ``<limit>``,
``<dynamics>`` and ``<mimic>``. Visuals, collisions, materials and transmissions are not read, so
no mesh library is needed (yourdfpy, used before, required trimesh and its mesh stack).

Defaults are the ones yourdfpy applied, so chains read as before: an absent ``<origin>`` is
None (the identity), absent ``xyz``/``rpy`` are zeros, an absent ``<axis>`` is (1, 0, 0), an
absent ``<mass value>`` 0, an absent ``<inertia>`` entry 1 on the diagonal and 0 off it, an
absent mimic multiplier 1 and offset 0. ``rpy`` is the URDF's fixed-axis roll, pitch, yaw:
R = Rz(yaw) Ry(pitch) Rx(roll).

Numbers are read with `float`; a vector with the wrong count or a word that is not a number
is one `InvalidInputError` line naming the element and its line (without the file: the caller
knows it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError, shown

__all__ = ["Dynamics", "Inertial", "Limit", "Link", "Mimic", "Joint", "Robot", "robot_from_xml",
           "origin_matrix"]


@dataclass(frozen=True, eq=False)
class Inertial:
    """A link's ``<inertial>``: `origin` a 4x4 placement of the centre of mass frame (or None),
    `mass` in kg (None without ``<mass>``), `inertia` the 3x3 tensor about the centre of mass in
    that frame (None without ``<inertia>``)."""

    origin: np.ndarray | None
    mass: float | None
    inertia: np.ndarray | None


@dataclass(frozen=True)
class Link:
    name: str
    inertial: Inertial | None


@dataclass(frozen=True)
class Limit:
    effort: float | None
    velocity: float | None
    lower: float | None
    upper: float | None


@dataclass(frozen=True)
class Dynamics:
    """``<dynamics damping friction>``: viscous and Coulomb friction, None where absent."""

    damping: float | None
    friction: float | None


@dataclass(frozen=True)
class Mimic:
    joint: str | None
    multiplier: float
    offset: float


@dataclass(frozen=True, eq=False)
class Joint:
    """A ``<joint>``: `origin` the 4x4 placement of the child frame in the parent's (or None),
    `axis` three numbers in the joint frame."""

    name: str
    type: str | None
    parent: str
    child: str
    origin: np.ndarray | None
    axis: np.ndarray
    limit: Limit | None
    dynamics: Dynamics | None
    mimic: Mimic | None


@dataclass(frozen=True)
class Robot:
    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]


def robot_from_xml(root) -> Robot:
    """The `Robot` of a ``<robot>`` lxml element (module docstring for what is read and the defaults)."""
    if root.tag != "robot":
        raise InvalidInputError(f"root element is <{shown(root.tag)}>, not <robot>")
    name = root.get("name")
    if name is None:
        raise InvalidInputError("<robot> has no name")
    links = tuple(_link(element) for element in root.iterchildren("link"))
    joints = tuple(_joint(element) for element in root.iterchildren("joint"))
    return Robot(name, links, joints)


def origin_matrix(xyz, rpy) -> np.ndarray:
    """The 4x4 placement of translation `xyz` and fixed-axis roll, pitch, yaw `rpy`."""
    (cr, sr), (cp, sp), (cy, sy) = ((math.cos(a), math.sin(a)) for a in rpy)
    m = np.eye(4)
    m[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    m[:3, 3] = xyz
    return m


def _named(element, what: str) -> str:
    name = element.get("name")
    if name is None:
        raise InvalidInputError(f"a <{what}> on line {element.sourceline} has no name")
    return name


def _numbers(element, key: str, count: int, default: str | None):
    """The `count` floats of attribute `key` of `element` (from `default` when absent; None if that is None)."""
    text = element.get(key, default)
    if text is None:
        return None
    parts = text.split()
    where = f"<{element.tag} {key}> (line {element.sourceline})"
    if len(parts) != count:
        wanted = "one number" if count == 1 else f"{count} numbers"
        raise InvalidInputError(f"{where} must be {wanted}, got {shown(text)}")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise InvalidInputError(f"{where} is not made of numbers: {shown(text)}") from None
    return values if count > 1 else values[0]


def _origin(element) -> np.ndarray | None:
    if element is None:
        return None
    return origin_matrix(_numbers(element, "xyz", 3, "0 0 0"), _numbers(element, "rpy", 3, "0 0 0"))


def _link(element) -> Link:
    name = _named(element, "link")
    inertial = element.find("inertial")
    if inertial is None:
        return Link(name, None)
    where = f"link {shown(name)}"
    try:
        mass = inertial.find("mass")
        inertia = inertial.find("inertia")
        if inertia is not None:
            xx, xy, xz, yy, yz, zz = (_numbers(inertia, key, 1, default) for key, default in (
                ("ixx", "1"), ("ixy", "0"), ("ixz", "0"), ("iyy", "1"), ("iyz", "0"), ("izz", "1")))
            inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        return Link(name, Inertial(origin=_origin(inertial.find("origin")),
                                   mass=None if mass is None else _numbers(mass, "value", 1, "0"),
                                   inertia=inertia))
    except InvalidInputError as exc:
        raise InvalidInputError(f"{where}: {exc}") from None


def _joint(element) -> Joint:
    name = _named(element, "joint")
    try:
        ends = []
        for end in ("parent", "child"):
            tag = element.find(end)
            if tag is None or tag.get("link") is None:
                raise InvalidInputError(f"no <{end} link=...>")
            ends.append(tag.get("link"))
        axis = element.find("axis")
        limit = element.find("limit")
        dynamics = element.find("dynamics")
        mimic = element.find("mimic")
        return Joint(
            name=name, type=element.get("type"), parent=ends[0], child=ends[1],
            origin=_origin(element.find("origin")),
            axis=np.array([1.0, 0.0, 0.0] if axis is None else _numbers(axis, "xyz", 3, "1 0 0")),
            limit=None if limit is None else Limit(*(_numbers(limit, key, 1, None)
                                                     for key in ("effort", "velocity", "lower", "upper"))),
            dynamics=None if dynamics is None else Dynamics(_numbers(dynamics, "damping", 1, None),
                                                            _numbers(dynamics, "friction", 1, None)),
            mimic=None if mimic is None else Mimic(mimic.get("joint"), _numbers(mimic, "multiplier", 1, "1"),
                                                   _numbers(mimic, "offset", 1, "0")),
        )
    except InvalidInputError as exc:
        raise InvalidInputError(f"joint {shown(name)}: {exc}") from None
