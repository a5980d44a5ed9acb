"""Sweeps over degrees of freedom: one `analyze` per (N, form), gathered into one table.

The paper's Table 2 is the ``paper`` form swept over N = 2..6; its Fig. 3 is the
``n_arith`` and ``centralized_cost`` columns of such a sweep. Everything here is
computed by `opcount.analysis.analyze`; this module only chooses the N and forms,
collects the results and lays them out.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from numbers import Real

import pandas as pd

from ..arguments import flag, items, naming, optional_callable, text, whole
from ..counting.forms import CHAIN_FORMS, FORM_NOTES, FORMS, PAPER_FORMS
from ..errors import InvalidInputError, shown
from ..model.arm import MAX_DOF, check_dof
from ..model.families import FAMILIES, family_chain
from .analyze import AnalysisResult, analyze, check_cost_weight, check_cost_weights

__all__ = ["format_dofs", "SweepResult", "sweep", "parse_dof_range", "check_forms", "SWEEP_COLUMNS", "QUANTITIES"]

#: Columns of `SweepResult.to_pandas`, in order.
SWEEP_COLUMNS = (
    "N", "form", "controllers", "adds", "mults", "n_arith", "centralized_cost", "max_joint_cost",
    "eta_d", "speedup", "shared_central_cost", "eta_d_shared", "speedup_shared",
)

#: What a fit or plot may take as its y values: sweep column -> label used in formulas.
QUANTITIES = {"n_arith": "N_Arith", "cost": "C_Tc"}
_QUANTITY_COLUMN = {"n_arith": "n_arith", "cost": "centralized_cost"}

# ASCII digits, at most 6 of them: \d takes other scripts' digits, and int() refuses > 4300 digits.
_RANGE = re.compile(r"^\s*([+-]?[0-9]{1,6})\s*\.\.\s*([+-]?[0-9]{1,6})\s*$")
_SINGLE = re.compile(r"^\s*([+-]?[0-9]{1,6})\s*$")


def _check_n(n: int, text: str) -> int:
    if not 1 <= n <= MAX_DOF:
        raise InvalidInputError(f"DOF range {text!r}: N must be between 1 and {MAX_DOF}, got {n}")
    return n


def format_dofs(dofs) -> str:
    """The inverse of `parse_dof_range`: ``2..6`` for a run, ``2,4,8`` otherwise, ``2..4,8`` mixed."""
    ns = sorted(set(dofs))
    parts, start = [], 0
    for k in range(1, len(ns) + 1):
        if k == len(ns) or ns[k] != ns[k - 1] + 1:
            run = ns[start:k]
            parts.append(f"{run[0]}..{run[-1]}" if len(run) >= 3 else ",".join(map(str, run)))
            start = k
    return ",".join(parts)


def parse_dof_range(text: str) -> tuple[int, ...]:
    """Parse ``"2..6"``, ``"2,4,8"``, ``"2..4,8"`` or ``"5"`` into sorted distinct N.

    Parameters
    ----------
    text : str
        Comma-separated items, each a whole number or an inclusive ``lo..hi`` range.

    Returns
    -------
    tuple of int
        Ascending, without repeats.

    Raises
    ------
    InvalidInputError
        On a descending range (``6..2``), an N outside 1..MAX_DOF (``0..3``),
        anything not a whole number (``a..b``) or an empty item.

    Examples
    --------
    >>> parse_dof_range("2..4,8")
    (2, 3, 4, 8)
    """
    if not isinstance(text, str):
        raise InvalidInputError(f"text must be a DOF range such as '2..6', got {shown(text)}")
    if not text.strip():
        raise InvalidInputError("DOF range is empty; give e.g. 2..6, 2,4,8 or 5")
    values: set[int] = set()
    for item in text.split(","):
        if m := _RANGE.match(item):
            lo, hi = int(m.group(1)), int(m.group(2))
            if lo > hi:
                raise InvalidInputError(f"DOF range {item.strip()!r} is descending; write {hi}..{lo}")
            values.update(range(_check_n(lo, item.strip()), _check_n(hi, item.strip()) + 1))
        elif m := _SINGLE.match(item):
            values.add(_check_n(int(m.group(1)), item.strip()))
        else:
            raise InvalidInputError(
                f"DOF range item {shown(item.strip())} is not a whole number or a range lo..hi (e.g. 2..6, 2,4,8)"
            )
    return tuple(sorted(values))


def check_forms(forms: str | Iterable[str]) -> tuple[str, ...]:
    """Distinct forms in the order given; ``"all"`` means every form in `opcount.forms.FORMS`."""
    if not isinstance(forms, str) and (isinstance(forms, bytes) or not hasattr(forms, "__iter__")):
        raise InvalidInputError(f"forms must be a form name or a sequence of them, got {shown(forms)}")
    forms = (forms,) if isinstance(forms, str) else tuple(forms)
    if not forms:
        raise InvalidInputError("no form given")
    out: list[str] = []
    for form in forms:
        if not isinstance(form, str):
            raise InvalidInputError(f"a form is a name such as 'tree', got {shown(form)}")
        expanded = FORMS if form == "all" else (form,)
        for f in expanded:
            if f not in FORMS:
                raise InvalidInputError(f"unknown form {f!r}; choose from {', '.join(FORMS)} or all")
            if f not in out:
                out.append(f)
    return tuple(out)


def _identity(iterable, total, description):  # the default `progress`: no bar
    return iterable


@dataclass(frozen=True)
class SweepResult:
    """`analyze` results for every (N, form) of a sweep.

    Attributes
    ----------
    dofs : tuple of int
        Ascending N.
    forms : tuple of str
    results : tuple of AnalysisResult
        Ordered by N, then by form in the order of `forms`.
    """

    dofs: tuple[int, ...]
    forms: tuple[str, ...]
    add_cost: Real
    mul_cost: Real
    control_law: bool
    results: tuple[AnalysisResult, ...]
    family: str | None = None  # a `opcount.model.families` name, or None for the planar arm

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "dofs", tuple(whole("SweepResult dofs: each N", n, minimum=1)
                                 for n in items("SweepResult dofs", self.dofs)))
        forms = items("SweepResult forms", self.forms)
        for form in forms:
            text("SweepResult forms: each form", form)
        set_(self, "forms", forms)
        set_(self, "add_cost", check_cost_weight("SweepResult add_cost", self.add_cost))
        set_(self, "mul_cost", check_cost_weight("SweepResult mul_cost", self.mul_cost))
        set_(self, "control_law", flag("SweepResult control_law", self.control_law))
        results = items("SweepResult results", self.results)
        if not all(isinstance(r, AnalysisResult) for r in results):
            raise InvalidInputError(f"SweepResult results must be AnalysisResult objects, got {shown(self.results)}")
        set_(self, "results", results)
        text("SweepResult family", self.family, optional=True)

    @property
    def notes(self) -> tuple[str, ...]:
        """Each form's warning once (e.g. that ``paper`` torques are wrong for N >= 3)."""
        return tuple(FORM_NOTES[f] for f in self.forms if f in FORM_NOTES)

    def result(self, dof: int, form: str) -> AnalysisResult:
        """The `analyze` result of one (N, form)."""
        for r in self.results:
            if r.dof == dof and r.form == form:
                return r
        raise KeyError((dof, form))

    def values(self, form: str, quantity: str) -> tuple[tuple[int, ...], tuple[Real, ...]]:
        """(N, y) of one form, y exact: ``quantity`` is a `SWEEP_COLUMNS` name or a `QUANTITIES` key."""
        column = _QUANTITY_COLUMN.get(quantity, quantity)
        if column not in SWEEP_COLUMNS[2:]:
            raise InvalidInputError(f"unknown quantity {quantity!r}; choose from {', '.join(QUANTITIES)}")
        rows = [_row(r) for r in self.results if r.form == form]
        return tuple(row["N"] for row in rows), tuple(row[column] for row in rows)

    def to_pandas(self) -> pd.DataFrame:
        """One row per (N, form), columns `SWEEP_COLUMNS`; counts are exact Python ints
        (object dtype once they pass 2**63)."""
        frame = pd.DataFrame([_row(r) for r in self.results], columns=list(SWEEP_COLUMNS))
        for col in frame.columns:
            if any(isinstance(v, int) and abs(v) >= 2**63 for v in frame[col]):
                frame[col] = frame[col].astype(object)
        return frame

    def to_dict(self) -> dict:
        """JSON-ready: settings, one object per row (exact ints), notes."""
        return {
            "dofs": list(self.dofs),
            "forms": list(self.forms),
            "add_cost": self.add_cost,
            "mul_cost": self.mul_cost,
            "control_law": self.control_law,
            **({"family": self.family, "model": self.results[0].model.to_dict() | {"name": self.family}}
               if self.family else {}),
            "rows": [_row(r) for r in self.results],
            "notes": list(self.notes),
        }


