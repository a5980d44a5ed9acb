"""Chains from URDF files (read by `opcount.model.urdfxml`: links, joints, inertials; no meshes).

The chain runs from `base` (default: the root link) to `tip` (default: the only
leaf below the base). Along it:

* revolute and continuous joints become 'R', prismatic 'P' (axis in the joint frame,
  the joint's ``<origin>`` its placement);
* fixed joints are merged: their placement is composed into the next joint's, and
  the child link's inertia joins the moving body (so do links hanging off the chain
  through fixed joints, as Pinocchio does);
* movable joints off the chain (a gripper's fingers, joints beyond `tip`) are locked at
  q = 0 and what they carry is merged the same way, as Pinocchio's ``buildReducedModel``
  locks joints (noted); ``off_chain="drop"`` leaves those links out instead;
* floating and planar joints, and mimic joints, are refused by name;
* ``<dynamics damping friction>`` become viscous and Coulomb friction (``friction=False`` ignores them);
* a link without ``<inertial>`` is massless (noted in `Chain.notes`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from lxml import etree

from ..errors import InvalidInputError, shown
from .chain import STANDARD_GRAVITY_VECTOR, Chain, Joint
from .urdfxml import Robot, robot_from_xml

__all__ = ["chain_from_urdf"]

_MOVING = {"revolute": "R", "continuous": "R", "prismatic": "P"}
_MAX_BYTES = 16 << 20


def _read_robot(path: Path) -> Robot:
    if not path.is_file():
        raise InvalidInputError(f"URDF file not found: {path}")
    if path.stat().st_size > _MAX_BYTES:
        raise InvalidInputError(f"URDF file {path} is larger than {_MAX_BYTES} bytes")
    # Strict parse (yourdfpy's own loader silently recovers broken XML); no entities, no network.
    parser = etree.XMLParser(remove_comments=True, resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.parse(str(path), parser=parser).getroot()
    except etree.XMLSyntaxError as exc:
        raise InvalidInputError(f"URDF file {path} is not well-formed XML: {exc}") from None
    except OSError as exc:
        raise InvalidInputError(f"cannot read URDF file {path}: {exc}") from None
    if root.tag != "robot":
        raise InvalidInputError(f"URDF file {path}: root element is <{root.tag}>, not <robot>")
    try:
        return robot_from_xml(root)
    except InvalidInputError as exc:
        raise InvalidInputError(f"URDF file {path}: {exc}") from None


def _origin(matrix) -> tuple[np.ndarray, np.ndarray]:
    if matrix is None:
        return np.eye(3), np.zeros(3)
    m = np.asarray(matrix, dtype=float)
    return m[:3, :3], m[:3, 3]


def _body(link, notes: list[str]) -> np.ndarray:
    """The link's 10 parameters (m, h, I_o as a 3x3 in slots) in its own frame, as (m, h[3], Io[9])."""
    inertial = link.inertial
    if inertial is None or inertial.mass is None:
        notes.append(f"link {link.name} has no <inertial>: taken as massless")
        return np.zeros(13)
    r, c = _origin(inertial.origin)
    m = float(inertial.mass)
    if not (math.isfinite(m) and m >= 0):
        raise InvalidInputError(f"link {link.name}: mass must be a finite non-negative number, got {inertial.mass!r}")
    i_c = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, dtype=float)
    return _pack(m, c, r @ i_c @ r.T)


def _pack(m: float, c: np.ndarray, i_c: np.ndarray) -> np.ndarray:
    i_o = i_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.concatenate([[m], m * c, i_o.ravel()])


