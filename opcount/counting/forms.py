"""Forms: what expression each controller evaluates, and what it costs.

* ``tree``: joint i evaluates its correct Newton-Euler torque as one fully inlined
  expression tree (the paper's method, done right).
* ``paper``: the paper's published counting: inlined trees of its incomplete
  moment balance (see `newton_euler`). Reproduces Tables 1 and 2; wrong for N >= 3.
* ``paper-terms``: ``paper`` with the paper's Table 3 terms treated as already
  available and not charged (its Table 4 accounting).
* ``cse``: joint i computes every quantity its correct torque needs once, and pays
  for all of them: the honest "after elimination" cost.
* ``central``: one controller computing all N torques, everything shared.
* ``recursive``: K_i computes only link i's quantities of the correct program, the
  outward ones from what K_{i-1} sends, the inward ones from what K_{i+1} sends
  (see `opcount.recursive`).
"""

from __future__ import annotations

from ..arguments import instance
from ..dynamics.newton_euler import paper_terms
from ..dynamics.program import Program
from ..dynamics.programs import FORMS, PAPER_FORMS, check_form, form_program
from ..errors import InvalidInputError
from .ops import ControllerCount, dag_count, tree_counts
from .recursive import program_recursive_counts, recursive_counts

__all__ = ["FORMS", "PAPER_FORMS", "FORM_NOTES", "ControllerCount", "check_form", "check_chain_form", "form_program",
           "controller_counts", "program_counts", "CHAIN_FORMS"]


FORM_NOTES = {
    "paper": (
        "form 'paper' reproduces the paper's counts; its moment balance drops the force that links "
        "beyond i+1 transmit, so its torques are wrong for N >= 3 (use 'tree' for the correct count)"
    ),
    "paper-terms": (
        "form 'paper-terms' is the paper's Table 4 accounting: its incomplete 'paper' balance, with the "
        "Table 3 terms (a1x, a1y, l_i*omega_i^2, l_i*alpha_i) taken as free; their cost is not charged"
    ),
}


#: The forms that apply to any chain program (the paper's two are its planar arm's own).
CHAIN_FORMS = ("tree", "cse", "central", "recursive")


def _trig(program: Program, roots) -> int:
    return len(program.input_leaves(roots) & program.trig_inputs)


def controller_counts(dof: int, form: str, control_law: bool = False) -> list[ControllerCount]:
    """Counts of every controller of `form` for the planar `dof`-R arm."""
    if form == "recursive":
        return recursive_counts(dof, control_law)
    program = form_program(dof, form, control_law)
    if form in CHAIN_FORMS:
        return program_counts(program, form)
    counts = tree_counts(program, paper_terms(program) if form == "paper-terms" else ())
    return [
        ControllerCount(str(i), counts[tau], _trig(program, [tau]))
        for i, tau in enumerate(program.outputs, start=1)
    ]


def check_chain_form(form: str) -> str:
    """`form`, if a chain has it (every form but the paper's planar-arm forms); else one line."""
    check_form(form)
    if form not in CHAIN_FORMS:
        raise InvalidInputError(f"form {form!r} is the paper's planar arm only; for a chain use one of "
                                f"{', '.join(CHAIN_FORMS)}")
    return form


def program_counts(program: Program, form: str, sign_inputs=frozenset()) -> list[ControllerCount]:
    """Counts of every controller of `form` (one of `CHAIN_FORMS`) evaluating `program`.

    `sign_inputs` (the sgn_i of Coulomb friction) are counted in their own ``sign`` column,
    like sin/cos in ``trig``: never in the cost.
    """
    instance("program", program, Program, "from derive_chain(...).program")
    check_chain_form(form)
    signs = frozenset(sign_inputs)
    if form == "recursive":
        return program_recursive_counts(program, signs)

    def count(label, quantities, roots):
        leaves = program.input_leaves(roots)
        return ControllerCount(label, dag_count(quantities) if quantities is not None else None,
                               len(leaves & program.trig_inputs), len(leaves & signs))

    if form == "central":
        return [count("central", program.quantities, program.outputs)]
    if form == "cse":
        return [count(str(i), program.ancestors([tau]), [tau]) for i, tau in enumerate(program.outputs, start=1)]
    counts = tree_counts(program)
    out = []
    for i, tau in enumerate(program.outputs, start=1):
        c = count(str(i), (), [tau])
        out.append(ControllerCount(c.label, counts[tau], c.trig, c.sign))
    return out
