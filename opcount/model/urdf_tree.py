"""Kinematic trees from URDF files: every movable joint below a base link, or those on the
paths to chosen tips (a humanoid, a quadruped, a dual arm, an arm with a hand).

The tree is a `Chain` whose ``parents`` are the URDF's: joints in depth-first order from the
base (each after its parent, siblings in file order), fixed joints merged into the moving body
they hang from (as Pinocchio merges them), movable joints beyond the chosen tips locked at q = 0
(``off_tree="lock"``, noted) or left out (``"drop"``). Gravity is the world's, (0, 0, -9.81) in
the root link's frame unless given, expressed in the base link's frame at the pose where every
joint between the root and the base is at 0, so a ``base`` inside the robot (a Baxter arm's
shoulder) sees gravity where the world has it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError, shown
from .chain import STANDARD_GRAVITY_VECTOR, Chain, Joint
from .urdf import _MOVING, _body, _gravity_at, _make_joint, _moved, _origin, _read_robot

__all__ = ["tree_from_urdf", "robot_from_urdf"]


def _tree(path, base, tips, *, friction=True, gravity=STANDARD_GRAVITY_VECTOR, off_tree="lock"):
    """The tree (see `tree_from_urdf`, same arguments) and the child link of its last joint."""
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidInputError(f"URDF file: no file name given ({path!r})")
    if off_tree not in ("lock", "drop"):
        raise InvalidInputError(f"off_tree must be 'lock' or 'drop', got {shown(off_tree)}")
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
    roots = [n for n in links if n not in parent_joint]
    if len(roots) != 1:
        raise InvalidInputError(f"URDF file {path}: {len(roots)} root links {sorted(roots)[:4]}; "
                                "a URDF tree has exactly one" if roots else f"URDF file {path}: no root link "
                                "(the joints form a cycle)")
    if base is None:
        base = roots[0]
    elif base not in links:
        raise InvalidInputError(f"URDF file {path}: unknown base link {shown(base)}")

    wanted: set[str] | None = None
    if tips is not None:
        tips = [tips] if isinstance(tips, str) else list(tips)
        wanted = set()
        for tip in tips:
            if tip not in links:
                raise InvalidInputError(f"URDF file {path}: unknown tip link {shown(tip)}")
            link = tip
            while link != base:
                if link not in parent_joint:
                    raise InvalidInputError(f"URDF file {path}: link {tip} is not below base {base}")
                wanted.add(link)
                link = parent_joint[link].parent

    notes: list[str] = []
    specs: list[dict] = []
    parents: list[int] = []
    bodies = {0: np.zeros(13)}
    # Depth-first, an explicit stack (deep files must not exhaust Python's recursion): (link,
    # index of the moving body carrying it (0: the base), its frame in that body's frame, and the
    # kept joint above it, numbered when popped so that every branch is numbered in one run).
    stack = [(base, 0, np.eye(3), np.zeros(3), None)]
    while stack:
        name, carrier, r_acc, p_acc, spec = stack.pop()
        if spec is not None:
            specs.append(spec)
            parents.append(carrier)
            carrier = len(specs)
            bodies[carrier] = np.zeros(13)
        if name != base:
            bodies[carrier] = bodies[carrier] + _moved(_body(links[name], notes), r_acc, p_acc)
        pending = []
        for j in children[name]:
            r, p = _origin(j.origin)
            r_j, p_j = r_acc @ r, r_acc @ p + p_acc
            kept = j.type in _MOVING and (wanted is None or j.child in wanted)
            if j.type not in _MOVING and j.type != "fixed":
                raise InvalidInputError(f"URDF file {path}: joint {j.name} is {j.type}; only revolute, "
                                        "continuous, prismatic and fixed joints can form a tree")
            if kept:
                if j.mimic is not None:
                    raise InvalidInputError(f"URDF file {path}: joint {j.name} mimics {j.mimic.joint}; "
                                            "mimic joints are not supported")
                damping = coulomb = 0.0
                if friction and j.dynamics is not None:
                    damping = float(j.dynamics.damping or 0.0)
                    coulomb = float(j.dynamics.friction or 0.0)
                axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
                joint = dict(name=j.name, kind=_MOVING[j.type], axis=axis, rotation=r_j, translation=p_j,
                             viscous=damping, coulomb=coulomb, child=j.child)
                pending.append((j.child, carrier, np.eye(3), np.zeros(3), joint))
            elif j.type == "fixed" or off_tree == "lock":
                notes.append(f"fixed joint {j.name} merged" if j.type == "fixed" else
                             f"joint {j.name} ({j.type}) is not kept: locked at 0, link {j.child} and beyond merged")
                pending.append((j.child, carrier, r_j, p_j, None))
            else:
                notes.append(f"joint {j.name} ({j.type}) is not kept: link {j.child} and beyond dropped")
        stack.extend(reversed(pending))  # siblings in file order
    if not specs:
        raise InvalidInputError(f"URDF file {path}: no movable joint below {base}")
    # Depth-first order numbers the joints so that every parent comes first.
    joints: list[Joint] = [_make_joint({**spec, "body": bodies[k]}) for k, spec in enumerate(specs, start=1)]
    name = getattr(robot, "name", None) or path.stem
    tree = Chain(tuple(joints), gravity=_gravity_at(base, parent_joint, gravity), name=str(name), notes=tuple(notes),
                 parents=tuple(parents))
    return tree, specs[-1]["child"]


def tree_from_urdf(
    path: str | os.PathLike, base: str | None = None, tips: Sequence[str] | str | None = None, *,
    friction: bool = True, gravity=STANDARD_GRAVITY_VECTOR, off_tree: str = "lock",
) -> Chain:
    """Read the kinematic tree below `base` (default: the root link) of a URDF file.

    Parameters
    ----------
    path : path-like
    base : str, optional
        The fixed link the tree hangs from.
    tips : str or sequence of str, optional
        Keep only the movable joints on the paths from `base` to these links; default every
        movable joint below `base`.
    friction : bool
        Read ``<dynamics damping friction>`` as viscous and Coulomb friction.
    gravity : 3 floats
        Gravitational acceleration in the root link's (the world's) frame.
    off_tree : {"lock", "drop"}
        What becomes of links beyond a movable joint that is not kept.

    Returns
    -------
    Chain
        One `Joint` per kept movable joint, named as in the file, with its parent in
        ``Chain.parents``; `Chain.notes` says what was merged, locked or assumed.
    """
    return _tree(path, base, tips, friction=friction, gravity=gravity, off_tree=off_tree)[0]


def robot_from_urdf(path: str | os.PathLike, base: str | None = None, tips: Sequence[str] = (), *,
                    friction: bool = True) -> Chain:
    """What ``--urdf FILE [--base L] [--tip L ...]`` names: with one tip the serial chain to it
    (`chain_from_urdf`); otherwise the tree to the tips, or the whole tree below the base. A tree
    that turns out serial (every leaf hangs off the last movable joint by fixed joints, as a
    hand's fingers) is read as the chain to that joint's link, exactly as ``--tip`` would."""
    from .urdf import chain_from_urdf

    tips = tuple(tips)
    if len(tips) == 1:
        return chain_from_urdf(path, base=base, tip=tips[0], friction=friction)
    tree, last = _tree(path, base, tips or None, friction=friction)
    if tree.serial:
        return chain_from_urdf(path, base=base, tip=last, friction=friction)
    return tree
