"""Reading a URDF file as untrusted XML and checking its structure before anything uses it.

`read_urdf_tree` parses the file with lxml safely (size bounded, no DTD or entities, no
network, libxml2's depth and amplification guards on) and `check_urdf_tree` then checks what
urdfdom (Pinocchio's parser) would refuse and what opcount relies on, each with one line naming
the file and the element:

* a ``<robot>`` with a name; links and joints with names, unique, at most `MAX_NAME_LENGTH`
  characters; at most `MAX_URDF_JOINTS` joints, elements nested at most `MAX_XML_DEPTH` deep;
* every joint of a known type with exactly one ``<parent link>`` and one ``<child link>`` that
  name links of the file; at most one of each of its other elements (a second ``<origin>``
  would silently lose);
* the links form one tree: one root, one parent joint per link, no cycle;
* every number that opcount reads (``<origin xyz rpy>``, ``<axis xyz>``, ``<mass value>``,
  ``<inertia ixx ...>``, ``<dynamics damping friction>``) is a plain decimal number, finite and at
  most `MAX_MAGNITUDE` in magnitude; vectors have exactly three; a moving joint's axis is not zero.

After these checks the element parser (yourdfpy) and the chain assembly can neither loop nor
overflow.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from ..errors import InvalidInputError, shown
from .limits import (
    MAX_URDF_BYTES,
    MAX_URDF_JOINTS,
    MAX_XML_DEPTH,
    check_magnitude,
    check_name,
    file_named,
    named,
)

__all__ = ["JOINT_TYPES", "UrdfTree", "read_urdf_tree", "check_urdf_tree"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_AXIS_TYPES = ("revolute", "continuous", "prismatic", "planar")  # urdfdom reads <axis> only for these
# A plain decimal number as URDF writes them; float() would also take 'nan', 'inf', '1_000'.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_SINGLE_IN_JOINT = ("parent", "child", "origin", "axis", "limit", "dynamics", "mimic", "calibration",
                    "safety_controller")
_SINGLE_IN_INERTIAL = ("origin", "mass", "inertia")
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class UrdfTree:
    """The checked kinematic tree of a URDF file: its root link and each link's parent link."""

    root: str
    parent: dict[str, str]


def read_urdf_tree(path: Path) -> etree._Element:
    """The ``<robot>`` element of the URDF file `path`, parsed safely; one line if it cannot be."""
    file = file_named("URDF file", path)
    if not path.exists():
        raise InvalidInputError(f"{file} not found")
    if not path.is_file():  # a FIFO would block, a device never end
        raise InvalidInputError(f"{file} is not a regular file")
    try:
        with path.open("rb") as stream:
            raw = stream.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise InvalidInputError(f"cannot read {file}: {exc.strerror}") from None
    if len(raw) > MAX_URDF_BYTES:
        raise InvalidInputError(f"{file} is larger than {MAX_URDF_BYTES} bytes")
    # Strict parse (yourdfpy's own loader silently recovers broken XML); no entities, no network.
    parser = etree.XMLParser(remove_comments=True, resolve_entities=False, no_network=True, huge_tree=False,
                             load_dtd=False)
    try:
        root = etree.fromstring(raw, parser=parser)
    except etree.XMLSyntaxError as exc:
        raise InvalidInputError(f"{file} is not well-formed XML: {exc}") from None
    if root.getroottree().docinfo.internalDTD is not None:
        raise InvalidInputError(f"{file}: a <!DOCTYPE> with declarations is not accepted in a URDF")
    if root.tag != "robot":
        raise InvalidInputError(f"{file}: root element is <{shown(root.tag)}>, not <robot>")
    _check_depth(file, root)
    return root


def _check_depth(file: str, root: etree._Element) -> None:
    stack = [(root, 1)]
    while stack:
        element, depth = stack.pop()
        if depth > MAX_XML_DEPTH:
            raise InvalidInputError(f"{file}: elements nested more than {MAX_XML_DEPTH} deep "
                                    f"(line {element.sourceline})")
        stack.extend((child, depth + 1) for child in element)


