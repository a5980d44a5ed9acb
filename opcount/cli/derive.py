"""`opcount derive`: the derived torques, inlined (small N) or as the program of named quantities."""

from __future__ import annotations

import click
import sympy as sp

from ..counting.forms import FORM_NOTES, form_program
from ..errors import InvalidInputError
from .options import dof_option
from .render import note, track

__all__ = ["command", "MAX_INLINE_DOF"]

#: Inlined trees grow exponentially; beyond this, print the program instead.
MAX_INLINE_DOF = 6


@click.command("derive")
@dof_option()
@click.option("--form", type=click.Choice(["tree", "paper"]), default="tree", show_default=True,
              help="Correct Newton-Euler ('tree') or the paper's balance ('paper').")
@click.option("--latex", is_flag=True, help="Print LaTeX instead of plain text.")
@click.option("--program", "show_program", is_flag=True,
              help="Print the named quantities (any N) instead of inlined torques.")
@click.option("--control-law", is_flag=True, help="Commanded accelerations of Eq. 4 in place of qdd.")
def command(dof, form, latex, show_program, control_law):
    """Print the joint torques tau_i of the planar N-R arm."""
    if dof > MAX_INLINE_DOF and not show_program:
        raise InvalidInputError(
            f"inlined torques are printed up to N = {MAX_INLINE_DOF} (they grow exponentially); use --program"
        )
    program = form_program(dof, form, control_law)
    if form in FORM_NOTES:
        note(FORM_NOTES[form])
    show = sp.latex if latex else sp.sstr
    if show_program:
        for qty in program.quantities:
            lhs = sp.latex(qty.symbol) if latex else qty.name
            click.echo(f"{lhs} = {show(qty.expr)}    # link {qty.link}: {qty.description}")
        for i, tau in enumerate(program.outputs, start=1):
            click.echo(f"\\tau_{{{i}}} = {sp.latex(tau)}" if latex else f"tau_{i} = {tau}")
        return
    # Printed after the progress bar is gone (N = 6 takes seconds): inline and print each torque first.
    lines = [f"\\tau_{{{i}}} = {show(program.inline(tau))}" if latex else f"tau_{i} = {program.inline(tau)}"
             for i, tau in enumerate(track(program.outputs, dof, "inlining torques"), start=1)]
    for line in lines:
        click.echo(line)
