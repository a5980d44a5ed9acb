"""What each result column means: a short header, its unit and a one-line description.

Every exporter reads this one table, so a column carries the same unit in a terminal table,
Markdown, LaTeX, CSV headers and the JSON ``units`` block. Units:

* ``"s"``: seconds (tables show ms, µs or ns when that reads better; CSV and JSON stay in s);
* ``"ms"``, ``"rad"``: as named;
* ``"cost units"``: add_cost x adds + mul_cost x mults (one cost unit takes --time-per-unit seconds);
* ``"count"``: a number of operations, messages or controllers; ``"1"``: a ratio.

Precision: each quantity prints with one number of decimals in every table, Markdown and LaTeX
(`Column.decimals`; counts and costs that are whole numbers print as integers), never in
scientific notation. Times are the exception that keeps the rule: every time of one table is
shown in one unit chosen from the table's range (`table_time_format`), with one number of
decimals, and its header names the unit. CSV and JSON keep full precision in SI units.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["COST", "Column", "COLUMNS", "DECIMALS", "column", "unit_of", "units_for", "csv_header", "TIME_SCALES",
           "time_scale", "SCALES", "scaled_quantity", "to_base", "table_scale", "table_time_format"]


@dataclass(frozen=True)
class Column:
    short: str  # header in a table (plain text, may hold Greek letters)
    unit: str | None  # None: text
    description: str
    latex: str | None = None  # header in LaTeX (math); default: `short`, escaped
    decimals: int | None = None  # None: the unit's (`DECIMALS`); times: the table's
    own_scale: bool = False  # a time that is not one of the table's times (seconds per cost unit)
    identifier: bool = False  # names a row (joint 1, link 2): a label even when it is a number

    @property
    def places(self) -> int | None:
        """Decimals shown (None for text and for a table's times, which the table decides)."""
        return self.decimals if self.decimals is not None else DECIMALS.get(self.unit)

    @property
    def whole(self) -> bool:
        """Whole-valued cells print as integers (counts, costs, row numbers), not as 3.00;
        a ratio keeps its places (η_d 1.0000)."""
        return self.unit != "1"


#: Decimals per unit, when a column does not name its own.
DECIMALS = {"count": 1, "cost units": 2, "1": 3, "cost units per operation": 2}


COST = "cost units"
_C = Column
COLUMNS: dict[str, Column] = {
    "joint": _C("joint", None, "joint controller K_i (central: the one central controller)", identifier=True),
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
    "eta_d": _C("η_d", "1", "distribution effectiveness C_Tc / (N max C_T) (Eq. 6)", r"$\eta_d$", 4),
    "speedup": _C("speedup", "1", "C_Tc / max C_T", None, 3),
    "shared_central_cost": _C("C_Tc sh", COST, "cost of one central controller that shares work",
                              r"$C_{Tc}^\mathrm{sh}$"),
    "eta_d_shared": _C("η_d sh", "1", "η_d with the sharing central cost", r"$\eta_d^\mathrm{sh}$", 4),
    "speedup_shared": _C("speedup sh", "1", "sharing central cost / max C_T", r"speedup$^\mathrm{sh}$", 3),
    "latency": _C("latency", "s", "state sampled to last torque applied"),
    "period": _C("period", "s", "pipelined period: the busiest processor or link"),
    "bottleneck": _C("bottleneck", None, "the resource that sets the period: K_i (controller i's processor), "
                                         "K_i->K_j (one direction of a link) or bus"),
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
    "time_per_unit": _C("time/unit", "s", "seconds per cost unit", own_scale=True),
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
    "per_scalar": _C("per scalar", "s", "seconds per scalar of a message", own_scale=True),
    # Metadata: the keys of the JSON documents and of the key/value block under a table.
    "dof": _C("N", "count", "degrees of freedom"),
    "mul_cost": _C("mul cost", COST, "cost of one multiplication or division (--mul-cost)"),
    "control_law": _C("control law", None, "whether the control law of Eq. 4 is counted (--control-law)"),
    "topology": _C("topology", None, "how the controllers are linked: chain or bus"),
    "best_latency": _C("best latency", None, "the scheme with the lowest latency (correct forms only)"),
    "best_period": _C("best period", None, "the scheme with the shortest period (correct forms only)"),
    "duration": _C("duration", "s", "simulated time", own_scale=True),
    "accounting": _C("accounting", None, "paper: the paper's counts set T_d; honest: opcount's"),
    "plant": _C("plant", None, "how the arm itself is integrated"),
    "controllers_run_as": _C("run as", None, "generated C (compiled) or Python"),
    "ts": _C("T_s", "s", "sampling period (T_d: sampled every T_d)"),
    "td": _C("T_d", "s", "computation delay"),
    "backend": _C("backend", None, "c: the generated C ran; python: the Python law"),
    "cost_basis": _C("cost basis", None, "which counts set the delay"),
    "samples": _C("samples", "count", "control samples taken"),
    "diverged": _C("diverged", None, "when and why the run diverged (null: it did not)"),
    "rms_error_all": _C("RMS err", "rad", "RMS tracking error over all joints"),
    "wall_time": _C("wall", "s", "wall-clock time of the run", own_scale=True),
    "plant_step": _C("plant step", "s", "largest integration step", own_scale=True),
    "degree": _C("degree", "count", "polynomial degree of the fit"),
    "label": _C("label", None, "the form a fit belongs to"),
    "best": _C("best", None, "the model with the smallest held-out miss"),
    "name": _C("name", None, "a torque or program quantity"),
    "description": _C("description", None, "what the quantity is"),
    "link": _C("link", None, "the link a quantity belongs to; for a message, the link i-j between K_i and K_j",
               identifier=True),
    "order": _C("#", None, "the message's place in the cycle's send order", identifier=True),
    "direction": _C("direction", None, "to tip (K_i to K_i+1), to base (K_i+1 to K_i), or broadcast on a bus"),
    "from": _C("from", None, "the sending controller"),
    "to": _C("to", None, "the receiving controller"),
    "sweep": _C("sweep", None, "forward, backward (the recursive split), state (gathered), torques (sent back)"),
    "scalars": _C("scalars", "count", "scalars the message carries"),
    "carries": _C("carries", None, "the scalars sent (opcount derive --key lists the symbols, "
                                   "opcount derive --program says what each is)"),
    "forms": _C("forms", None, "the forms compared"),
    "symbols": _C("symbols", None, "what each symbol of the expressions means"),
    "inlined": _C("inlined", None, "the term written out"),
    "latex": _C("latex", None, "the term in LaTeX"),
    "table3_row": _C("Table 3 row", None, "the paper's Table 3 row of the term"),
}

#: The balanced schedules' summary keys (compare with --time-per-unit): objective period or latency.
for _objective in ("period", "latency"):
    COLUMNS[f"balanced_{_objective}_strategy"] = _C("strategy", None, "how the schedule was found: "
                                                    "sweep/recursive-start or sweep/balanced-start (cuts of the "
                                                    "recursive split moved one at a time, from the split or from "
                                                    "even loads), list/w=K (list scheduling, K quantities "
                                                    "looked ahead)")
    COLUMNS[f"balanced_{_objective}_lower_bound"] = _C("lower bound", "s", f"no schedule has a shorter {_objective}")
    COLUMNS[f"balanced_{_objective}_bound_from"] = _C("bound from", None, "how the lower bound was proved: "
                                                      "optimal (the MILP solved), bound only (the solver's best "
                                                      "bound when it stopped), simple bound (1/N of the work, "
                                                      "or one message per link, whichever is larger), not "
                                                      "computed")
    COLUMNS[f"balanced_{_objective}_gap"] = _C("gap", "s", f"{_objective} minus the lower bound")
    COLUMNS[f"balanced_{_objective}_heuristic_gap"] = _C("heuristic gap", "s",
                                                         f"the heuristic's {_objective} minus the lower bound")

_MODEL = re.compile(r"^(poly\d+|exp)(_rel_err|_ratio)?$")
# The fit summary's keys: "[form ]model[ what]" (sweep --fit puts the form first).
_FIT_KEY = re.compile(r"^(?:\S+ )?(poly\d+|exp)( method| R\^2 \(fit set\)| held-out mean rel\. error"
                      r"| held-out geo-mean miss| held-out worst miss)?$")
_FIT_BEST = re.compile(r"^(?:\S+ )?best (extrapolating model|chosen by)$")
_SWEEP = re.compile(r"^sweep (forward|backward|state|torques)$")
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
            return Column(f"{model} err", "1", f"{model}: |predicted - actual| / actual", decimals=4)
        if part == "_ratio":
            return Column(f"{model} a/p", "1", f"{model}: actual / predicted (> 1: predicts too few)", decimals=2)
        return Column(model, "count", f"{model}: the model's prediction")
    if m := _FIT_KEY.match(name):
        model, part = m.groups()
        if part == " held-out mean rel. error":
            return Column(name, "1", f"{model}: mean |predicted - actual| / actual over the held-out N", decimals=4)
        if part == " R^2 (fit set)":  # printed by the fit itself, 6 significant digits
            return Column(name, "1", "coefficient of determination on the fitted N", decimals=6)
        return Column(name, None, {None: f"{model}: the fitted formula", " method": "how it was fitted",
                                   " held-out geo-mean miss": "geometric mean of max(a/p, p/a) over the held-out N",
                                   " held-out worst miss": "largest max(a/p, p/a) and its N"}[part])
    if m := _SWEEP.match(name):
        return Column(name, None, f"what the {m.group(1)} messages are")
    if m := _FIT_BEST.match(name):
        return Column(name, None, "the model with the smallest held-out geo-mean miss")
    if m := _JOINT.match(name):
        return Column(f"K{m.group(1)}", "count", f"uses of the term in joint controller K{m.group(1)}")
    return Column(name, None, "")


def unit_of(name: str) -> str | None:
    return column(name).unit


def units_for(names) -> dict[str, str]:
    """The JSON ``units`` block: column or key name -> unit, for every name with a unit."""
    return {str(n): u for n in names if (u := unit_of(n)) is not None}


def csv_header(name: str) -> str:
    """CSV header: the name with its unit in brackets, e.g. ``latency [s]`` (counts and ratios
    bare, and a name that ends in its unit, ``td_ms``, not named twice)."""
    unit = unit_of(name)
    if unit in (None, "count", "1") or str(name).endswith(f"_{unit}"):
        return str(name)
    return f"{name} [{unit}]"


#: Display units for a column in seconds: (name, factor).
TIME_SCALES = (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6), ("ns", 1e-9))
#: Quantities a table shows in one unit chosen from its range: base unit -> its display units.
SCALES = {"s": TIME_SCALES, "rad": (("rad", 1.0), ("mrad", 1e-3), ("µrad", 1e-6), ("nrad", 1e-9))}
_TO_BASE = {"s": ("s", 1.0), "ms": ("s", 1e-3), "rad": ("rad", 1.0)}


