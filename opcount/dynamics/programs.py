"""The forms opcount knows, and the derived program behind each.

A form (see `opcount.counting.forms`) says which controller evaluates what; all of them
evaluate quantities of one Newton-Euler program: the correct recursion, or for the paper's
forms its published (incomplete) moment balance. Picking that program is a dynamics
question, so it lives here, where the evaluator can use it too.
"""

from __future__ import annotations

from ..errors import InvalidInputError
from .newton_euler import derive_program
from .program import Program

__all__ = ["FORMS", "PAPER_FORMS", "check_form", "form_program"]

FORMS = ("tree", "paper", "paper-terms", "cse", "central", "recursive")
PAPER_FORMS = ("paper", "paper-terms")


def check_form(form: str) -> str:
    if form not in FORMS:
        raise InvalidInputError(f"unknown form {form!r}; choose from {', '.join(FORMS)}")
    return form


def form_program(dof: int, form: str, control_law: bool = False) -> Program:
    """The derived program whose quantities the controllers of `form` evaluate."""
    check_form(form)
    return derive_program(dof, "paper" if form in PAPER_FORMS else "correct", control_law)
