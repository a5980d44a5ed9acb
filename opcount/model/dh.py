"""Chains from Denavit-Hartenberg tables (standard and modified) and TOML files.

Each row describes joint i: ``type`` ('R'/'P'), ``alpha``, ``a``, ``d``, ``theta``
(theta and d are offsets: the joint variable is added to theta for 'R', to d
for 'P'), optionally ``mass``, ``com`` [3], ``inertia`` (6 values xx, xy, xz,
yy, yz, zz or 3x3, about the centre of mass), ``viscous``, ``coulomb``,
``armature`` and ``name``. ``com`` and ``inertia`` are given in DH frame i, the
frame of link i in the chosen convention.

Modified (Craig, Khalil-Kleinfinger), row i holds alpha_{i-1}, a_{i-1}, theta_i, d_i::

    T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i + q_i) TransZ(d_i)

The joint moves about/along z of frame i, so frame i is the chain's joint frame
and the placement is everything before the joint variable.

Standard (Denavit-Hartenberg), row i holds theta_i, d_i, a_i, alpha_i::

    T_{i-1,i} = RotZ(theta_i + q_i) TransZ(d_i) TransX(a_i) RotX(alpha_i)

Here joint i turns about z_{i-1}, and frame i sits at the far end of link i. The
chain's joint frame i is therefore frame i-1 after RotZ(theta_i + q_i) TransZ(d_i);
the trailing TransX(a_i) RotX(alpha_i) is constant in that frame, so it is moved
into the placement of joint i+1 (and into the link's com and inertia, which the
row gives in DH frame i). The last row's trailing transform only places the tool
frame; it still carries link N's inertia.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..arguments import text
from ..errors import InvalidInputError, shown
from .chain import STANDARD_GRAVITY_VECTOR, Chain, Joint, rot_x, rot_z
from .limits import MAX_CHAIN_JOINTS, check_magnitude, check_name, file_named, floating_point_refused, named
from .tomlfile import read_toml

__all__ = ["CONVENTIONS", "chain_from_dh", "load_dh_toml"]

CONVENTIONS = ("standard", "modified")
_REQUIRED = ("type", "alpha", "a", "d", "theta")
_OPTIONAL = ("mass", "com", "inertia", "viscous", "coulomb", "armature", "name")


def _number(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidInputError(f"{where}: '{key}' must be a number, got {shown(value)}")
    try:
        x = float(value)
    except OverflowError:  # an int beyond float range
        x = math.inf
    if not math.isfinite(x):
        raise InvalidInputError(f"{where}: '{key}' must be finite, got {shown(value)}")
    return check_magnitude(f"{where}: '{key}'", x)


def _inertia(where: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=object)
    if arr.shape == (6,):
        xx, xy, xz, yy, yz, zz = (_number(where, "inertia", v) for v in arr)
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if arr.shape == (3, 3):
        return np.array([[_number(where, "inertia", v) for v in row] for row in arr])
    raise InvalidInputError(f"{where}: 'inertia' must be 6 numbers (xx, xy, xz, yy, yz, zz) or 3x3")


def chain_from_dh(
    rows: Sequence[Mapping] | str | os.PathLike,
    convention: str = "standard",
    gravity: Sequence[float] = STANDARD_GRAVITY_VECTOR,
    name: str = "dh chain",
) -> Chain:
    """Build a `Chain` from DH rows, or read one from a TOML file (as `chain_from_urdf` takes a path).

    Parameters
    ----------
    rows : sequence of mappings, or a path
        One per joint, keys as in the module docstring; unknown keys are refused. A path (str or
        path-like) is read by `load_dh_toml`, which takes the convention, gravity and name from
        the file.
    convention : {"standard", "modified"}
    gravity : 3 floats
        Base-frame gravitational acceleration.
    name : str

    Returns
    -------
    Chain

    Raises
    ------
    InvalidInputError
        More than `MAX_CHAIN_JOINTS` rows (refused before any row is read), an unknown or missing
        key, a number that is not finite or beyond `MAX_MAGNITUDE`, a name that is not text, too
        long or repeated; the message names the row and the key.
    """
    if isinstance(rows, (str, os.PathLike)):
        return load_dh_toml(rows)
    if not isinstance(convention, str) or convention not in CONVENTIONS:
        raise InvalidInputError(f"unknown DH convention {shown(convention)}; choose from {CONVENTIONS}")
    if isinstance(rows, (bytes, Mapping)) or not isinstance(rows, Sequence) or not rows:
        raise InvalidInputError(f"DH table (rows) must be a non-empty list of rows, got {shown(rows)}")
    if len(rows) > MAX_CHAIN_JOINTS:  # up front: each row becomes a joint of every derivation
        raise InvalidInputError(f"DH table has {len(rows)} rows (at most {MAX_CHAIN_JOINTS} joints)")
    text("name", name)
    name = check_name("DH chain", name)
    parsed, notes, rows_named = [], [], {}
    for k, row in enumerate(rows, start=1):
        where = f"DH row {k}"
        if not isinstance(row, Mapping):
            raise InvalidInputError(f"{where}: must be a table of keys, got {shown(row)}")
        unknown = sorted(set(row) - set(_REQUIRED) - set(_OPTIONAL))
        if unknown:
            raise InvalidInputError(f"{where}: unknown keys {unknown}; allowed {list(_REQUIRED + _OPTIONAL)}")
        missing = [key for key in _REQUIRED if key not in row]
        if missing:
            raise InvalidInputError(f"{where}: missing {missing}")
        if row["type"] not in ("R", "P"):
            raise InvalidInputError(f"{where}: 'type' must be 'R' or 'P', got {shown(row['type'])}")
        p = {key: _number(where, key, row[key]) for key in ("alpha", "a", "d", "theta")}
        degrees = [key for key in ("alpha", "theta") if abs(p[key]) > 2 * math.pi]
        if degrees:  # DH tables in papers are often in degrees; opcount reads radians
            notes.append(f"{where}: |{'|, |'.join(degrees)}| > 2 pi: radians are expected (degrees?)")
        p["type"] = row["type"]
        p["name"] = check_name(f"{where}: 'name'", row.get("name", f"joint{k}"))
        if p["name"] in rows_named:
            raise InvalidInputError(f"{where}: name {named(p['name'])} is also row {rows_named[p['name']]}'s")
        rows_named[p["name"]] = k
        p["mass"] = _number(where, "mass", row.get("mass", 0.0))
        if "mass" not in row:
            notes.append(f"DH row {k} ({named(p['name'])}) gives no mass: link {k} is massless")
        com = row.get("com", (0.0, 0.0, 0.0))
        if isinstance(com, (str, bytes)) or not isinstance(com, Sequence) or len(com) != 3:
            raise InvalidInputError(f"{where}: 'com' must be 3 numbers")
        p["com"] = np.array([_number(where, "com", v) for v in com])
        p["inertia"] = _inertia(where, row["inertia"]) if "inertia" in row else np.zeros((3, 3))
        for key in ("viscous", "coulomb", "armature"):
            p[key] = _number(where, key, row.get(key, 0.0))
        parsed.append(p)

    with floating_point_refused("DH table"):
        joints = _joints(parsed, convention)
        return Chain(tuple(joints), gravity=tuple(gravity), name=name, notes=tuple(notes))


def _joints(parsed: list[dict], convention: str) -> list[Joint]:
    """One `Joint` per checked row (module docstring: where each convention puts what)."""
    joints = []
    # Standard DH: the trailing transform of the previous row, carried into this placement.
    carry_r, carry_p = np.eye(3), np.zeros(3)
    for p in parsed:
        if convention == "modified":
            r_pre = rot_x(p["alpha"])
            p_pre = np.array([p["a"], 0.0, 0.0])
            # com/inertia are in frame i, which is the joint frame: nothing to move.
            link_r, link_p = np.eye(3), np.zeros(3)
        else:
            r_pre, p_pre = carry_r, carry_p
            link_r, link_p = rot_x(p["alpha"]), np.array([p["a"], 0.0, 0.0])  # frame i in joint frame i
            carry_r, carry_p = link_r, link_p
        # Then RotZ(theta) TransZ(d): the offsets, before the joint variable.
        rotation = r_pre @ rot_z(p["theta"])
        translation = p_pre + rotation @ np.array([0.0, 0.0, p["d"]])
        joints.append(
            Joint(
                p["name"], p["type"], axis=(0.0, 0.0, 1.0), rotation=rotation, translation=translation,
                mass=p["mass"], com=link_r @ p["com"] + link_p, inertia=link_r @ p["inertia"] @ link_r.T,
                viscous=p["viscous"], coulomb=p["coulomb"], armature=p["armature"],
            )
        )
    return joints


def load_dh_toml(path: str | os.PathLike) -> Chain:
    """Read a DH chain from TOML.

    Example::

        name = "puma560"
        convention = "modified"        # or "standard" (the default)
        gravity = [0, 0, -9.81]        # optional
        [[joint]]
        type = "R"
        alpha = 0.0
        a = 0.0
        d = 0.0
        theta = 0.0
        mass = 1.0                     # optional, as com, inertia, viscous, coulomb, armature
    """
    data = read_toml(path, "DH file")
    path = Path(path)
    file = file_named("DH file", path)
    unknown = sorted(set(data) - {"name", "convention", "gravity", "joint"})
    if unknown:
        raise InvalidInputError(f"{file}: unknown keys {unknown}")
    if "joint" not in data:
        raise InvalidInputError(f"{file}: no [[joint]] rows")
    gravity = data.get("gravity", STANDARD_GRAVITY_VECTOR)
    if not isinstance(gravity, (list, tuple)) or len(gravity) != 3:
        raise InvalidInputError(f"{file}: 'gravity' must be 3 numbers")
    gravity = [_number(f"{file}", "gravity", g) for g in gravity]
    convention = data.get("convention", "standard")
    if not isinstance(convention, str):
        raise InvalidInputError(f"{file}: 'convention' must be text, got {shown(convention)}")
    name = check_name(f"{file}: 'name'", data.get("name", path.stem))
    try:
        return chain_from_dh(data["joint"], convention=convention, gravity=gravity, name=name)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{file}: {exc}") from None
