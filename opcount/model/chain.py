"""Kinematic trees of revolute and prismatic joints: placements, axes and inertias.

A `Chain` is N joints from a fixed base, each with a parent: the previous joint by default
(a serial chain), any earlier joint or the base in a tree (a humanoid, a dual arm, a hand;
`parents`, as Pinocchio's ``Model.parents`` and RBDL's ``lambda``). Joint i sits in the
frame of its parent at a fixed placement (rotation, translation); its motion (a rotation
about `axis` for 'R', a translation along it for 'P') gives frame i, to which link i is
attached::

    base (frame 0) --placement 1--> joint 1 --q1--> frame 1 (link 1)
                   --placement 2--> joint 2 --q2--> frame 2 (link 2) ...      (serial)

    base --> joint 1 --> joint 2 --> joint 3        parents = (0, 1, 2, 1, 4)
                    +--> joint 4 --> joint 5        (1-based, 0 the base)

Every vector of a joint (axis, centre of mass) and its inertia are expressed in
the joint's own frame i. All numbers are plain floats in tuples, so a chain is
immutable and hashable (derivations cache on it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..arguments import items, text
from ..errors import InvalidInputError, shown
from .arm import PlanarArm
from .limits import MAX_MAGNITUDE, named
from .numbers import finite_floats

__all__ = [
    "Joint",
    "Chain",
    "INERTIAL_NAMES",
    "STANDARD_GRAVITY_VECTOR",
    "rot_x",
    "rot_z",
    "rpy_matrix",
    "planar_chain",
    "chain_label",
]

#: Order of the 10 inertial parameters of a link (first moments and inertia about the frame origin).
INERTIAL_NAMES = ("m", "mx", "my", "mz", "XX", "XY", "XZ", "YY", "YZ", "ZZ")
STANDARD_GRAVITY_VECTOR = (0.0, 0.0, -9.81)

_AXIS_TOL = 1e-6
_ROT_TOL = 1e-6
_INERTIA_TOL = 1e-9


def _floats(what: str, value, shape: tuple[int, ...], *rules) -> np.ndarray:
    """`value` as a finite float array of `shape`, each entry at most `MAX_MAGNITUDE` in magnitude
    (so that no product of a derivation overflows); `rules` as in `finite_floats`, per entry."""
    try:
        if np.asarray(value).dtype.kind not in "iufO":  # text ("1"), booleans, complex: not numbers here
            raise TypeError
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{what} must be numbers of shape {shape}, got {shown(value)}") from None
    if arr.shape != shape:
        raise InvalidInputError(f"{what} must have shape {shape}, got {arr.shape}")
    finite_floats(arr.ravel().tolist(), lambda k, v: f"{what}: entry {k} is not a number: {shown(v)}",
                  lambda k, v: f"{what} has a NaN or infinite entry: {shown(arr.tolist())}", _bounded(what), *rules)
    return arr


def _bounded(what: str):
    """A `finite_floats` rule: the value is at most MAX_MAGNITUDE in magnitude."""
    return (lambda x: abs(x) <= MAX_MAGNITUDE,
            lambda k, v, x: f"{what}: {x!r} is beyond the limit of {MAX_MAGNITUDE:g} in magnitude")


def _at_least_zero(what: str):
    """A `finite_floats` rule: the value is >= 0."""
    return (lambda x: x >= 0, lambda k, v, x: f"{what} must be >= 0, got {x!r}")


def _tup(arr: np.ndarray):
    return tuple(map(tuple, arr.tolist())) if arr.ndim == 2 else tuple(arr.tolist())


def check_inertia(what: str, inertia: np.ndarray, tol: float = _INERTIA_TOL) -> None:
    """Refuse a rotational inertia that no body can have (one line)."""
    scale = max(1.0, float(np.abs(inertia).max()))
    if not np.allclose(inertia, inertia.T, rtol=0, atol=tol * scale):
        raise InvalidInputError(f"{what} is not symmetric: {shown(inertia.tolist(), 80)}")
    eig = np.linalg.eigvalsh((inertia + inertia.T) / 2)
    if eig.min() < -tol * scale:
        raise InvalidInputError(f"{what} is not positive semi-definite (eigenvalue {eig.min():.3g})")
    # Principal moments of a real body obey the triangle inequality (A + B >= C).
    if eig[0] + eig[1] < eig[2] - tol * scale:
        raise InvalidInputError(
            f"{what} violates the triangle inequality of principal moments ({eig[0]:.3g} + {eig[1]:.3g} < {eig[2]:.3g})"
        )


@dataclass(frozen=True)
class Joint:
    """One joint and the link it moves.

    Parameters
    ----------
    name : str
    kind : {'R', 'P'}
        Revolute (q is an angle about `axis`) or prismatic (q is a distance along it).
    axis : 3 floats
        Unit axis in the joint's own frame; normalised if within 1e-6 of unit length.
    rotation, translation : 3x3 and 3 floats
        Placement of the joint frame in the previous frame at q = 0 (orthonormal rotation).
    mass : float
        Mass of the child link, >= 0.
    com : 3 floats
        Centre of mass of the child link in the joint frame.
    inertia : 3x3 floats
        Rotational inertia about the centre of mass, joint-frame axes.
    viscous, coulomb, armature : float
        Joint friction and rotor inertia; 0 means "not modelled".
    """

    name: str
    kind: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    viscous: float = 0.0
    coulomb: float = 0.0
    armature: float = 0.0

    def __post_init__(self) -> None:
        name = text("joint name", self.name)
        label = named(name)  # messages stay one line whatever the name holds
        if not isinstance(self.kind, str) or self.kind not in ("R", "P"):
            raise InvalidInputError(f"joint {label}: kind must be 'R' or 'P', got {shown(self.kind)}")
        axis = _floats(f"joint {label}: axis", self.axis, (3,))
        if np.abs(axis).max() > 2:  # not a unit vector, and its norm could overflow
            raise InvalidInputError(f"joint {label}: axis must be a unit vector, got {shown(axis.tolist())}")
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > _AXIS_TOL:
            raise InvalidInputError(f"joint {label}: axis must be a unit vector, got norm {norm:.9g}")
        rot = _floats(f"joint {label}: rotation", self.rotation, (3, 3))
        if not np.allclose(rot.T @ rot, np.eye(3), rtol=0, atol=_ROT_TOL) or np.linalg.det(rot) < 0:
            raise InvalidInputError(f"joint {label}: rotation is not a proper orthonormal matrix")
        trans = _floats(f"joint {label}: translation", self.translation, (3,))
        mass = float(_floats(f"joint {label}: mass", self.mass, (), _at_least_zero(f"joint {label}: mass")))
        com = _floats(f"joint {label}: com (centre of mass)", self.com, (3,))
        inertia = _floats(f"joint {label}: inertia", self.inertia, (3, 3))
        check_inertia(f"joint {label}: inertia", inertia)
        friction = {}
        for key in ("viscous", "coulomb", "armature"):
            what = f"joint {label}: {key}"
            friction[key] = float(_floats(what, getattr(self, key), (), _at_least_zero(what)))
        set_ = object.__setattr__
        set_(self, "name", name)
        set_(self, "axis", _tup(axis / norm))
        set_(self, "rotation", _tup(rot))
        set_(self, "translation", _tup(trans))
        set_(self, "mass", mass)
        set_(self, "com", _tup(com))
        set_(self, "inertia", _tup((inertia + inertia.T) / 2))
        for key, v in friction.items():
            set_(self, key, v)

    def inertial_parameters(self) -> tuple[float, ...]:
        """The 10 parameters linear in the dynamics, in `INERTIAL_NAMES` order:
        m, m c (3), and I_o = I_c + m (|c|^2 E - c c^T) as xx, xy, xz, yy, yz, zz."""
        m = self.mass
        c = np.array(self.com)
        i_o = np.array(self.inertia) + m * (c @ c * np.eye(3) - np.outer(c, c))
        h = m * c
        return (m, *h.tolist(), i_o[0, 0], i_o[0, 1], i_o[0, 2], i_o[1, 1], i_o[1, 2], i_o[2, 2])


def chain_label(name: str, dof: int) -> str:
    """How reports name a chain: ``ur5 (6 joints)``, ``one (1 joint)``."""
    return f"{name} ({dof} joint{'' if dof == 1 else 's'})"


@dataclass(frozen=True)
class Chain:
    """N joints from a fixed base: in series, or a kinematic tree (`parents`).

    Parameters
    ----------
    joints : sequence of Joint
    gravity : 3 floats
        Gravitational acceleration in the base frame (default (0, 0, -9.81)).
    name : str
    notes : tuple of str
        What a loader merged, assumed or dropped (e.g. a link without ``<inertial>``).
    parents : sequence of int, optional
        The parent of each joint, 1-based with 0 the base, each before its child
        (``parents[i-1] < i``); default the serial chain ``(0, 1, ..., N-1)``.
    """

    joints: tuple[Joint, ...]
    gravity: tuple[float, float, float] = STANDARD_GRAVITY_VECTOR
    name: str = "chain"
    notes: tuple[str, ...] = field(default=(), compare=False)
    parents: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        name = text("chain name", self.name)
        joints = items(f"chain {name}: joints", self.joints)
        if not joints:
            raise InvalidInputError(f"chain {name}: joints: needs at least one joint")
        if not all(isinstance(j, Joint) for j in joints):
            bad = next(j for j in joints if not isinstance(j, Joint))
            raise InvalidInputError(f"chain {name}: joints must be Joint objects, got {shown(bad)}")
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"chain {name}: joint names repeat: {names}")
        notes = items(f"chain {name}: notes", self.notes)
        for note in notes:
            text(f"chain {name}: each of notes", note)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "gravity", _tup(_floats(f"chain {name}: gravity", self.gravity, (3,))))
        object.__setattr__(self, "notes", notes)
        object.__setattr__(self, "parents", _parents(name, self.parents, len(joints)))

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def label(self) -> str:
        return chain_label(self.name, self.dof)

    def inertial_parameters(self) -> tuple[tuple[float, ...], ...]:
        """Per link, the 10 parameters of `Joint.inertial_parameters`."""
        return tuple(j.inertial_parameters() for j in self.joints)

    def without(self, friction: bool = False, armature: bool = False) -> Chain:
        """The same model with the joints' friction (viscous and Coulomb) and/or armature left out."""
        from dataclasses import replace

        zero = {**({"viscous": 0.0, "coulomb": 0.0} if friction else {}), **({"armature": 0.0} if armature else {})}
        return replace(self, joints=tuple(replace(j, **zero) for j in self.joints)) if zero else self

    @property
    def serial(self) -> bool:
        """Whether every joint's parent is the one before it."""
        return self.parents == tuple(range(self.dof))

    def children(self, i: int) -> tuple[int, ...]:
        """The joints (1-based) whose parent is joint `i` (0: the base), in order."""
        return tuple(k + 1 for k, p in enumerate(self.parents) if p == i)

    @property
    def depth(self) -> int:
        """Joints on the longest path from the base to a leaf (N for a serial chain)."""
        depth = [0] * (self.dof + 1)
        for k, p in enumerate(self.parents):
            depth[k + 1] = depth[p] + 1
        return max(depth)


