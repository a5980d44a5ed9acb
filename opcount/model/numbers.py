"""Checking numbers given by the user: each entry a finite float, or one clear line saying which is not.

The planar arm's masses and lengths (`opcount.model.arm`), a chain's vectors and matrices
(`opcount.model.chain`) and the simulation's per-joint settings (`opcount.simulation.trajectory`)
all pass through `finite_floats`; each caller words its own messages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from ..errors import InvalidInputError

__all__ = ["finite_floats"]

Message = Callable[[int, object], str]


def finite_floats(values: Iterable, not_number: Message, not_finite: Message,
                  *rules: tuple[Callable[[float], bool], Callable[[int, object, float], str]]) -> list[float]:
    """Every entry of `values` as a finite float.

    Entries are checked in order, the first bad one raising: `not_number(k, v)` is the message
    for entry k (1-based) `v` that float() refuses (text and booleans too: ``"10"`` is not a
    number), `not_finite(k, v)` for a NaN or infinity.
    Each rule ``(accept, message)`` then holds for every entry: ``accept(x)`` false raises
    ``message(k, v, x)``.

    Raises
    ------
    InvalidInputError
    """
    out = []
    for k, v in enumerate(values, start=1):
        try:
            if isinstance(v, (str, bytes, bool, np.bool_)):  # float("10") and float(True) would pass
                raise TypeError
            x = float(v)
        except (TypeError, ValueError, OverflowError):
            raise InvalidInputError(not_number(k, v)) from None
        if not math.isfinite(x):
            raise InvalidInputError(not_finite(k, v))
        for accept, message in rules:
            if not accept(x):
                raise InvalidInputError(message(k, v, x))
        out.append(x)
    return out
