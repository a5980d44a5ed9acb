"""`opcount compare`: one table of every form side by side."""

from __future__ import annotations

import click

from ..comparison import compare_forms
from ..forms import FORMS
from .options import cost_options, dof_option, output_options
from .render import emit

__all__ = ["command"]


@click.command("compare")
@dof_option()
@click.option("--form", "forms", type=click.Choice(list(FORMS)), multiple=True,
              help="Forms to compare (repeatable; default: all).")
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@output_options
def command(dof, forms, add_cost, mul_cost, control_law, fmt, output):
    """Compare every form: per-joint costs, max joint cost, centralized costs, eta_d, speed-up."""
    comparison = compare_forms(dof, forms or FORMS, add_cost, mul_cost, control_law)
    title = f"opcount compare: {dof}R planar arm, cost = {add_cost}*adds + {mul_cost}*mults"
    emit(comparison.to_pandas(), comparison.to_dict(), fmt, output, None, comparison.notes, title)
