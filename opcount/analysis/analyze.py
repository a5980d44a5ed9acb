"""Per-joint cost analysis of one form: the paper's Table 1 layout, eta_d and speed-ups."""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Real

from ..arguments import choice, flag, instance, items, real, text, whole
from ..counting.forms import (
    FORM_NOTES,
    ControllerCount,
    check_chain_form,
    check_form,
    controller_counts,
    program_counts,
)
from ..counting.ops import weighted_cost
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError, shown
from ..model.arm import check_dof
from ..model.chain import Chain, chain_label
from ..table import Table

__all__ = ["AnalysisResult", "ModelInfo", "analyze", "analyze_chain", "check_cost_weight", "model_info"]


@dataclass(frozen=True)
class ModelInfo:
    """What was analyzed and what of it is symbolic (shown in every report header)."""

    name: str
    dof: int
    kind: str = "planar"  # "planar" (the paper's point-mass arm) or "chain"
    geometry: str = "symbolic"  # "numeric" (snapped, exploited) or "symbolic"
    inertia: str = "point masses"  # "symbolic" (10 per link), "numeric" (baked) or "point masses"
    max_snap: float = 0.0
    snap: float = 0.0

    def __post_init__(self) -> None:
        for name in ("name", "geometry", "inertia"):
            text(f"ModelInfo {name}", getattr(self, name))
        whole("ModelInfo dof", self.dof, minimum=1)
        choice("ModelInfo kind", self.kind, ("planar", "chain"))
        for name in ("max_snap", "snap"):
            real(f"ModelInfo {name}", getattr(self, name), minimum=0)

    @property
    def header(self) -> str:
        if self.kind == "planar":
            return f"{self.dof}R planar arm"
        snapped = f", largest snapped deviation {self.max_snap:.3g} (tol {self.snap:g})" if self.geometry == "numeric" \
            else ""
        return (f"{chain_label(self.name, self.dof)}: geometry {self.geometry}{snapped}, "
                f"inertia {self.inertia}")

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "dof": self.dof, "geometry": self.geometry,
                "inertia": self.inertia, "max_snap": self.max_snap, "snap": self.snap}


def model_info(chain: Chain, numeric_inertia: bool, symbolic_geometry: bool, snap: float,
               max_snap: float) -> ModelInfo:
    return ModelInfo(chain.name, chain.dof, "chain", "symbolic" if symbolic_geometry else "numeric",
                     "numeric (baked from the model)" if numeric_inertia else "symbolic (10 per link)",
                     max_snap, snap)


#: Largest cost weight or time accepted: beyond it products of counts overflow floats.
MAX_WEIGHT = 1e12


