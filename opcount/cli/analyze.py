"""`opcount analyze`: per-joint counts, costs and distribution effectiveness of one form."""

from __future__ import annotations

import click

from ..analysis.analyze import analyze
from ..counting.terms import repeated_terms
from .options import arm_from_options, arm_options, cost_options, dof_option, form_option, output_options
from .render import emit, track

__all__ = ["command"]


@click.command("analyze")
@dof_option(required=False)
@form_option()
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@click.option("--terms", is_flag=True,
              help="Report the repeated subexpressions per joint (the paper's Table 3) instead of costs.")
@click.option("--latex", is_flag=True, help="With --terms: print the terms as LaTeX.")
@arm_options
@output_options
def command(dof, form, add_cost, mul_cost, control_law, terms, latex, masses, lengths, gravity, params,
            fmt, output):
    """Count additions and multiplications per joint controller (the paper's Table 1).

    Counts are symbolic: --masses/--lengths/--params only fix N and are validated.
    """
    given = [x for x in (masses, lengths, gravity, params) if x is not None]
    if dof is None and not given:
        raise click.UsageError("give --dof N (or arm parameters that fix N)")
    if given:
        dof = arm_from_options(dof, masses, lengths, gravity, params).dof
    if latex and not terms:
        raise click.UsageError("--latex applies to --terms (for LaTeX torques use: opcount derive --latex)")
    if terms and control_law:
        raise click.UsageError("--terms lists the repeated terms of the dynamics; --control-law does not apply")
    if terms:
        report = repeated_terms(dof, form, progress=track)
        title = f"opcount analyze --terms: {dof}R planar arm, repeated terms of form '{report.form}'"
        # The JSON document prints every term twice more (text and LaTeX): only when it is asked for.
        document = report.to_dict() if fmt == "json" else {}
        emit(report.to_pandas(latex, progress=track), document, fmt, output, None, report.notes, title)
        return
    result = analyze(dof, form=form, add_cost=add_cost, mul_cost=mul_cost, control_law=control_law)
    title = f"opcount analyze: {dof}R planar arm, form '{form}', cost = {add_cost}*adds + {mul_cost}*mults"
    emit(result.table(), result.to_dict(), fmt, output, result.summary(), result.notes, title)
