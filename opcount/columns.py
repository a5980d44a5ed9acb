"""What each result column means: a short header, its unit and a one-line description.

Every exporter reads this one table, so a column carries the same unit in a terminal table,
Markdown, LaTeX, CSV headers and the JSON ``units`` block. Units:

* ``"s"``: seconds (tables show ms, µs or ns when that reads better; CSV and JSON stay in s);
* ``"ms"``, ``"rad"``: as named;
* ``"cost units"``: add_cost x adds + mul_cost x mults (one cost unit takes --time-per-unit seconds);
* ``"count"``: a number of operations, messages or controllers; ``"1"``: a ratio.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["COST", "Column", "COLUMNS", "column", "unit_of", "units_for", "csv_header", "TIME_SCALES", "time_scale"]


@dataclass(frozen=True)
class Column:
    short: str  # header in a table (plain text, may hold Greek letters)
    unit: str | None  # None: text
    description: str
    latex: str | None = None  # header in LaTeX (math); default: `short`, escaped


COST = "cost units"
_C = Column
COLUMNS: dict[str, Column] = {
    "joint": _C("joint", None, "joint controller K_i (central: the one central controller)"),
    "N": _C("N", "count", "degrees of freedom"),
    "form": _C("form", None, "what each controller evaluates (README, Forms)"),
    "controllers": _C("ctrl", "count", "number of controllers"),
    "adds": _C("adds", "count", "additions and subtractions"),
    "mults": _C("mults", "count", "multiplications"),
    "divs": _C("divs", "count", "divisions"),
    "trig": _C("trig", "count", "sines and cosines (inputs s_i, c_i: not charged)"),
    "n_arith": _C("N_arith", "count", "adds + mults over all controllers (the paper's N_Arith)", r"$N_\mathrm{Arith}$"),
    "add_cost": _C("add cost", COST, "add_cost x adds"),
    "mult_cost": _C("mult cost", COST, "mul_cost x (mults + divs)"),
    "total_cost": _C("C_T", COST, "cost of the controller, C_Ti", r"$C_{T}$"),
    "cost": _C("cost", COST, "cost of the controller's own computation"),
    "centralized_cost": _C("C_Tc", COST, "sum of the joint costs (the paper's centralized cost)",
                           r"$C_{Tc}$"),
    "max_joint_cost": _C("max C_T", COST, "largest joint cost, max_i C_Ti", r"$\max C_{T}$"),
    "max_controller_cost": _C("max C_T", COST, "largest controller cost", r"$\max C_{T}$"),
    "eta_d": _C("η_d", "1", "distribution effectiveness C_Tc / (N max C_T) (Eq. 6)", r"$\eta_d$"),
    "speedup": _C("speedup", "1", "C_Tc / max C_T"),
    "shared_central_cost": _C("C_Tc sh", COST, "cost of one central controller that shares work",
                              r"$C_{Tc}^\mathrm{sh}$"),
    "eta_d_shared": _C("η_d sh", "1", "η_d with the sharing central cost", r"$\eta_d^\mathrm{sh}$"),
    "speedup_shared": _C("speedup sh", "1", "sharing central cost / max C_T", r"speedup$^\mathrm{sh}$"),
    "latency": _C("latency", "s", "state sampled to last torque applied"),
    "period": _C("period", "s", "pipelined period: the busiest processor or link"),
    "bottleneck": _C("bottleneck", None, "the resource that sets the period"),
    "rounds": _C("rounds", "count", "message rounds on the critical path"),
    "critical_compute": _C("crit comp", COST, "computation on the critical path"),
    "scalars_per_cycle": _C("scalars", "count", "scalars sent per control cycle"),
    "messages_per_cycle": _C("msgs", "count", "messages sent per control cycle"),
    "correct": _C("correct", None, "whether the form computes the right torques"),
    "controller": _C("controller", None, "which controller ran"),
    "ts_ms": _C("T_s", "ms", "sampling period", r"$T_s$"),
    "td_ms": _C("T_d", "ms", "computation delay: sample to torque", r"$T_d$"),
    "rms_error": _C("RMS err", "rad", "RMS tracking error q_des - q"),
    "max_error": _C("max err", "rad", "largest tracking error |q_des - q|"),
    "status": _C("status", None, "ok, or diverged (error beyond --divergence-limit)"),
    "time_per_unit": _C("time/unit", "s", "seconds per cost unit"),
    "set": _C("set", None, "fit: N the model was fitted on; held-out: N it predicts"),
    "actual": _C("actual", "count", "the counted value"),
    "function": _C("function", None, "generated C function"),
    "control_adds": _C("law adds", "count", "additions of the control law (Eq. 4)"),
    "control_mults": _C("law mults", "count", "multiplications of the control law (Eq. 4)"),
    "term": _C("term", None, "repeated subexpression"),
    "expression": _C("expression", None, "what it stands for"),
    "table3": _C("Table 3", None, "the paper's Table 3 name for the term"),
    "quantity": _C("quantity", None, "figure (rows)"),
    "hop_latency": _C("hop", "s", "seconds per message per hop"),
}

_MODEL = re.compile(r"^(poly\d+|exp)(_rel_err|_ratio)?$")
_JOINT = re.compile(r"^joint_(\d+)$")


def column(name: str) -> Column:
    """The description of column `name`; names not in `COLUMNS` (fit models, per-joint
    columns) are derived from their pattern, anything else is shown as is."""
    name = str(name)
    if name in COLUMNS:
        return COLUMNS[name]
    if m := _MODEL.match(name):
        model, part = m.groups()
        if part == "_rel_err":
            return Column(f"{model} err", "1", f"{model}: |predicted - actual| / actual")
        if part == "_ratio":
            return Column(f"{model} a/p", "1", f"{model}: actual / predicted (> 1: predicts too few)")
        return Column(model, "count", f"{model}: the model's prediction")
    if m := _JOINT.match(name):
        return Column(f"K{m.group(1)}", "count", f"uses of the term in joint controller K{m.group(1)}")
    return Column(name, None, "")


def unit_of(name: str) -> str | None:
    return column(name).unit


def units_for(names) -> dict[str, str]:
    """The JSON ``units`` block: column or key name -> unit, for every name with a unit."""
    return {str(n): u for n in names if (u := unit_of(n)) is not None}


def csv_header(name: str) -> str:
    """CSV header: the name with its unit in brackets, e.g. ``latency [s]`` (counts and ratios bare)."""
    unit = unit_of(name)
    return f"{name} [{unit}]" if unit not in (None, "count", "1") else str(name)


#: Display units for a column in seconds: (name, factor).
TIME_SCALES = (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6), ("ns", 1e-9))


def time_scale(values) -> tuple[str, float]:
    """The display unit for seconds: the largest in which the column's largest value is >= 1."""
    top = max((abs(float(v)) for v in values if _finite(v)), default=0.0)
    for name, factor in TIME_SCALES:
        if top >= factor:
            return name, factor
    return ("s", 1.0) if top == 0 else TIME_SCALES[-1]


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
