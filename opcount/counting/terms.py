"""Repeated-term report: the quantities that occur more than once in the inlined torques.

A term is listed when its occurrences over all joints' trees add up to two or more
(the paper's Table 3 lists l3 omega3^2 with counts 1, 1, 0).

The paper's Table 3 lists six such terms for the 3R arm (link 1's tip acceleration
components with gravity, and l_i omega_i^2, l_i alpha_i for links 2 and 3). Here every
named quantity of the derived program is a candidate; its occurrence count in
joint j's tree is the number of paths from tau_j to it, propagated, never expanded.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..dynamics.newton_euler import paper_terms
from ..dynamics.programs import PAPER_FORMS
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError
from ..model.arm import check_dof
from ..model.chain import Chain
from .forms import FORM_NOTES, check_form, form_program
from .ops import count_ops, occurrences, tree_counts

__all__ = ["RepeatedTerm", "TermsReport", "repeated_terms", "chain_repeated_terms", "MAX_INLINED_TERM_OPS"]

#: A term is printed fully inlined while its tree has at most this many operations;
#: beyond, it is printed in terms of other named quantities.
MAX_INLINED_TERM_OPS = 24


@dataclass(frozen=True)
class RepeatedTerm:
    name: str
    expression: sp.Expr  # inlined if small, else the quantity's own definition
    inlined: bool
    link: int
    counts: tuple[int, ...]  # occurrences in joint 1..N
    table3_row: int | None  # the paper's Table 3 row, for the paper's six 3R terms


@dataclass(frozen=True)
class TermsReport:
    dof: int
    form: str
    terms: tuple[RepeatedTerm, ...]
    notes: tuple[str, ...] = ()

    def to_pandas(self, latex: bool = False, progress=None):
        """One row per term; `progress(iterable, total, description)` may wrap the printing
        (seconds at N = 200)."""
        show = sp.latex if latex else sp.sstr
        rows = []
        for t in (progress or _identity)(self.terms, len(self.terms), "printing terms"):
            row = {"term": t.name, "expression": show(t.expression), "table3": t.table3_row or ""}
            row.update({f"joint_{j}": k for j, k in enumerate(t.counts, start=1)})
            rows.append(row)
        columns = ["term", "expression", "table3", *[f"joint_{j}" for j in range(1, self.dof + 1)]]
        import pandas as pd

        return pd.DataFrame(rows, columns=columns)

    def to_dict(self) -> dict:
        return {
            "dof": self.dof,
            "form": self.form,
            "terms": [
                {"term": t.name, "expression": sp.sstr(t.expression), "latex": sp.latex(t.expression),
                 "inlined": t.inlined, "link": t.link, "table3_row": t.table3_row, "counts": list(t.counts)}
                for t in self.terms
            ],
            "notes": list(self.notes),
        }


# The paper's Table 3 order (its row 5 prints l2 where l3 is meant).
_TABLE3 = {"a1x": 1, "a1y": 2, "cent_2": 3, "tang_2": 4, "tang_3": 5, "cent_3": 6}


def _identity(iterable, total, description):
    return iterable


def repeated_terms(dof: int, form: str = "paper", progress=None) -> TermsReport:
    """Quantities occurring more than once in the joints' inlined torques under `form`.

    Only quantities that cost at least one operation of their own are listed; for
    ``paper-terms`` the counts are those of the ``paper`` trees the terms were taken from.
    `progress(iterable, total, description)`, if given, wraps the loops (the CLI's progress bar).
    """
    dof = check_dof(dof)
    check_form(form)
    tree_form = "tree" if form in _SHARING_FORMS else form
    program = form_program(dof, tree_form)
    marked = paper_terms(program) if dof == 3 and tree_form in ("paper", "paper-terms") else frozenset()
    notes = (FORM_NOTES[tree_form],) if tree_form in FORM_NOTES else ()
    return _terms_of(program, form, tree_form, progress, marked, notes, f"the {dof}R arm")


def chain_repeated_terms(chain: Chain, form: str = "tree", progress=None, *, numeric_inertia: bool = False,
                         symbolic_geometry: bool = False, snap: float = 1e-9) -> TermsReport:
    """`repeated_terms` for a serial chain: the quantities of its spatial Newton-Euler program
    that occur more than once in the inlined torques (forms ``tree``, ``cse``, ``central`` and
    ``recursive`` all list the tree's repetitions; the paper's forms are the planar arm's)."""
    check_form(form)
    if form in PAPER_FORMS:
        raise InvalidInputError(f"form {form!r} is the paper's planar arm only; with a chain use tree, cse, "
                                "central or recursive")
    program = derive_chain(chain, numeric_inertia=numeric_inertia, symbolic_geometry=symbolic_geometry,
                           snap=snap).program
    return _terms_of(program, form, "tree", progress, frozenset(), (), chain.label)


_SHARING_FORMS = ("cse", "central", "recursive")


def _terms_of(program, asked: str, form: str, progress, marked, notes, what: str) -> TermsReport:
    """The repeated-terms report of `program`'s inlined torques (`form` names them, `asked` is the
    form the user asked for)."""
    dof = program.dof
    wrap = progress or _identity
    per_joint = [occurrences(program, tau) for tau in wrap(program.outputs, dof, "counting occurrences")]
    sizes = tree_counts(program)
    terms = []
    for qty in wrap(program.quantities, len(program.quantities), "finding repeated terms"):
        own = count_ops(qty.expr)
        if own.arith == 0:
            continue
        counts = tuple(occ.get(qty.symbol, 0) for occ in per_joint)
        if sum(counts) < 2:  # computed once in all: nothing to eliminate
            continue
        small = sizes[qty.symbol].arith <= MAX_INLINED_TERM_OPS
        terms.append(RepeatedTerm(
            name=qty.name,
            expression=program.inline(qty.symbol) if small else qty.expr,
            inlined=small,
            link=qty.link,
            counts=counts,
            table3_row=_TABLE3.get(qty.name) if qty.symbol in marked else None,
        ))
    if asked != form:
        notes += (f"form '{asked}' evaluates the correct torques with each quantity once: the repetitions "
                  f"it removes are those of the inlined 'tree' torques, listed here",)
    if not terms:
        notes += (f"no subexpression occurs twice in the inlined torques of {what}: nothing to eliminate",)
    return TermsReport(dof, form, tuple(terms), notes)