def check_urdf_tree(path: Path, robot: etree._Element) -> UrdfTree:
    """Check the structure and numbers of the ``<robot>`` element (module docstring); its tree."""
    file = file_named("URDF file", path)
    check_name(f"{file}: <robot name>", robot.get("name"))
    link_elements, joint_elements = robot.findall("link"), robot.findall("joint")
    if len(joint_elements) > MAX_URDF_JOINTS or len(link_elements) > MAX_URDF_JOINTS + 1:
        raise InvalidInputError(f"{file}: {len(link_elements)} links and {len(joint_elements)} joints "
                                f"(at most {MAX_URDF_JOINTS} joints)")
    links = _unique_names(file, "link", link_elements)
    joints = _unique_names(file, "joint", joint_elements)
    if not links:
        raise InvalidInputError(f"{file}: no links")
    for name, element in links.items():
        _check_link(f"{file}: link {named(name)}", element)

    parent: dict[str, str] = {}
    parent_joint: dict[str, str] = {}
    for name, element in joints.items():
        where = f"{file}: joint {named(name)}"
        kind = element.get("type")
        if kind not in JOINT_TYPES:
            raise InvalidInputError(f"{where}: type must be one of {', '.join(JOINT_TYPES)}, got {shown(kind)}")
        _check_single(where, element, _SINGLE_IN_JOINT)
        ends = []
        for end in ("parent", "child"):
            tag = element.find(end)
            if tag is None or tag.get("link") is None:
                raise InvalidInputError(f"{where}: no <{end} link=...>")
            if tag.get("link") not in links:
                raise InvalidInputError(f"{where}: <{end}> names unknown link {named(tag.get('link'))}")
            ends.append(tag.get("link"))
        above, below = ends
        if above == below:
            raise InvalidInputError(f"{where}: link {named(above)} is its own parent")
        if below in parent_joint:
            raise InvalidInputError(f"{file}: link {named(below)} has two parent joints, "
                                    f"{named(parent_joint[below])} and {named(name)}")
        parent[below], parent_joint[below] = above, name
        _check_vector_attributes(where, element.find("origin"), ("xyz", "rpy"))
        axis = element.find("axis")
        if kind in _AXIS_TYPES and axis is not None:
            values = _check_vector_attributes(where, axis, ("xyz",)).get("xyz")
            if values is not None and not any(values):
                raise InvalidInputError(f"{where}: <axis xyz> is the zero vector")
        dynamics = element.find("dynamics")
        if dynamics is not None:
            for key in ("damping", "friction"):
                _numbers(where, dynamics, key, 1)
        for tag, keys in (("limit", ("effort", "velocity", "lower", "upper")),
                          ("mimic", ("multiplier", "offset")), ("calibration", ("rising", "falling")),
                          ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position",
                                                 "k_velocity"))):
            found = element.find(tag)
            for key in keys if found is not None else ():
                # Not used by opcount, but parsed (by yourdfpy): a number, as urdfdom reads it.
                _numbers(where, found, key, 1, bounded=False)

    roots = [name for name in links if name not in parent]
    if len(roots) > 1:
        raise InvalidInputError(f"{file}: {len(roots)} root links {_listed(roots)}: a URDF is one tree")
    reached = _below(roots, parent)
    if len(reached) < len(links):
        cycle = _cycle(next(name for name in links if name not in reached), parent)
        joints_on = [parent_joint[name] for name in cycle]
        raise InvalidInputError(f"{file}: joints {_listed(joints_on)} form a cycle through links {_listed(cycle)}"
                                + ("" if roots else " (no root link)"))
    return UrdfTree(roots[0], parent)


