"""Every form side by side: per-joint costs, max joint cost, centralized costs, eta_d, speed-ups."""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import pandas as pd

from ..counting.forms import CHAIN_FORMS, FORMS
from ..errors import InvalidInputError
from ..model.chain import Chain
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

    @property
    def header(self) -> str:
        return self.results[0].header

    def to_dict(self) -> dict:
        model = self.results[0].model
        return {
            "dof": self.dof,
            **({"model": model.to_dict()} if self.results[0].is_chain else {}),
            "add_cost": self.add_cost,
            "mul_cost": self.mul_cost,
            "forms": {r.form: r.to_dict() for r in self.results},
        }

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(n for r in self.results for n in r.notes))


def compare_forms(dof, forms=None, add_cost: Real = 1, mul_cost: Real = 4,
                  control_law: bool = False, **chain_options) -> Comparison:
    """`analyze` every form in `forms` for the same arm (an int: the planar arm; or a `Chain`,
    with `analyze`'s chain keywords) and cost weights. Default forms: all of them for the
    planar arm, `CHAIN_FORMS` for a chain."""
    if forms is None:
        forms = CHAIN_FORMS if isinstance(dof, Chain) else FORMS
    forms = (forms,) if isinstance(forms, str) else tuple(forms)
    if not forms:
        raise InvalidInputError("no forms to compare")
    results = tuple(analyze(dof, f, add_cost, mul_cost, control_law, **chain_options) for f in forms)
    return Comparison(results[0].dof, results[0].add_cost, results[0].mul_cost, results)
