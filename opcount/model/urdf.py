"""Chains from URDF files (parsed with yourdfpy, meshes never touched).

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

The file is untrusted input: `opcount.model.urdftree` parses it safely and checks its structure
(one tree, unique names, known links, well-formed finite numbers) and size against
`opcount.model.limits` before yourdfpy's element parser or any of the code below sees it.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import types
from pathlib import Path

import numpy as np

from ..arguments import flag, text
from ..errors import InvalidInputError, shown
from .chain import STANDARD_GRAVITY_VECTOR, Chain, Joint
from .limits import MAX_CHAIN_JOINTS, file_named, floating_point_refused, named
from .urdftree import check_urdf_tree, read_urdf_tree

__all__ = ["chain_from_urdf"]

_MOVING = {"revolute": "R", "continuous": "R", "prismatic": "P"}


def _yourdfpy():
    """yourdfpy, imported without running trimesh's package import (1.5 s of a 7-DOF analysis).

    yourdfpy's element parser needs only ``trimesh.transformations`` (plain numpy); the rest of
    trimesh serves meshes and scenes, which opcount never builds. So while yourdfpy is imported,
    ``trimesh`` is a bare package over the real files whose capitalised names (used in yourdfpy's
    annotations) are placeholders; afterwards every ``trimesh`` entry is taken out of
    ``sys.modules`` again, so a later ``import trimesh`` anywhere gets the real package.
    """
    if "yourdfpy" in sys.modules or "trimesh" in sys.modules:
        import yourdfpy

        return yourdfpy
    spec = importlib.util.find_spec("trimesh")
    if spec is None or not spec.submodule_search_locations:
        import yourdfpy

        return yourdfpy
    bare = types.ModuleType("trimesh")
    bare.__path__ = list(spec.submodule_search_locations)

    def placeholder(name: str):
        if name[:1].isupper():
            return type(name, (), {})
        raise AttributeError(f"module 'trimesh' (bare, for yourdfpy) has no attribute {name!r}")

    bare.__getattr__ = placeholder
    sys.modules["trimesh"] = bare
    try:
        bare.transformations = importlib.import_module("trimesh.transformations")
        import yourdfpy
    finally:
        for name in [m for m in sys.modules if m == "trimesh" or m.startswith("trimesh.")]:
            del sys.modules[name]
    return yourdfpy


def _read_robot(path: Path):
    """The yourdfpy robot of the URDF file `path` and its checked tree (`opcount.model.urdftree`)."""
    root = read_urdf_tree(path)
    tree = check_urdf_tree(path, root)
    file = file_named("URDF file", path)
    yourdfpy = _yourdfpy()
    try:
        # The element parser alone: building a yourdfpy.URDF would resolve mesh files.
        return yourdfpy.URDF._parse_robot(xml_element=root), tree
    except Exception as exc:  # noqa: BLE001 - any parse failure of a user file is one line
        raise InvalidInputError(f"{file}: cannot parse: {type(exc).__name__}: {exc}") from None


def _origin(matrix) -> tuple[np.ndarray, np.ndarray]:
    if matrix is None:
        return np.eye(3), np.zeros(3)
    m = np.asarray(matrix, dtype=float)
    return m[:3, :3], m[:3, 3]


def _body(link, notes: list[str]) -> np.ndarray:
    """The link's 10 parameters (m, h, I_o as a 3x3 in slots) in its own frame, as (m, h[3], Io[9])."""
    inertial = link.inertial
    if inertial is None:
        notes.append(f"link {named(link.name)} has no <inertial>: taken as massless")
        return np.zeros(13)
    # urdftree checked that <mass> and all of <inertia> are there, finite, mass >= 0.
    r, c = _origin(inertial.origin)
    return _pack(float(inertial.mass), c, r @ np.asarray(inertial.inertia, dtype=float) @ r.T)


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
        Gravitational acceleration in the root link's (the world's) frame; the chain gets it in
        its base link's frame, with the joints between the root and the base at 0.
    off_chain : {"lock", "drop"}
        What becomes of links beyond a movable joint that is not on the chain: locked at
        q = 0 and carried by the chain link they hang from (their mass is there), or left out.

    Returns
    -------
    Chain
        One `Joint` per movable joint on the chain, named as in the file; `Chain.notes`
        says what was merged, dropped or assumed.

    Raises
    ------
    InvalidInputError
        One line naming the file and the element: a file that is missing, not XML, beyond a
        limit of `opcount.model.limits` (size, nesting, joints, name length, magnitudes) or not
        one well-formed tree (`opcount.model.urdftree`); a base or tip that is not in it; a chain
        with a floating, planar or mimic joint, or more than `MAX_CHAIN_JOINTS` movable joints.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidInputError(f"URDF file: no file name given (path={path!r})")
    if off_chain not in ("lock", "drop"):
        raise InvalidInputError(f"off_chain must be 'lock' or 'drop', got {shown(off_chain)}")
    base, tip = text("base", base, optional=True), text("tip", tip, optional=True)
    friction = flag("friction", friction)
    path = Path(path)
    file = file_named("URDF file", path)
    robot, tree = _read_robot(path)
    # The tree is checked (one root, one parent per link, no cycle): every walk below ends.
    links = {link.name: link for link in robot.links}
    children: dict[str, list] = {name: [] for name in links}
    parent_joint: dict[str, object] = {}
    for j in robot.joints:
        parent_joint[j.child] = j
        children[j.parent].append(j)
    names = sorted(links)
    if base is None:
        base = tree.root
    elif base not in links:
        raise InvalidInputError(f"{file}: unknown base link {shown(base)}; links are {_few(names)}")
    if tip is None:
        leaves, stack = [], [base]
        while stack:
            name = stack.pop()
            kids = [j.child for j in children[name]]
            if not kids and name != base:
                leaves.append(name)
            stack.extend(kids)
        if len(leaves) != 1:
            raise InvalidInputError(f"{file}: several leaf links {_few(sorted(leaves))}; pass tip=")
        tip = leaves[0]
    elif tip not in links:
        raise InvalidInputError(f"{file}: unknown tip link {shown(tip)}; links are {_few(names)}")

    path_joints = []
    link = tip
    while link != base:
        if link not in parent_joint:
            raise InvalidInputError(f"{file}: link {named(tip)} is not below base {named(base)}")
        j = parent_joint[link]
        path_joints.append(j)
        link = j.parent
    path_joints.reverse()
    moving = sum(j.type in _MOVING for j in path_joints)
    if moving > MAX_CHAIN_JOINTS:
        raise InvalidInputError(f"{file}: {moving} movable joints from {named(base)} to "
                                f"{named(tip)} (at most {MAX_CHAIN_JOINTS})")
    for j in path_joints:
        if j.type not in _MOVING and j.type != "fixed":
            raise InvalidInputError(f"{file}: joint {named(j.name)} is {j.type}; only revolute, "
                                    "continuous, prismatic and fixed joints can form a serial chain")
        if j.mimic is not None:
            raise InvalidInputError(
                f"{file}: joint {named(j.name)} mimics {named(str(j.mimic.joint))}; mimic joints are not "
                "supported"
            )

    on_chain = {base} | {j.child for j in path_joints}
    notes: list[str] = []

    def rigid_body(name: str, carrier: str | None = None) -> np.ndarray:
        """Link `name` plus everything fixed or locked to it off the chain, in its frame;
        `carrier`: the chain link all of it rides on (`name` itself when on the chain).

        A walk, not a recursion (a sub-tree may be as deep as the file has joints): links in
        depth-first order, each noted as it is reached (base to tip), then bodies summed from
        the leaves up, each link's children in file order."""
        carrier = carrier or name
        own, kept, order = {}, {}, []
        stack = [(None, name)]
        while stack:
            j, link = stack.pop()
            if j is not None and j.type != "fixed":
                if off_chain == "drop":
                    notes.append(f"joint {named(j.name)} ({j.type}) is off the chain: link {named(link)} "
                                 "and beyond dropped")
                    continue
                notes.append(f"joint {named(j.name)} ({j.type}) is off the chain: locked at 0, link {named(link)} "
                             f"and beyond carried by link {named(carrier)}")
            order.append(link)
            own[link] = _body(links[link], notes) if link != base else np.zeros(13)
            off = [k for k in children[link] if k.child not in on_chain]
            kept[link] = [k for k in off if k.type == "fixed" or off_chain == "lock"]
            stack.extend((k, k.child) for k in reversed(off))
        body: dict[str, np.ndarray] = {}
        for link in reversed(order):
            total = own[link]
            for k in kept[link]:
                # A locked joint at q = 0 is its <origin> alone, as a fixed joint is.
                r, p = _origin(k.origin)
                total = total + _moved(body[k.child], r, p)
            body[link] = total
        return body[name]

    with floating_point_refused(file):
        joints = _assemble(file, path_joints, rigid_body, notes, friction, base, tip)
        name = getattr(robot, "name", None) or path.stem
        try:
            return Chain(tuple(joints), gravity=_gravity_at(base, parent_joint, gravity), name=str(name),
                         notes=tuple(notes))
        except InvalidInputError as exc:
            raise InvalidInputError(f"{file}: {exc}") from None