def time_scale(values) -> tuple[str, float]:
    """The display unit for seconds: the largest in which the column's largest value is >= 1."""
    top = max((abs(float(v)) for v in values if _finite(v)), default=0.0)
    for name, factor in TIME_SCALES:
        if top >= factor:
            return name, factor
    return ("s", 1.0) if top == 0 else TIME_SCALES[-1]


def scaled_quantity(name: str) -> str | None:
    """"s" or "rad" for a column whose values share the table's one unit of that quantity
    (times and angles), None otherwise (seconds per cost unit keep their own)."""
    c = column(name)
    return None if c.own_scale or c.unit not in _TO_BASE else _TO_BASE[c.unit][0]


def to_base(name: str, value):
    """A value of column `name` in its base unit (a ``*_ms`` column holds milliseconds)."""
    return value * _TO_BASE[column(name).unit][1] if _finite(value) else value


def table_scale(base: str, values) -> tuple[str, float, int]:
    """One unit and one number of decimals for every value of quantity `base` in a table: the
    largest unit in which the smallest nonzero value is >= 0.1 (so none reads 0.000), unless the
    largest would then pass 10^6; decimals to show 4 significant digits of the smallest, at
    most 3."""
    scales = SCALES[base]
    values = [abs(float(v)) for v in values if _finite(v) and v]
    if not values:
        return scales[0][0], 1.0, 0
    low, top = min(values), max(values)
    at = next((i for i, (_, factor) in enumerate(scales) if low >= 0.1 * factor), len(scales) - 1)
    while at > 0 and top / scales[at][1] >= 1e6:
        at -= 1
    unit, factor = scales[at]
    decimals = max(0, min(3, 3 - math.floor(math.log10(max(low / factor, 1e-300)))))
    return unit, factor, decimals


def table_time_format(seconds) -> tuple[str, float, int]:
    return table_scale("s", seconds)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
