"""Desired joint trajectories for the simulation: one sinusoid per joint.

    q_des_i(t) = offset_i + A_i sin(2 pi f_i t + phi_i)

with its first and second derivatives in closed form. Defaults (`default_trajectory`):
A = 0.5 rad, f = 0.2 Hz, phi = 0, offset = 0 for every joint, a slow swing about the
arm stretched out along x (the paper states only "a sinusoidal trajectory" for each joint).

Bounds (so q_des and its derivatives are always finite and an angle keeps sub-picoradian
resolution): |amplitude|, |offset|, |phase| <= `MAX_ANGLE` (1e3 rad), 0 <= frequency <=
`MAX_FREQUENCY` (1e6 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..arguments import naming
from ..errors import InvalidInputError
from ..model.arm import check_dof
from ..model.numbers import finite_floats

__all__ = [
    "DEFAULT_AMPLITUDE",
    "DEFAULT_FREQUENCY",
    "DEFAULT_PHASE",
    "DEFAULT_OFFSET",
    "SinusoidalTrajectory",
    "default_trajectory",
    "chain_trajectory",
    "CHAIN_AMPLITUDE",
    "CHAIN_OFFSET",
    "per_joint",
    "MAX_ANGLE",
    "MAX_FREQUENCY",
]

DEFAULT_AMPLITUDE = 0.5  # rad
DEFAULT_FREQUENCY = 0.2  # Hz
DEFAULT_PHASE = 0.0  # rad
DEFAULT_OFFSET = 0.0  # rad
# Beyond 1e3 rad an angle's float spacing passes 1e-13 rad (at 1e308 sin is noise and q_des - q is 0);
# 1e6 Hz keeps a w^2 A of 4e16 rad/s^2 finite and is far beyond any arm.
MAX_ANGLE = 1e3  # rad
MAX_FREQUENCY = 1e6  # Hz


def per_joint(name: str, values: float | Sequence[float], dof: int, bound: float | None = None,
              unit: str = "") -> tuple[float, ...]:
    """`values` as `dof` finite floats; a single value is repeated for every joint. With
    `bound`, each |value| must be at most it (`unit` names its unit in the message)."""
    try:
        vals = [values] if isinstance(values, (str, bytes)) else list(values)
    except TypeError:  # one number (or something float() below names)
        vals = [values]
    if len(vals) == 1:
        vals = vals * dof
    if len(vals) != dof:
        raise InvalidInputError(f"{name}: need 1 or {dof} values, got {len(vals)}")
    rules = [] if bound is None else [
        (lambda x: abs(x) <= bound, lambda k, v, x: f"{name}: {x:g} is out of range (|{name}| <= {bound:g}{unit})")]
    return tuple(finite_floats(vals, lambda k, v: f"{name}: {v!r} is not a number",
                               lambda k, v: f"{name}: {v!r} is not finite", *rules))


@dataclass(frozen=True)
class SinusoidalTrajectory:
    """q_des_i(t) = offset_i + amplitude_i sin(2 pi frequency_i t + phase_i).

    Parameters
    ----------
    amplitude, frequency, phase, offset : sequence of float
        One value per joint, in rad, Hz, rad and rad; frequencies must be >= 0.
    """

    amplitude: tuple[float, ...]
    frequency: tuple[float, ...]
    phase: tuple[float, ...]
    offset: tuple[float, ...]

    def __post_init__(self) -> None:
        if isinstance(self.amplitude, (str, bytes)) or not hasattr(self.amplitude, "__len__"):
            raise InvalidInputError(f"amplitude: need a sequence, one value per joint, got {self.amplitude!r}")
        n = len(self.amplitude)
        for name, bound, unit in (("amplitude", MAX_ANGLE, " rad"), ("frequency", MAX_FREQUENCY, " Hz"),
                                  ("phase", MAX_ANGLE, " rad"), ("offset", MAX_ANGLE, " rad")):
            object.__setattr__(self, name, per_joint(name, getattr(self, name), n, bound, unit))
        if any(f < 0 for f in self.frequency):
            raise InvalidInputError("frequency must be >= 0")

    @property
    def dof(self) -> int:
        return len(self.amplitude)

    def at(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """(q_des, qd_des, qdd_des) at time `t`, as plain float lists (cheap per sample)."""
        q, qd, qdd = [], [], []
        for a, f, p, o in zip(self.amplitude, self.frequency, self.phase, self.offset):
            w = 2.0 * math.pi * f
            s, c = math.sin(w * t + p), math.cos(w * t + p)
            q.append(o + a * s)
            qd.append(a * w * c)
            qdd.append(-a * w * w * s)
        return q, qd, qdd

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_des, qd_des, qdd_des) at every time of `times`, each of shape (len(times), N)."""
        t = np.asarray(times, dtype=float).reshape(-1, 1)
        w = 2.0 * np.pi * np.asarray(self.frequency)
        a, p, o = np.asarray(self.amplitude), np.asarray(self.phase), np.asarray(self.offset)
        arg = w * t + p
        return o + a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg)


def default_trajectory(dof: int, amplitude=DEFAULT_AMPLITUDE, frequency=DEFAULT_FREQUENCY,
                       phase=DEFAULT_PHASE, offset=DEFAULT_OFFSET) -> SinusoidalTrajectory:
    """The documented default sinusoid for every joint; each argument may be one value or N."""
    with naming("dof"):
        dof = check_dof(dof)
    return SinusoidalTrajectory(
        per_joint("amplitude", amplitude, dof), per_joint("frequency", frequency, dof),
        per_joint("phase", phase, dof), per_joint("offset", offset, dof),
    )


#: A chain's default motion (`chain_trajectory`): small, slow swings about a bent pose.
CHAIN_AMPLITUDE = 0.2  # rad
CHAIN_OFFSET = 0.3  # rad


def chain_trajectory(dof: int, amplitude=CHAIN_AMPLITUDE, frequency=DEFAULT_FREQUENCY,
                     phase=DEFAULT_PHASE, offset=CHAIN_OFFSET) -> SinusoidalTrajectory:
    """The default motion of a URDF/DH chain: 0.3 + 0.2 sin(2 pi 0.2 t) rad on every joint.
    opcount's chain model keeps no joint limits, so the pose is fixed, not mid-range of limits:
    0.3 rad bends every joint away from the zero pose (a stretched UR5), and 0.2 rad at 0.2 Hz
    asks at most 0.25 rad/s and 0.32 rad/s^2: a motion any arm's joints can do."""
    return default_trajectory(dof, amplitude, frequency, phase, offset)
