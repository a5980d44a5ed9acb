"""Generated arm families for sweeps over N: planar n-R arms with full link inertia, and a
generic spatial n-R arm (modified DH, twists alternating), both with generic inertial
parameters so that no parameter is zero by accident."""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..arguments import items, naming
from ..errors import InvalidInputError, shown
from .arm import check_dof
from .chain import Chain, Joint
from .dh import chain_from_dh
from .numbers import finite_floats

__all__ = ["FAMILIES", "planar_inertia_family", "spatial_family", "family_chain"]


def planar_inertia_family(n: int, lengths: Sequence[float] | None = None) -> Chain:
    """Planar n-R arm whose links have full (generic, non-zero) inertial parameters::

        o--l1--o--l2--o-- ... (joints about z, link i from joint i to joint i+1 along x)

    Geometry is numeric: unit lengths unless `lengths` is given (derive with
    ``symbolic_geometry=True`` to count with symbolic lengths, as the sweeps do).
    Every link gets a generic mass, an off-axis centre of mass and a full inertia
    so that no inertial parameter is zero; gravity is along -y.
    """

    with naming("n"):
        n = check_dof(n)
    lengths = [1.0] * n if lengths is None else list(finite_floats(
        items("lengths", lengths), lambda k, v: f"lengths: entry {k} is not a number: {shown(v)}",
        lambda k, v: f"lengths: entry {k} is not finite: {shown(v)}"))
    if len(lengths) != n:
        raise InvalidInputError(f"need {n} lengths, got {len(lengths)}")
    joints = [
        Joint(f"joint{k + 1}", "R", translation=(lengths[k - 1] if k else 0.0, 0.0, 0.0), **_generic_link(k))
        for k in range(n)
    ]
    return Chain(tuple(joints), gravity=(0.0, -9.81, 0.0), name=f"planar {n}R full inertia")


def spatial_family(n: int) -> Chain:
    """Generic spatial n-R arm in modified DH with twists alternating +pi/2, -pi/2::

        alpha_{i-1} = 0 for i = 1, else (+pi/2 if i is even else -pi/2)
        a_{i-1} = 0.1 (0 for i = 1),  d_i = 0.2,  theta offsets 0

    so every joint axis is perpendicular to the previous one and every link has
    both an offset and a length; each link has full generic inertial parameters.
    Gravity is (0, 0, -9.81).
    """
    with naming("n"):
        n = check_dof(n)
    rows = []
    for k in range(n):
        alpha = 0.0 if k == 0 else (math.pi / 2 if k % 2 else -math.pi / 2)
        link = _generic_link(k)
        rows.append(dict(type="R", alpha=alpha, a=0.0 if k == 0 else 0.1, d=0.2, theta=0.0,
                         mass=link["mass"], com=list(link["com"]), inertia=[list(r) for r in link["inertia"]]))
    return chain_from_dh(rows, convention="modified", name=f"spatial {n}R")


def _generic_link(k: int) -> dict:
    # Deterministic, distinct per link, physically valid (diagonal-dominant inertia).
    m = 1.0 + 0.1 * (k % 7)
    com = (0.3 + 0.01 * k, 0.02 + 0.001 * (k % 5), -0.03 + 0.002 * (k % 3))
    inertia = ((0.05, 0.001, -0.002), (0.001, 0.04, 0.003), (-0.002, 0.003, 0.03 + 0.001 * (k % 4)))
    return dict(mass=m, com=com, inertia=inertia)


#: Family name -> factory of the n-joint member (``opcount sweep --family NAME``).
FAMILIES = {"planar-inertia": planar_inertia_family, "spatial": spatial_family}


def family_chain(name: str, n: int) -> Chain:
    """The `n`-joint member of family `name`."""
    if not isinstance(name, str) or name not in FAMILIES:
        raise InvalidInputError(f"unknown family name {shown(name)}; choose from {', '.join(FAMILIES)}")
    with naming("n"):
        return FAMILIES[name](n)
