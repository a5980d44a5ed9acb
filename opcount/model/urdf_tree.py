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
from .chain import STANDARD_GRAVITY_VECTOR, Chain
from .limits import MAX_CHAIN_JOINTS, file_named, floating_point_refused, named
from .urdf import _MOVING, _body, _gravity_at, _make_joint, _moved, _origin, _read_robot

__all__ = ["tree_from_urdf", "robot_from_urdf"]


def _tree(path, base, tips, *, friction=True, gravity=STANDARD_GRAVITY_VECTOR, off_tree="lock"):
    """The tree (see `tree_from_urdf`, same arguments) and the child link of its last joint."""
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidInputError(f"URDF file: no file name given ({path!r})")
    if off_tree not in ("lock", "drop"):
        raise InvalidInputError(f"off_tree must be 'lock' or 'drop', got {shown(off_tree)}")
    path = Path(path)
    file = file_named("URDF file", path)
    robot, checked = _read_robot(path)  # one tree, unique names, known links, finite numbers
    links = {link.name: link for link in robot.links}
    children: dict[str, list] = {name: [] for name in links}
    parent_joint: dict[str, object] = {}
    for j in robot.joints:
        parent_joint[j.child] = j
        children[j.parent].append(j)
    if base is None:
        base = checked.root
    elif base not in links:
        raise InvalidInputError(f"{file}: unknown base link {shown(base)}")

    wanted: set[str] | None = None
    if tips is not None:
        tips = [tips] if isinstance(tips, str) else list(tips)
        wanted = set()
        for tip in tips:
            if tip not in links:
                raise InvalidInputError(f"{file}: unknown tip link {shown(tip)}")
            link = tip
            while link != base:
                if link not in parent_joint:
                    raise InvalidInputError(f"{file}: link {named(tip)} is not below base {named(base)}")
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
                raise InvalidInputError(f"{file}: joint {named(j.name)} is {j.type}; only revolute, "
                                        "continuous, prismatic and fixed joints can form a tree")
            if kept:
                if j.mimic is not None:
                    raise InvalidInputError(f"{file}: joint {named(j.name)} mimics {named(str(j.mimic.joint))}; "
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
                notes.append(f"fixed joint {named(j.name)} merged" if j.type == "fixed" else
                             f"joint {named(j.name)} ({j.type}) is not kept: locked at 0, link {named(j.child)} "
                             "and beyond merged")
                pending.append((j.child, carrier, r_j, p_j, None))
            else:
                notes.append(f"joint {named(j.name)} ({j.type}) is not kept: link {named(j.child)} and beyond dropped")
        stack.extend(reversed(pending))  # siblings in file order
    if not specs:
        raise InvalidInputError(f"{file}: no movable joint below {named(base)}")
    if len(specs) > MAX_CHAIN_JOINTS:
        raise InvalidInputError(f"{file}: {len(specs)} movable joints below {named(base)} (at most {MAX_CHAIN_JOINTS})")
    name = getattr(robot, "name", None) or path.stem
    with floating_point_refused(file):
        # Depth-first order numbers the joints so that every parent comes first.
        joints = [_make_joint(file, {**spec, "body": bodies[k]}) for k, spec in enumerate(specs, start=1)]
        try:
            tree = Chain(tuple(joints), gravity=_gravity_at(base, parent_joint, gravity), name=str(name),
                         notes=tuple(notes), parents=tuple(parents))
        except InvalidInputError as exc:
            raise InvalidInputError(f"{file}: {exc}") from None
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
