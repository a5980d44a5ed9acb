"""Planar N-R arm parameters: validation, defaults and TOML parameter files.

The model is the paper's::

        y
        ^            m2 o
        |       l2  /
        |   m1 o---'          (each link i: length l_i along its own x axis,
        |  l1 /                a point mass m_i at its tip, joint i revolute
        | /                    about z; gravity g along -y of the base frame)
        o-------------> x
      joint 1

Symbols for counting live in `newton_euler`; this module holds the numbers.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arguments import naming, path_argument, real
from ..errors import InvalidInputError, shown
from .limits import MAX_DOF
from .numbers import finite_floats
from .tomlfile import read_toml

__all__ = [
    "MAX_DOF",
    "PAPER_MASSES",
    "PAPER_LENGTHS",
    "STANDARD_GRAVITY",
    "PlanarArm",
    "check_dof",
    "default_arm",
    "load_params",
]

PAPER_MASSES = (10.0, 10.0, 10.0)
PAPER_LENGTHS = (5.0, 6.0, 5.0)
STANDARD_GRAVITY = 9.81

#: A parameter file larger than this is refused unread.
MAX_PARAMS_BYTES = 1 << 20


def check_dof(dof: object) -> int:
    """Return `dof` as an int in 1..MAX_DOF or raise `InvalidInputError`."""
    if isinstance(dof, bool) or not isinstance(dof, (int, np.integer)):
        raise InvalidInputError(f"DOF must be a whole number, got {dof!r}")
    if not 1 <= int(dof) <= MAX_DOF:
        raise InvalidInputError(f"DOF must be between 1 and {MAX_DOF}, got {dof}")
    return int(dof)


def _positive_finite(name: str, values: Sequence[float]) -> tuple[float, ...]:
    plural = {'mass': 'masses'}.get(name, name + 's')
    if isinstance(values, (str, bytes, dict)) or not isinstance(values, Iterable):
        raise InvalidInputError(f"{plural} must be a sequence of numbers, got {shown(values)}")

    def bad(k, v, x=None) -> str:
        return f"{plural}: {name} of link {k} must be positive and finite, got {shown(v)}"

    return tuple(finite_floats(values, lambda k, v: f"{plural}: {name} of link {k} is not a number: {shown(v)}",
                               bad, (lambda x: x > 0, bad)))


@dataclass(frozen=True)
class PlanarArm:
    """Numeric parameters of a planar N-R arm with a point mass at each link tip.

    Parameters
    ----------
    masses : sequence of float
        Tip mass of each link in kg, positive and finite.
    lengths : sequence of float
        Length of each link in m, positive and finite; one per mass.
    gravity : float
        Gravitational acceleration in m/s^2 along -y of the base frame (finite; 0 allowed).
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        masses = _positive_finite("mass", self.masses)
        lengths = _positive_finite("length", self.lengths)
        if len(masses) != len(lengths):
            raise InvalidInputError(
                f"need one length per mass: got {len(masses)} masses and {len(lengths)} lengths"
            )
        with naming("masses"):
            check_dof(len(masses))
        g = real("gravity", self.gravity)
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "gravity", g)

    @property
    def dof(self) -> int:
        return len(self.masses)


def default_arm(dof: int) -> PlanarArm:
    """The paper's 3R arm for N = 3; otherwise 10 kg per link and lengths 5, 6, 5, 5, 6, 5, ... m."""
    with naming("dof"):
        dof = check_dof(dof)
    return PlanarArm(
        masses=(10.0,) * dof,
        lengths=tuple(PAPER_LENGTHS[k % 3] for k in range(dof)),
        gravity=STANDARD_GRAVITY,
    )


def load_params(path: str | Path) -> PlanarArm:
    """Read an arm from a TOML file with keys ``masses``, ``lengths`` and optional ``gravity``.

    Example::

        masses = [10, 10, 10]
        lengths = [5, 6, 5]
        gravity = 9.81
    """
    path_argument("path", path, blank=True)  # a blank name: read_toml says "no file name given"
    data = read_toml(path, "parameter file")
    path = Path(path)
    unknown = set(data) - {"masses", "lengths", "gravity"}
    if unknown:
        raise InvalidInputError(f"parameter file {path}: unknown keys {sorted(unknown)}")
    for key in ("masses", "lengths"):
        if key not in data:
            raise InvalidInputError(f"parameter file {path}: missing '{key}'")
        if not isinstance(data[key], list) or not data[key]:
            raise InvalidInputError(f"parameter file {path}: '{key}' must be a non-empty list")
        if not all(_is_number(x) for x in data[key]):
            raise InvalidInputError(f"parameter file {path}: '{key}' must hold numbers only")
    if "gravity" in data and not _is_number(data["gravity"]):
        raise InvalidInputError(f"parameter file {path}: 'gravity' must be a number")
    return PlanarArm(data["masses"], data["lengths"], data.get("gravity", STANDARD_GRAVITY))


def _is_number(x) -> bool:
    # TOML's true/false and "10" would pass float(); a parameter file should say what it means.
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_vector(name: str, x, dof: int) -> list[float]:
    """`x` as a list of `dof` finite floats: one real number per joint, a flat sequence.

    The one rule of the public API for state vectors (and every other per-joint vector it takes):
    NaN and infinity are both refused with `InvalidInputError` (sin and cos of an infinity are
    undefined, and a NaN would only come back as NaN torques). So are complex numbers, booleans,
    text, and numpy arrays of any dtype but integers and floats (an object array included). The
    simulation does not pass through here: its integrator reports a state that turns non-finite
    as divergence.
    """
    if isinstance(x, np.ndarray) and x.dtype.kind not in "iuf":
        raise InvalidInputError(f"{name} must be real numbers, got an array of dtype {x.dtype}")
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "iufO":  # complex, bool, str, bytes, dates
            raise TypeError
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be {dof} real numbers, got {shown(x)}") from None
    if arr.ndim > 1 or arr.size != dof:
        raise InvalidInputError(f"{name} must have {dof} entries, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} has a non-finite entry (NaN or infinity): {shown(arr.tolist())}")
    return arr.reshape(-1).tolist()
