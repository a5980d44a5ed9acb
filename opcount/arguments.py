"""Checking the arguments of the public API: what each kind of argument may be, in one place.

Every public function and constructor checks what it is given at its entry with these helpers,
so a bad argument is one `InvalidInputError` (a `ValueError` and a `TypeError`) whose message
names the argument and shows what was given (`errors.shown`), never a `TypeError` or
`AttributeError` from deep inside, and never a NaN result::

    >>> real("mul_cost", "4", minimum=0)
    Traceback (most recent call last):
    ...
    opcount.errors.InvalidInputError: mul_cost must be a finite number >= 0, got '4'

Text is not a number here (`"4"` is refused where 4 is meant, as `math.sqrt("4")` refuses it);
the CLI turns its option text into numbers first (`number_from_text`).
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import InvalidInputError, shown

__all__ = [
    "mentions",
    "naming",
    "real",
    "whole",
    "flag",
    "text",
    "choice",
    "instance",
    "optional_callable",
    "path_argument",
    "items",
    "finite_result",
    "number_from_text",
]


def mentions(message: str, name: str) -> bool:
    """Whether `message` names the argument `name` (``add_cost`` or its words, ``add cost``)."""
    low = message.lower()
    return name.lower() in low or name.replace("_", " ").lower() in low


@contextmanager
def naming(name: str):
    """Make an `InvalidInputError` raised inside name the argument `name` (prefixed ``name: ``
    unless its message names it already): for checks written for one value and reused for an
    argument holding many (each of `dofs` through `check_dof`)."""
    try:
        yield
    except InvalidInputError as exc:
        if mentions(str(exc), name):
            raise
        raise InvalidInputError(f"{name}: {exc}") from None


def _bounds(minimum, maximum, positive: bool) -> str:
    parts = []
    if positive:
        parts.append("> 0")
    elif minimum is not None:
        parts.append(f">= {minimum:g}")
    if maximum is not None:
        parts.append(f"<= {maximum:g}")
    return " " + " and ".join(parts) if parts else ""


def _is_real(value) -> bool:
    # bool is an int to Python but never meant as a number here; numpy scalars are Real too.
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(name: str, value, *, minimum: float | None = None, maximum: float | None = None,
         positive: bool = False) -> float:
    """`value` as a finite float (within the bounds given), else `InvalidInputError`.

    Accepts int, float and numpy integer/float scalars; refuses text, bool, complex, None,
    sequences, NaN and infinity, and ints too large for a float."""
    what = f"{name} must be a finite number{_bounds(minimum, maximum, positive)}, got {shown(value)}"
    if not _is_real(value):
        raise InvalidInputError(what)
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(what) from None
    if not math.isfinite(x) or (positive and not x > 0) or (minimum is not None and x < minimum) \
            or (maximum is not None and x > maximum):
        raise InvalidInputError(what)
    return x


def whole(name: str, value, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """`value` as an int (a Python or numpy integer, not a bool, float or text) within the bounds."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidInputError(f"{name} must be a whole number, got {shown(value)}")
    k = int(value)
    if (minimum is not None and k < minimum) or (maximum is not None and k > maximum):
        raise InvalidInputError(f"{name} must be a whole number{_bounds(minimum, maximum, False)}, got {k}")
    return k


def flag(name: str, value) -> bool:
    """`value` as a bool: True or False (numpy's too, and the ints 0 and 1), nothing else:
    ``control_law="no"`` would otherwise be true."""
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, numbers.Integral) and value in (0, 1)):
        return bool(value)
    raise InvalidInputError(f"{name} must be True or False, got {shown(value)}")


def text(name: str, value, *, optional: bool = False) -> str | None:
    """`value` as a str (None too if `optional`); a list or a number where a name belongs is refused."""
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise InvalidInputError(f"{name} must be a string{' or None' if optional else ''}, got {shown(value)}")
    return value


def choice(name: str, value, choices: Iterable[str]) -> str:
    """`value`, a str that is one of `choices`."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise InvalidInputError(f"{name} must be one of {', '.join(choices)}, got {shown(value)}")
    return value


def instance(name: str, value, kind: type | tuple[type, ...], hint: str = ""):
    """`value` if it is an instance of `kind`; `hint` says where one comes from."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        wanted = " or ".join(k.__name__ for k in kinds)
        raise InvalidInputError(f"{name} must be a {wanted}{f' ({hint})' if hint else ''}, "
                                f"got {type(value).__name__} {shown(value)}")
    return value


def optional_callable(name: str, value) -> Callable | None:
    """`value` if it is None or callable (a progress wrapper, say)."""
    if value is not None and not callable(value):
        raise InvalidInputError(f"{name} must be callable or None, got {shown(value)}")
    return value


def path_argument(name: str, value, *, blank: bool = False) -> Path:
    """`value` as a Path: a non-blank str or an os.PathLike (not None, a number or a list).
    With `blank`, an empty or blank name passes (the caller has its own words for it)."""
    if not isinstance(value, (str, os.PathLike)):
        raise InvalidInputError(f"{name} must be a path (str or os.PathLike), got {shown(value)}")
    path = os.fspath(value)
    if not isinstance(path, str) or (not blank and not path.strip()) or "\0" in path:
        raise InvalidInputError(f"{name} must be a non-empty path, got {shown(value)}")
    return Path(path)


def items(name: str, value, what: str = "a sequence") -> tuple:
    """`value` as a tuple: any iterable but text, bytes and mappings (a str is not a list of names);
    `what` words what it should have been."""
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
        raise InvalidInputError(f"{name} must be {what}, got {shown(value)}")
    return tuple(value)


def finite_result(what: str, values, cause: str):
    """`values` (a number or an array) if every entry is finite; else `InvalidInputError`: finite
    inputs whose products overflow a float are refused, never answered with NaN or infinity.
    `cause` names the arguments that can make it so."""
    arr = np.asarray(values, dtype=float)
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{what} would overflow a float (|x| > 1.8e308) for these arguments: {cause} too "
                                f"large; use smaller values or units")
    return values


def number_from_text(name: str, value) -> float | int:
    """A number typed as text (a CLI option); ``1_000`` (which float() takes) is refused as a typo.
    Numbers pass through unchanged; the caller checks the range."""
    if _is_real(value):
        return value
    try:
        if not isinstance(value, str) or "_" in value:
            raise ValueError
        return float(value)
    except (ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be a number, got {shown(value)}") from None