def _parents(name: str, parents, n: int) -> tuple[int, ...]:
    if parents is None:
        return tuple(range(n))
    try:
        out = tuple(int(p) for p in parents)
        exact = all(int(p) == p for p in parents)
    except (TypeError, ValueError, OverflowError):
        out, exact = (), False
    if not exact or len(out) != n:
        raise InvalidInputError(f"chain {name}: parents must be {n} whole numbers, one per joint, got {shown(parents)}")
    bad = [i for i, p in enumerate(out, start=1) if not 0 <= p < i]
    if bad:
        raise InvalidInputError(f"chain {name}: the parent of joint {bad[0]} must be the base (0) or an earlier "
                                f"joint (1..{bad[0] - 1}), got {out[bad[0] - 1]}")
    return out


# --- small rotation helpers (shared by the loaders) ---------------------------------------


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


# --- factories ----------------------------------------------------------------------------


def planar_chain(masses: Sequence[float], lengths: Sequence[float], gravity: float = 9.81) -> Chain:
    """The paper's planar N-R arm as a chain::

            y
            ^        m2 o
            |   l2  /
            |  m1 o'          joint i revolute about z; link i's point mass m_i
            | l1 /            at x = l_i of frame i, where joint i+1 sits;
            o---------> x     gravity `gravity` along -y

    Parameters
    ----------
    masses, lengths : sequences of float
        One mass (kg) and one length (m) per link, as `opcount.PlanarArm`.
    gravity : float
        Magnitude along -y of the base frame.
    """

    arm = PlanarArm(masses, lengths, gravity)
    joints = []
    for k, (m, l) in enumerate(zip(arm.masses, arm.lengths)):
        prev = arm.lengths[k - 1] if k else 0.0
        joints.append(Joint(f"joint{k + 1}", "R", translation=(prev, 0.0, 0.0), mass=m, com=(l, 0.0, 0.0)))
    return Chain(tuple(joints), gravity=(0.0, -arm.gravity, 0.0), name=f"planar {arm.dof}R point masses")