def _unique_names(file: str, kind: str, elements: list) -> dict[str, etree._Element]:
    seen: dict[str, etree._Element] = {}
    for element in elements:
        name = check_name(f"{file}: <{kind}> on line {element.sourceline}", element.get("name"))
        if name in seen:
            raise InvalidInputError(f"{file}: two {kind}s named {named(name)} "
                                    f"(lines {seen[name].sourceline} and {element.sourceline})")
        seen[name] = element
    return seen


def _check_single(where: str, element: etree._Element, tags: Iterable[str]) -> None:
    for tag in tags:
        found = element.findall(tag)
        if len(found) > 1:
            raise InvalidInputError(f"{where}: {len(found)} <{tag}> elements (lines "
                                    f"{', '.join(str(e.sourceline) for e in found)}); at most one")


def _check_link(where: str, link: etree._Element) -> None:
    _check_single(where, link, ("inertial",))
    inertial = link.find("inertial")
    if inertial is None:
        return
    _check_single(f"{where}: <inertial>", inertial, _SINGLE_IN_INERTIAL)
    _check_vector_attributes(f"{where}: <inertial>", inertial.find("origin"), ("xyz", "rpy"))
    mass = inertial.find("mass")
    if mass is None or mass.get("value") is None:
        raise InvalidInputError(f"{where}: <inertial> has no <mass value=...>")
    (m,) = _numbers(where, mass, "value", 1)
    if m < 0:
        raise InvalidInputError(f"{where}: <mass value> must be >= 0, got {m!r}")
    inertia = inertial.find("inertia")
    if inertia is None:
        raise InvalidInputError(f"{where}: <inertial> has no <inertia>")
    for key in _INERTIA:
        if inertia.get(key) is None:
            raise InvalidInputError(f"{where}: <inertia> has no {key} (it needs {', '.join(_INERTIA)})")
        _numbers(where, inertia, key, 1)


def _check_vector_attributes(where: str, element, keys: Iterable[str]) -> dict[str, list[float]]:
    if element is None:
        return {}
    return {key: values for key in keys if (values := _numbers(where, element, key, 3)) is not None}


def _numbers(where: str, element: etree._Element, key: str, count: int, bounded: bool = True):
    """The `count` numbers of attribute `key` (None when it is absent), or one line saying what is wrong.

    `bounded`: plain decimals within `MAX_MAGNITUDE` (what opcount computes with); otherwise any
    number float() reads, infinities included (joint limits, which opcount ignores)."""
    text = element.get(key)
    if text is None:
        return None
    what = f"{where}: <{element.tag} {key}> (line {element.sourceline})"
    parts = text.split()
    if len(parts) != count:
        wanted = "one number" if count == 1 else f"{count} numbers"
        raise InvalidInputError(f"{what} must be {wanted}, got {len(parts)}: {shown(text)}")
    values = []
    for part in parts:
        if bounded and not _NUMBER.match(part):
            raise InvalidInputError(f"{what}: {shown(part)} is not a number")
        try:
            x = float(part)
        except ValueError:
            raise InvalidInputError(f"{what}: {shown(part)} is not a number") from None
        values.append(check_magnitude(what, x) if bounded else x)
    return values


def _below(roots: list[str], parent: dict[str, str]) -> set[str]:
    children: dict[str, list[str]] = {}
    for child, above in parent.items():
        children.setdefault(above, []).append(child)
    reached, stack = set(roots), list(roots)
    while stack:
        for child in children.get(stack.pop(), ()):
            if child not in reached:
                reached.add(child)
                stack.append(child)
    return reached


def _cycle(start: str, parent: dict[str, str]) -> list[str]:
    """The links of the cycle that following parents from `start` ends in (each link has one parent)."""
    seen: dict[str, int] = {}
    path = []
    link = start
    while link not in seen:
        seen[link] = len(path)
        path.append(link)
        link = parent[link]
    return path[seen[link]:]


def _listed(names: list[str], most: int = 6) -> str:
    shown_names = ", ".join(named(n) for n in names[:most])
    return shown_names + (f" and {len(names) - most} more" if len(names) > most else "")
