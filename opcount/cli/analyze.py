"""`opcount analyze`: per-joint counts, costs and distribution effectiveness of one form."""

from __future__ import annotations

import click

from ..analysis.analyze import analyze
from ..counting.terms import chain_repeated_terms, repeated_terms
from ..dynamics.quantities import PARAMETER_SETS, QUANTITIES
from .chain_options import chain_from_options, chain_options
from .options import arm_from_options, arm_options, cost_options, dof_option, form_option, output_options, resolve_dof
from .render import emit, track

#: What a terminal table keeps when all columns do not fit: the add and mult cost columns are
#: the counts times the weights, and the total is kept.
NARROW_COLUMNS = ("joint", "adds", "mults", "divs", "trig", "sign", "total_cost")

__all__ = ["command"]


@click.command("analyze")
@dof_option(required=False)
@form_option()
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@click.option("--terms", is_flag=True,
              help="Report the repeated subexpressions per joint (the paper's Table 3) instead of costs.")
@click.option("--latex", is_flag=True,
              help="With --terms: a LaTeX table of the terms (same as --format latex with LaTeX expressions).")
@click.option("--quantity", type=click.Choice(list(QUANTITIES)), default="torque", show_default=True,
              help="With --urdf/--dh: count the torques or the regressor Y (tau = Y pi; row i per joint).")
@click.option("--parameters", type=click.Choice(list(PARAMETER_SETS)), default="standard", show_default=True,
              help="With --urdf/--dh: standard inertial parameters (10 per link) or the base parameters "
                   "(opcount base-parameters).")
@arm_options
@chain_options
@output_options
def command(dof, form, add_cost, mul_cost, control_law, terms, latex, quantity, parameters, masses, lengths, gravity,
            params, urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, fmt, output):
    """Count additions and multiplications per joint controller (the paper's Table 1).

    Counts are symbolic: --masses/--lengths/--params only fix N and are validated.
    """
    given = [x for x in (masses, lengths, gravity, params) if x is not None]
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry)
    if choice is not None:
        if dof is not None or given:
            raise click.UsageError("--dof and the planar arm's parameters do not apply with --urdf/--dh")
        _chain(choice, form, add_cost, mul_cost, control_law, terms, latex, fmt, output, quantity, parameters)
        return
    if quantity != "torque" or parameters != "standard":
        raise click.UsageError("--quantity and --parameters need --urdf or --dh (the planar arm counts its torques)")
    dof = resolve_dof(dof, masses, lengths, params)
    if given:
        dof = arm_from_options(dof, masses, lengths, gravity, params).dof
    if latex and not terms:
        raise click.UsageError("--latex applies to --terms (for LaTeX torques use: opcount derive --latex)")
    if terms and control_law:
        raise click.UsageError("--terms lists the repeated terms of the dynamics; --control-law does not apply")
    if terms:
        report = repeated_terms(dof, form, progress=track)
        title = f"opcount analyze --terms: {dof}R planar arm, repeated terms of form '{report.form}'"
        if latex and fmt == "table":  # --latex: a LaTeX table, not LaTeX inside a box-drawing table
            fmt = "latex"
        # The JSON document prints every term twice more (text and LaTeX): only when it is asked for.
        document = report.to_dict() if fmt == "json" else {}
        emit(report.to_pandas(latex, progress=track), document, fmt, output, None, report.notes, title,
             latex_columns=("expression",) if latex else ())
        return
    result = analyze(dof, form=form, add_cost=add_cost, mul_cost=mul_cost, control_law=control_law)
    title = f"opcount analyze: {dof}R planar arm, form '{form}', cost = {add_cost}*adds + {mul_cost}*mults"
    emit(result.to_table(), result.to_dict(), fmt, output, result.summary(), result.notes, title,
         narrow=NARROW_COLUMNS)


def _chain(choice, form, add_cost, mul_cost, control_law, terms, latex, fmt, output, quantity="torque",
           parameters="standard"):
    """`opcount analyze --urdf/--dh`: the same table for a general serial chain."""
    if latex and not terms:
        raise click.UsageError("--latex applies to --terms (for LaTeX torques use: opcount derive --latex)")
    if terms and control_law:
        raise click.UsageError("--terms lists the repeated terms of the dynamics; --control-law does not apply")
    if terms and (quantity != "torque" or parameters != "standard"):
        raise click.UsageError("--terms lists the repeated terms of the torques; --quantity/--parameters do not apply")
    if terms:
        report = chain_repeated_terms(choice.chain, form, progress=track, **choice.analysis_options)
        title = f"opcount analyze --terms: {choice.chain.label}, repeated terms of " \
                f"form '{report.form}'"
        if latex and fmt == "table":
            fmt = "latex"
        document = report.to_dict() if fmt == "json" else {}
        emit(report.to_pandas(latex, progress=track), document, fmt, output, None, report.notes, title,
             latex_columns=("expression",) if latex else ())
        return
    result = analyze(choice.chain, form=form, add_cost=add_cost, mul_cost=mul_cost, control_law=control_law,
                     quantity=quantity, parameters=parameters, **choice.analysis_options)
    what = "" if (quantity, parameters) == ("torque", "standard") else f" {quantity} in {parameters} parameters,"
    title = f"opcount analyze: {result.header};{what} form '{form}', cost = {add_cost}*adds + {mul_cost}*mults"
    emit(result.to_table(), result.to_dict(), fmt, output, result.summary(), result.notes, title,
         narrow=NARROW_COLUMNS)