def check_cost_weight(name: str, value: Real) -> Real:
    """A finite, non-negative cost weight (at most MAX_WEIGHT); integral floats become ints so
    costs stay exact. A number, not text: the CLI converts its option first
    (`opcount.arguments.number_from_text`)."""
    if isinstance(value, bool) or not isinstance(value, Real):  # True is 1 to float(), never a cost
        raise InvalidInputError(f"{name} must be a number, got {shown(value)}")
    try:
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
    model: ModelInfo | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "dof", whole("AnalysisResult dof", self.dof, minimum=1))
        text("AnalysisResult form", self.form)
        set_(self, "add_cost", check_cost_weight("AnalysisResult add_cost", self.add_cost))
        set_(self, "mul_cost", check_cost_weight("AnalysisResult mul_cost", self.mul_cost))
        controllers = items("AnalysisResult controllers", self.controllers)
        if not controllers or not all(isinstance(c, ControllerCount) for c in controllers):
            raise InvalidInputError(f"AnalysisResult controllers must be a non-empty sequence of ControllerCount, "
                                    f"got {shown(self.controllers)}")
        set_(self, "controllers", controllers)
        instance("AnalysisResult shared_central", self.shared_central, ControllerCount)
        set_(self, "control_law", flag("AnalysisResult control_law", self.control_law))
        notes = items("AnalysisResult notes", self.notes)
        for note in notes:
            text("AnalysisResult notes: each note", note)
        set_(self, "notes", notes)
        if self.model is not None:
            instance("AnalysisResult model", self.model, ModelInfo)

    @property
    def is_chain(self) -> bool:
        return self.model is not None and self.model.kind == "chain"

    @property
    def header(self) -> str:
        """What was analyzed, and what of it is symbolic."""
        return (self.model or ModelInfo("planar", self.dof)).header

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

    def rows(self) -> list[dict]:
        """One record per controller; counts are exact Python ints."""
        return [
            {
                "joint": c.label,
                "adds": c.ops.adds,
                "mults": c.ops.mults,
                "divs": c.ops.divs,
                "trig": c.trig,
                **({"sign": c.sign} if self.is_chain else {}),
                "add_cost": weighted_cost(c.ops.adds, self.add_cost),
                "mult_cost": weighted_cost(c.ops.mults + c.ops.divs, self.mul_cost),
                "total_cost": self.cost_of(c),
            }
            for c in self.controllers
        ]

    def to_pandas(self):
        """One row per controller as a DataFrame; counts are exact Python ints (object dtype when huge)."""
        return Table.from_records(self.rows()).to_pandas()

    def to_table(self) -> Table:
        """`rows` plus the totals row, as an `opcount.table.Table`: what the CLI prints (no pandas)."""
        return Table.from_records([*self.rows(), self.totals()])

    def table(self):
        """`to_table` as a DataFrame of objects."""
        return self.to_table().to_pandas().astype(object)

    def totals(self) -> dict:
        rows = self.rows()
        return {"joint": "total", **{col: sum(r[col] for r in rows) for col in list(rows[0])[1:]}}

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
            {k: row[k] for k in ("joint", "adds", "mults", "divs", "trig", "sign", "add_cost", "mult_cost",
                                 "total_cost") if k in row}
            for row in self.rows()
        ]
        for row in joints:
            row["joint"] = int(row["joint"]) if row["joint"].isdigit() else row["joint"]
        model = {"model": self.model.to_dict()} if self.is_chain else {}
        return {
            "dof": self.dof,
            **model,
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


def analyze(dof, form: str = "tree", add_cost: Real = 1, mul_cost: Real = 4,
            control_law: bool = False, *, numeric_inertia: bool = False, symbolic_geometry: bool = False,
            snap: float = 1e-9) -> AnalysisResult:
    """Count the operations of every controller of `form` for the planar `dof`-R arm, or for a
    general serial `Chain`.

    Parameters
    ----------
    dof : int or Chain
        Degrees of freedom of the planar arm, 1..MAX_DOF; or a `Chain` (then `form` is one of
        tree, cse, central, recursive, and `numeric_inertia`, `symbolic_geometry`, `snap` say
        what is symbolic: see `opcount.dynamics.spatial.derive_chain`).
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
    control_law = flag("control_law", control_law)
    numeric_inertia = flag("numeric_inertia", numeric_inertia)
    symbolic_geometry = flag("symbolic_geometry", symbolic_geometry)
    if isinstance(dof, Chain):
        return analyze_chain(dof, form, add_cost, mul_cost, control_law, numeric_inertia=numeric_inertia,
                             symbolic_geometry=symbolic_geometry, snap=snap)
    if numeric_inertia or symbolic_geometry:
        raise InvalidInputError("numeric_inertia and symbolic_geometry apply to a Chain, not the planar arm")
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


def analyze_chain(chain: Chain, form: str = "central", add_cost: Real = 1, mul_cost: Real = 4,
                  control_law: bool = False, *, numeric_inertia: bool = False, symbolic_geometry: bool = False,
                  snap: float = 1e-9) -> AnalysisResult:
    """`analyze` for a general serial chain (its customized spatial Newton-Euler program)."""
    instance("chain", chain, Chain)
    check_chain_form(form)
    add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
    d = derive_chain(chain, control_law=control_law, numeric_inertia=numeric_inertia,
                     symbolic_geometry=symbolic_geometry, snap=snap)
    controllers = tuple(program_counts(d.program, form, d.sign_inputs))
    shared = controllers[0] if form == "central" else program_counts(d.program, "central", d.sign_inputs)[0]
    info = model_info(chain, numeric_inertia, symbolic_geometry, snap, d.max_snap)
    # The model line leads the notes, so every export (Markdown, CSV, LaTeX, JSON) carries it.
    return AnalysisResult(chain.dof, form, add_cost, mul_cost, controllers, shared, control_law,
                          (f"model: {info.header}", *chain.notes), info)
