"""What a model file may hold at most: the documented bounds every loader enforces up front.

A robot description is untrusted input (it comes from the internet and becomes C that is
compiled and run), so each loader refuses a file beyond these limits before any real work,
with one line naming the file and what is too large. The limits are far above any real robot:
the largest URDF of example-robot-data (PR2) has 129 joints, names of 56 characters, elements
nested 7 deep, numbers up to 2e4, and is 0.2 MB.
"""

from __future__ import annotations

import contextlib
import math
import warnings

import numpy as np

from ..errors import InvalidInputError, shown

__all__ = [
    "MAX_DOF",
    "MAX_CHAIN_JOINTS",
    "MAX_URDF_JOINTS",
    "MAX_URDF_BYTES",
    "MAX_XML_DEPTH",
    "MAX_NAME_LENGTH",
    "MAX_MAGNITUDE",
    "check_name",
    "check_magnitude",
    "floating_point_refused",
    "named",
    "file_named",
]

#: Largest DOF the tools accept (`opcount.MAX_DOF`). Counting is polynomial in N, so this is a
#: guard against typos, not a performance limit.
MAX_DOF = 200
#: Movable joints of one chain (a URDF's base-to-tip path, a DH table's rows): the DOF limit
#: (a 200-joint DH chain is analysed in about 4 s; 5000 rows ran for more than 300 s).
MAX_CHAIN_JOINTS = MAX_DOF
#: <joint> elements in one URDF file, fixed ones included (links: one more).
MAX_URDF_JOINTS = 1000
#: A URDF file larger than this is refused unread.
MAX_URDF_BYTES = 16 << 20
#: Elements nested deeper than this in a URDF are refused (a URDF needs about 7 levels).
MAX_XML_DEPTH = 32
#: Longest robot, link or joint name, in characters.
MAX_NAME_LENGTH = 256
#: Largest magnitude of a number in a model (lengths, angles, masses, inertias, friction):
#: products of three such numbers stay far from float overflow (1e27 against 1.8e308).
MAX_MAGNITUDE = 1e9


def check_name(what: str, name: object) -> str:
    """`name` if it is text of 1..MAX_NAME_LENGTH characters; `what` names it in the message."""
    if name is None:
        raise InvalidInputError(f"{what}: no name given")
    if not isinstance(name, str):
        raise InvalidInputError(f"{what}: a name must be text, got {shown(name)}")
    if not name:
        raise InvalidInputError(f"{what}: empty name")
    if len(name) > MAX_NAME_LENGTH:
        raise InvalidInputError(f"{what}: name of {len(name)} characters {shown(name)} "
                                f"(at most {MAX_NAME_LENGTH})")
    return name


def named(name: str, limit: int = 80) -> str:
    """`name` as a message or note shows it: bare when it is plain printable text (``panda_joint1``,
    ``LFoot/FSR/CenterFront_sensor``), else quoted and escaped (`shown`), so that a newline, a
    terminal escape or a bidi override in a name from a file never leaves the one line."""
    if name and name.isprintable() and name == name.strip() and len(name) <= limit and "'" not in name:
        return name
    return shown(name, limit)


def file_named(kind: str, path) -> str:
    """How messages name a model file: ``URDF file robots/ur5.urdf`` (the path escaped as `named`)."""
    return f"{kind} {named(str(path), 4096)}"


def check_magnitude(what: str, x: float) -> float:
    """`x` if it is finite and at most MAX_MAGNITUDE in magnitude."""
    if not math.isfinite(x):
        raise InvalidInputError(f"{what} must be finite, got {x!r}")
    if abs(x) > MAX_MAGNITUDE:
        raise InvalidInputError(f"{what}: {x!r} is beyond the limit of {MAX_MAGNITUDE:g} in magnitude")
    return x


@contextlib.contextmanager
def floating_point_refused(where: str):
    """Within the block, a float overflow, an undefined result (0/0, inf - inf) or any RuntimeWarning
    raises one `InvalidInputError` naming `where`, instead of numpy printing a warning with a
    library's path and the work going on with inf or NaN. (Underflow to 0 is fine.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            try:
                yield
            except (FloatingPointError, RuntimeWarning, OverflowError, ZeroDivisionError) as exc:
                raise InvalidInputError(f"{where}: a number overflows or is undefined ({exc})") from None
