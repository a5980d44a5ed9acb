"""Which quantity of a chain is derived, in which inertial parameters: the program behind a count.

* quantity ``torque`` (the inverse dynamics tau, or with the control law Eq. 4) or ``regressor``
  (Y with tau = Y pi, `opcount.dynamics.regressor`; joint i's controller computes row i);
* parameters ``standard`` (10 per link, plus friction and armature where modelled) or ``base``
  (the base parameters, `opcount.dynamics.base_parameters`: the torque program with each slot
  its base parameter or exactly 0, the regressor restricted to the base columns).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..errors import InvalidInputError
from ..model.chain import Chain
from .base_parameters import base_inverse_dynamics, base_regressor
from .program import Program
from .regressor import derive_regressor
from .spatial import derive_chain

__all__ = ["QUANTITIES", "PARAMETER_SETS", "DerivedQuantity", "derive_quantity", "check_quantity"]

QUANTITIES = ("torque", "regressor")
PARAMETER_SETS = ("standard", "base")


@dataclass(frozen=True)
class DerivedQuantity:
    """A program, what each joint's controller computes of it, and its bookkeeping."""

    program: Program
    rows: tuple[tuple[sp.Symbol, ...], ...] | None  # None: output i is joint i's
    sign_inputs: frozenset
    max_snap: float
    quantity: str = "torque"
    parameters: str = "standard"


def check_quantity(quantity: str, parameters: str) -> None:
    if quantity not in QUANTITIES:
        raise InvalidInputError(f"unknown quantity {quantity!r}; choose from {', '.join(QUANTITIES)}")
    if parameters not in PARAMETER_SETS:
        raise InvalidInputError(f"unknown parameter set {parameters!r}; choose from {', '.join(PARAMETER_SETS)}")


def derive_quantity(chain: Chain, quantity: str = "torque", parameters: str = "standard", *,
                    control_law: bool = False, numeric_inertia: bool = False, symbolic_geometry: bool = False,
                    snap: float = 1e-9) -> DerivedQuantity:
    """The program of `quantity` in `parameters` for `chain` (see the module docstring)."""
    check_quantity(quantity, parameters)
    if quantity == "torque" and parameters == "standard":
        d = derive_chain(chain, control_law=control_law, numeric_inertia=numeric_inertia,
                         symbolic_geometry=symbolic_geometry, snap=snap)
        return DerivedQuantity(d.program, None, d.sign_inputs, d.max_snap)
    if quantity == "regressor" and (control_law or numeric_inertia):
        raise InvalidInputError("the regressor has no inertial parameters and no control law: "
                                "--numeric-inertia and --control-law do not apply")
    if parameters == "base" and (numeric_inertia or symbolic_geometry):
        raise InvalidInputError("base parameters are regrouped with the numeric geometry and stay symbolic: "
                                "--numeric-inertia and --symbolic-geometry do not apply")
    if quantity == "torque":
        d = base_inverse_dynamics(chain, control_law=control_law, snap=snap)
        return DerivedQuantity(d.program, None, d.sign_inputs, d.max_snap, quantity, parameters)
    r = base_regressor(chain, snap) if parameters == "base" else derive_regressor(
        chain, symbolic_geometry=symbolic_geometry, snap=snap)
    return DerivedQuantity(r.program, r.rows, r.sign_inputs, r.max_snap, quantity, parameters)