def _assemble(file: str, path_joints: list, rigid_body, notes: list[str], friction: bool, base: str,
              tip: str) -> list[Joint]:
    """The chain's joints: fixed joints merged into the next movable one, bodies from `rigid_body`."""
    joints: list[Joint] = []
    acc_r, acc_p = np.eye(3), np.zeros(3)  # current link frame in the last moving frame
    spec = None  # the joint being assembled: its placement, kind, axis, friction and body
    for j in path_joints:
        r, p = _origin(j.origin)
        acc_r, acc_p = acc_r @ r, acc_r @ p + acc_p
        if j.type == "fixed":
            if spec is not None:
                spec["body"] = spec["body"] + _moved(rigid_body(j.child), acc_r, acc_p)
            notes.append(f"fixed joint {named(j.name)} merged")
            continue
        if spec is not None:
            joints.append(_make_joint(file, spec))
        damping = coulomb = 0.0
        if friction and j.dynamics is not None:
            damping = float(j.dynamics.damping or 0.0)
            coulomb = float(j.dynamics.friction or 0.0)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        spec = dict(name=j.name, kind=_MOVING[j.type], axis=axis, rotation=acc_r, translation=acc_p,
                    viscous=damping, coulomb=coulomb, body=rigid_body(j.child))
        acc_r, acc_p = np.eye(3), np.zeros(3)
    if spec is None:
        raise InvalidInputError(f"{file}: no movable joint between {named(base)} and {named(tip)}")
    joints.append(_make_joint(file, spec))
    return joints


