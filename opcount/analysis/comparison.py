"""Every form side by side: per-joint costs, max joint cost, centralized costs, eta_d, speed-ups."""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import pandas as pd

from ..counting.forms import FORMS
from ..errors import InvalidInputError
from .analyze import AnalysisResult, analyze

__all__ = ["Comparison", "compare_forms", "SUMMARY_ROWS"]

SUMMARY_ROWS = (
    "max_joint_cost",
    "centralized_cost",
    "shared_central_cost",
    "eta_d",
    "eta_d_shared",
    "speedup",
    "speedup_shared",
)


@dataclass(frozen=True)
class Comparison:
    dof: int
    add_cost: Real
    mul_cost: Real
    results: tuple[AnalysisResult, ...]

    @property
    def forms(self) -> tuple[str, ...]:
        return tuple(r.form for r in self.results)

    def to_pandas(self) -> pd.DataFrame:
        """Rows: joint costs C_T1..C_TN, then the summary figures; one column per form."""
        index = [f"joint_{j}" for j in range(1, self.dof + 1)] + list(SUMMARY_ROWS)
        columns = {}
        for r in self.results:
            joints = dict(zip((c.label for c in r.controllers), r.joint_costs))
            values = [joints.get(str(j)) for j in range(1, self.dof + 1)]
            values += [r.summary()[key] for key in SUMMARY_ROWS]
            columns[r.form] = values
        frame = pd.DataFrame(columns, index=index, dtype=object)
        frame.index.name = "quantity"
        return frame.reset_index()

    def to_dict(self) -> dict:
        return {
            "dof": self.dof,
            "add_cost": self.add_cost,
            "mul_cost": self.mul_cost,
            "forms": {r.form: r.to_dict() for r in self.results},
        }

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(n for r in self.results for n in r.notes))


def compare_forms(dof: int, forms=FORMS, add_cost: Real = 1, mul_cost: Real = 4,
                  control_law: bool = False) -> Comparison:
    """`analyze` every form in `forms` for the same arm and cost weights."""
    forms = (forms,) if isinstance(forms, str) else tuple(forms)
    if not forms:
        raise InvalidInputError("no forms to compare")
    results = tuple(analyze(dof, f, add_cost, mul_cost, control_law) for f in forms)
    return Comparison(results[0].dof, results[0].add_cost, results[0].mul_cost, results)
