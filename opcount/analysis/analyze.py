"""Per-joint cost analysis of one form: the paper's Table 1 layout, eta_d and speed-ups."""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Real

import pandas as pd

from ..counting.forms import FORM_NOTES, ControllerCount, check_form, controller_counts
from ..counting.ops import weighted_cost
from ..errors import InvalidInputError, shown
from ..model.arm import check_dof

__all__ = ["AnalysisResult", "analyze", "check_cost_weight"]


#: Largest cost weight or time accepted: beyond it products of counts overflow floats.
MAX_WEIGHT = 1e12


def check_cost_weight(name: str, value: Real) -> Real:
    """A finite, non-negative cost weight (at most MAX_WEIGHT); integral floats become ints so
    costs stay exact."""
    try:
        if isinstance(value, str) and "_" in value:  # float() takes "1_000"; a typo more often than not
            raise ValueError
        if isinstance(value, bool):  # True is 1 to float(), but never meant as a cost
            raise TypeError
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be a number, got {shown(value)}") from None
    if not x >= 0 or x == float("inf"):
        raise InvalidInputError(f"{name} must be a finite non-negative number, got {value!r}")
    if x > MAX_WEIGHT:
        raise InvalidInputError(f"{name} must be at most {MAX_WEIGHT:g}, got {value!r}")
    return int(x) if x.is_integer() else x


def check_cost_weights(add_cost: Real, mul_cost: Real) -> tuple[Real, Real]:
    """Both weights checked; at least one must be positive, or every cost (and eta_d) is 0/0."""
    add_cost, mul_cost = check_cost_weight("add cost", add_cost), check_cost_weight("mul cost", mul_cost)
    if add_cost == 0 and mul_cost == 0:
        raise InvalidInputError("add cost and mul cost are both 0: every cost would be 0 (eta_d undefined)")
    return add_cost, mul_cost


@dataclass(frozen=True)
class AnalysisResult:
    """Counts and costs of every controller of one form.

    Attributes
    ----------
    controllers : tuple of ControllerCount
        One per joint ("1".."N"), or a single "central" one for the central form.
    shared_central : ControllerCount
        The real centralized controller: all torques, everything computed once
        (the ``central`` form); the comparison the paper does not make.
    """

    dof: int
    form: str
    add_cost: Real
    mul_cost: Real
    controllers: tuple[ControllerCount, ...]
    shared_central: ControllerCount
    control_law: bool = False
    notes: tuple[str, ...] = field(default=())

    def cost_of(self, ctrl: ControllerCount) -> Real:
        return ctrl.ops.cost(self.add_cost, self.mul_cost)

    @property
    def joint_costs(self) -> list[Real]:
        return [self.cost_of(c) for c in self.controllers]

    @property
    def centralized_cost(self) -> Real:
        """The paper's C_Tc: the sum of the controller costs."""
        return sum(self.joint_costs)

    @property
    def max_joint_cost(self) -> Real:
        return max(self.joint_costs)

    @property
    def eta_d(self) -> float:
        """Eq. 6: (C_Tc / N) / max_i C_Ti with the paper's C_Tc."""
        return _ratio(self.centralized_cost, self.dof * self.max_joint_cost)

    @property
    def speedup(self) -> float:
        return _ratio(self.centralized_cost, self.max_joint_cost)

    @property
    def shared_central_cost(self) -> Real:
        return self.cost_of(self.shared_central)

    @property
    def eta_d_shared(self) -> float:
        """Eq. 6 with C_Tc the cost of the real, sharing central controller."""
        return _ratio(self.shared_central_cost, self.dof * self.max_joint_cost)

    @property
    def speedup_shared(self) -> float:
        return _ratio(self.shared_central_cost, self.max_joint_cost)

    def to_pandas(self) -> pd.DataFrame:
        """One row per controller; counts are exact Python ints (object dtype when huge)."""
        rows = [
            {
                "joint": c.label,
                "adds": c.ops.adds,
                "mults": c.ops.mults,
                "divs": c.ops.divs,
                "trig": c.trig,
                "add_cost": weighted_cost(c.ops.adds, self.add_cost),
                "mult_cost": weighted_cost(c.ops.mults + c.ops.divs, self.mul_cost),
                "total_cost": self.cost_of(c),
            }
            for c in self.controllers
        ]
        frame = pd.DataFrame(rows)
        for col in frame.columns[1:]:
            if any(abs(v) >= 2**63 for v in frame[col] if isinstance(v, int)):
                frame[col] = frame[col].astype(object)
        return frame

    def table(self) -> pd.DataFrame:
        """`to_pandas` plus the totals row: what the CLI prints."""
        frame = self.to_pandas()
        return pd.concat([frame, pd.DataFrame([self.totals()])], ignore_index=True).astype(object)

    def totals(self) -> dict:
        frame = self.to_pandas()
        return {"joint": "total", **{col: sum(frame[col].tolist()) for col in frame.columns[1:]}}

    def summary(self) -> dict:
        return {
            "centralized_cost": self.centralized_cost,
            "max_joint_cost": self.max_joint_cost,
            "eta_d": self.eta_d,
            "speedup": self.speedup,
            "shared_central_cost": self.shared_central_cost,
            "eta_d_shared": self.eta_d_shared,
            "speedup_shared": self.speedup_shared,
        }

    def to_dict(self) -> dict:
        """The stable JSON document (see README, "JSON output")."""
        joints = [
            {k: row[k] for k in ("joint", "adds", "mults", "divs", "trig", "add_cost", "mult_cost", "total_cost")}
            for row in self.to_pandas().to_dict("records")
        ]
        for row in joints:
            row["joint"] = int(row["joint"]) if row["joint"].isdigit() else row["joint"]
            for k, v in row.items():
                if hasattr(v, "item"):
                    row[k] = v.item()  # numpy scalar -> exact Python number
        return {
            "dof": self.dof,
            "form": self.form,
            "add_cost": self.add_cost,
            "mul_cost": self.mul_cost,
            "control_law": self.control_law,
            "joints": joints,
            "totals": {k: v for k, v in self.totals().items() if k != "joint"},
            **self.summary(),
            "notes": list(self.notes),
        }


def _ratio(a: Real, b: Real) -> float:
    return float("nan") if b == 0 else float(a / b)


def analyze(dof: int, form: str = "tree", add_cost: Real = 1, mul_cost: Real = 4,
            control_law: bool = False) -> AnalysisResult:
    """Count the operations of every controller of `form` for the planar `dof`-R arm.

    Parameters
    ----------
    dof : int
        Degrees of freedom, 1..MAX_DOF.
    form : str
        One of `opcount.forms.FORMS`.
    add_cost, mul_cost : float
        Cost of one addition and one multiplication (the paper: 1 and 4).
    control_law : bool
        Count the model-based control law of Eq. 4 (commanded accelerations
        included) instead of the inverse dynamics alone.

    Examples
    --------
    >>> r = analyze(3, form="paper")
    >>> [(c.ops.adds, c.ops.mults) for c in r.controllers]
    [(64, 104), (50, 78), (14, 22)]
    """
    dof = check_dof(dof)
    try:
        check_form(form)
    except ValueError as exc:
        raise InvalidInputError(str(exc)) from None
    add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
    controllers = tuple(controller_counts(dof, form, control_law))
    shared = controller_counts(dof, "central", control_law)[0]
    notes = (FORM_NOTES[form],) if form in FORM_NOTES else ()
    return AnalysisResult(dof, form, add_cost, mul_cost, controllers, shared, control_law, notes)