def _gravity_at(base: str, parent_joint: dict, gravity) -> tuple[float, ...]:
    """`gravity`, given in the root link's (the world's) frame, in the frame of `base` with every
    joint between the root and the base at 0 (a base inside the robot may be rotated)."""
    rotation = np.eye(3)
    link = base
    while link in parent_joint:
        rotation = _origin(parent_joint[link].origin)[0] @ rotation
        link = parent_joint[link].parent
    g = np.asarray(gravity, dtype=float)
    if np.array_equal(rotation, np.eye(3)):
        return tuple(g.tolist())  # the root itself, or an unrotated base: as given, bit for bit
    return tuple((rotation.T @ g).tolist())


def _make_joint(file: str, spec: dict) -> Joint:
    m, c, i_c = _unpack(spec["body"])
    try:
        return Joint(spec["name"], spec["kind"], axis=spec["axis"], rotation=spec["rotation"],
                     translation=spec["translation"], mass=m, com=c, inertia=i_c,
                     viscous=spec["viscous"], coulomb=spec["coulomb"])
    except InvalidInputError as exc:
        raise InvalidInputError(f"{file}: {exc}") from None


def _few(names: list[str], most: int = 12) -> str:
    """A list of link names for a message: the first `most`, then how many more."""
    return str(names) if len(names) <= most else f"{names[:most]} and {len(names) - most} more"