def _row(r: AnalysisResult) -> dict:
    adds = sum(c.ops.adds for c in r.controllers)
    mults = sum(c.ops.mults for c in r.controllers)
    divs = sum(c.ops.divs for c in r.controllers)
    return {
        "N": r.dof,
        "form": r.form,
        "controllers": len(r.controllers),
        "adds": adds,
        "mults": mults,
        "n_arith": adds + mults + divs,  # divs is 0 for Newton-Euler; counted if ever present
        "centralized_cost": r.centralized_cost,
        "max_joint_cost": r.max_joint_cost,
        "eta_d": r.eta_d,
        "speedup": r.speedup,
        "shared_central_cost": r.shared_central_cost,
        "eta_d_shared": r.eta_d_shared,
        "speedup_shared": r.speedup_shared,
    }


def _analyses(dofs, forms, add_cost, mul_cost, control_law, family=None,
              symbolic_geometry=False) -> Iterator[AnalysisResult]:
    extra = {"symbolic_geometry": True} if symbolic_geometry else {}
    for n in dofs:
        model = n if family is None else family_chain(family, n)
        for form in forms:
            yield analyze(model, form=form, add_cost=add_cost, mul_cost=mul_cost, control_law=control_law, **extra)


def sweep(dofs: Sequence[int] | str, forms: Sequence[str] | str = ("tree",), add_cost: Real = 1,
          mul_cost: Real = 4, control_law: bool = False,
          progress: Callable[[Iterable, int, str], Iterable] | None = None,
          family: str | None = None, symbolic_geometry: bool = False) -> SweepResult:
    """Analyze every (N, form) and collect the results.

    Parameters
    ----------
    dofs : sequence of int or str
        The N to sweep, or a range text for `parse_dof_range` (``"2..6"``).
    forms : sequence of str or str
        Forms from `opcount.forms.FORMS`, or ``"all"``.
    add_cost, mul_cost : float
        Cost of one addition and one multiplication (the paper: 1 and 4).
    control_law : bool
        Count the control law of Eq. 4 instead of the inverse dynamics.
    progress : callable, optional
        ``progress(iterable, total, description)`` wraps the work loop (the CLI
        passes a progress bar); the default shows nothing.
    family : str, optional
        Sweep a generated chain family (`opcount.model.families.FAMILIES`: numeric geometry,
        symbolic inertia) instead of the planar point-mass arm; forms tree, cse, central, recursive.
    symbolic_geometry : bool
        With `family`: lengths, offsets and gravity as symbols.

    Returns
    -------
    SweepResult
        ``.to_pandas()`` is one row per (N, form).

    Examples
    --------
    >>> s = sweep("2..6", "paper")
    >>> [round(e, 2) for e in s.to_pandas()["eta_d"]]
    [0.64, 0.66, 0.69, 0.72, 0.75]
    """
    if isinstance(dofs, str):
        with naming("dofs"):
            dofs = parse_dof_range(dofs)
    elif isinstance(dofs, (bytes, dict)) or not hasattr(dofs, "__iter__"):
        raise InvalidInputError(f"dofs must be a sequence of whole numbers or a range text such as '2..6', "
                                f"got {shown(dofs)}")
    else:
        with naming("dofs"):
            dofs = tuple(sorted({check_dof(n) for n in dofs}))
        if not dofs:
            raise InvalidInputError("no DOF given (dofs is empty)")
    control_law = flag("control_law", control_law)
    symbolic_geometry = flag("symbolic_geometry", symbolic_geometry)
    optional_callable("progress", progress)
    family = text("family", family, optional=True)
    with naming("forms"):
        if family is not None:  # 'all': every form that applies to a chain
            forms = (forms,) if isinstance(forms, str) else items("forms", forms)
            forms = tuple(g for f in forms for g in (CHAIN_FORMS if f == "all" else (f,)))
        forms = check_forms(forms)
    if symbolic_geometry and family is None:
        raise InvalidInputError("symbolic_geometry applies to a family sweep")
    if family is not None:
        if family not in FAMILIES:
            raise InvalidInputError(f"unknown family {family!r}; choose from {', '.join(FAMILIES)}")
        if paper := [f for f in forms if f in PAPER_FORMS]:
            raise InvalidInputError(f"form {paper[0]!r} is the paper's planar arm only; a family sweeps "
                                    f"{', '.join(CHAIN_FORMS)}")
    add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
    wrap = progress or _identity
    total = len(dofs) * len(forms)
    results = tuple(wrap(_analyses(dofs, forms, add_cost, mul_cost, control_law, family, symbolic_geometry),
                         total, "sweep"))
    return SweepResult(dofs, forms, add_cost, mul_cost, control_law, results, family)