def _moved(body: np.ndarray, r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """`body` (given in frame B) expressed in frame A, where B sits at (r, p) in A."""
    m, h, i_o = body[0], body[1:4], body[4:].reshape(3, 3)
    if m == 0:
        return np.concatenate([[0.0], np.zeros(3), (r @ i_o @ r.T).ravel()])
    c = h / m
    i_c = i_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    return _pack(m, r @ c + p, r @ i_c @ r.T)


def _unpack(body: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    m, h, i_o = float(body[0]), body[1:4], body[4:].reshape(3, 3)
    if m <= 0:
        return 0.0, np.zeros(3), i_o
    c = h / m
    return m, c, i_o - m * (c @ c * np.eye(3) - np.outer(c, c))


def chain_from_urdf(
    path: str | os.PathLike, base: str | None = None, tip: str | None = None, *, friction: bool = True,
    gravity=STANDARD_GRAVITY_VECTOR, off_chain: str = "lock",
) -> Chain:
    """Read the serial chain from `base` to `tip` of a URDF file.

    Parameters
    ----------
    path : path-like
    base, tip : str, optional
        Link names; default the root link and the only leaf below the base.
    friction : bool
        Read ``<dynamics damping friction>`` as viscous and Coulomb friction.
    gravity : 3 floats
    off_chain : {"lock", "drop"}
        What becomes of links beyond a movable joint that is not on the chain: locked at
        q = 0 and carried by the chain link they hang from (their mass is there), or left out.

    Returns
    -------
    Chain
        One `Joint` per movable joint on the chain, named as in the file; `Chain.notes`
        says what was merged, dropped or assumed.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidInputError(f"URDF file: no file name given ({path!r})")
    if off_chain not in ("lock", "drop"):
        raise InvalidInputError(f"off_chain must be 'lock' or 'drop', got {shown(off_chain)}")
    path = Path(path)
    robot = _read_robot(path)
    links = {link.name: link for link in robot.links}
    if not links:
        raise InvalidInputError(f"URDF file {path}: no links")
    children: dict[str, list] = {name: [] for name in links}
    parent_joint: dict[str, object] = {}
    for j in robot.joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise InvalidInputError(f"URDF file {path}: joint {j.name} names unknown link {shown(end)}")
        if j.child in parent_joint:
            raise InvalidInputError(f"URDF file {path}: link {j.child} has two parent joints")
        parent_joint[j.child] = j
        children[j.parent].append(j)
    names = sorted(links)
    roots = [n for n in links if n not in parent_joint]
    if base is None:
        if len(roots) != 1:
            raise InvalidInputError(f"URDF file {path}: {len(roots)} root links {sorted(roots)}; pass base=")
        base = roots[0]
    elif base not in links:
        raise InvalidInputError(f"URDF file {path}: unknown base link {shown(base)}; links are {names}")
    if tip is None:
        leaves, stack = [], [base]
        while stack:
            name = stack.pop()
            kids = [j.child for j in children[name]]
            if not kids and name != base:
                leaves.append(name)
            stack.extend(kids)
        if len(leaves) != 1:
            raise InvalidInputError(f"URDF file {path}: several leaf links {sorted(leaves)}; pass tip=")
        tip = leaves[0]
    elif tip not in links:
        raise InvalidInputError(f"URDF file {path}: unknown tip link {shown(tip)}; links are {names}")

    path_joints = []
    link = tip
    while link != base:
        if link not in parent_joint:
            raise InvalidInputError(f"URDF file {path}: link {tip} is not below base {base}")
        j = parent_joint[link]
        path_joints.append(j)
        link = j.parent
    path_joints.reverse()
    for j in path_joints:
        if j.type not in _MOVING and j.type != "fixed":
            raise InvalidInputError(f"URDF file {path}: joint {j.name} is {j.type}; only revolute, continuous, "
                                    "prismatic and fixed joints can form a serial chain")
        if j.mimic is not None:
            raise InvalidInputError(
                f"URDF file {path}: joint {j.name} mimics {j.mimic.joint}; mimic joints are not supported"
            )

    on_chain = {base} | {j.child for j in path_joints}
    notes: list[str] = []

    def rigid_body(name: str, carrier: str | None = None) -> np.ndarray:
        """Link `name` plus everything fixed or locked to it off the chain, in its frame;
        `carrier`: the chain link all of it rides on (`name` itself when on the chain)."""
        carrier = carrier or name
        body = _body(links[name], notes) if name != base else np.zeros(13)
        for j in children[name]:
            if j.child in on_chain:
                continue
            if j.type == "fixed" or off_chain == "lock":
                if j.type != "fixed":  # noted before what it carries: base to tip
                    notes.append(f"joint {j.name} ({j.type}) is off the chain: locked at 0, link {j.child} "
                                 f"and beyond carried by link {carrier}")
                # A locked joint at q = 0 is its <origin> alone, as a fixed joint is.
                r, p = _origin(j.origin)
                body = body + _moved(rigid_body(j.child, carrier), r, p)
            else:
                notes.append(f"joint {j.name} ({j.type}) is off the chain: link {j.child} and beyond dropped")
        return body

    joints: list[Joint] = []
    acc_r, acc_p = np.eye(3), np.zeros(3)  # current link frame in the last moving frame
    spec = None  # the joint being assembled: its placement, kind, axis, friction and body
    for j in path_joints:
        r, p = _origin(j.origin)
        acc_r, acc_p = acc_r @ r, acc_r @ p + acc_p
        if j.type == "fixed":
            if spec is not None:
                spec["body"] = spec["body"] + _moved(rigid_body(j.child), acc_r, acc_p)
            notes.append(f"fixed joint {j.name} merged")
            continue
        if spec is not None:
            joints.append(_make_joint(spec))
        damping = coulomb = 0.0
        if friction and j.dynamics is not None:
            damping = float(j.dynamics.damping or 0.0)
            coulomb = float(j.dynamics.friction or 0.0)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        spec = dict(name=j.name, kind=_MOVING[j.type], axis=axis, rotation=acc_r, translation=acc_p,
                    viscous=damping, coulomb=coulomb, body=rigid_body(j.child))
        acc_r, acc_p = np.eye(3), np.zeros(3)
    if spec is None:
        raise InvalidInputError(f"URDF file {path}: no movable joint between {base} and {tip}")
    joints.append(_make_joint(spec))
    name = getattr(robot, "name", None) or path.stem
    return Chain(tuple(joints), gravity=tuple(gravity), name=str(name), notes=tuple(notes))


def _make_joint(spec: dict) -> Joint:
    m, c, i_c = _unpack(spec["body"])
    return Joint(spec["name"], spec["kind"], axis=spec["axis"], rotation=spec["rotation"],
                 translation=spec["translation"], mass=m, com=c, inertia=i_c,
                 viscous=spec["viscous"], coulomb=spec["coulomb"])
