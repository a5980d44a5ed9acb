"""`opcount fit`: polynomial (Eq. 3) and exponential cost models, judged on held-out N."""

from __future__ import annotations

import click
import pandas as pd

from ..analysis.sweep import check_forms, format_dofs
from ..export import check_distinct_outputs
from .options import cost_options, output_options
from .render import emit
from .sweep import (
    check_holdout,
    dof_range_option,
    fit_all,
    fit_notes,
    fit_options,
    forms_option,
    plot_option,
    run_sweep,
    write_plots,
)

__all__ = ["command"]


@click.command("fit")
@dof_range_option(default="2..6", what="N to fit on")
@fit_options(holdout_default="7..12")
@forms_option
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@plot_option("--plot", "PNG, SVG or PDF (by suffix): the counts and the fitted curves against N.")
@click.option("--log/--linear", "log", default=None,
              help="Logarithmic (the default: counts span decades) or linear y axes in --plot.")
@output_options
def command(dofs, holdout, degree, quantity, forms, add_cost, mul_cost, control_law, plot, log, fmt, output):
    """Fit cost models on --dof, judge them on --holdout (Eq. 3 done honestly).

    A polynomial of --degree (default 4, the paper's Eq. 3) and a*b^N + c are fitted
    to the counts on --dof and predict --holdout: R^2, held-out errors, predicted
    against actual, and the model that extrapolates best.

    A polynomial with as many coefficients as points interpolates them exactly;
    that is flagged, because its R^2 of 1 then proves nothing.
    """
    if log is not None and plot is None:
        raise click.UsageError(f"--{'log' if log else 'linear'} only changes --plot; give --plot FILE")
    check_distinct_outputs(plot=plot, output=output)
    forms = check_forms(forms)
    check_holdout(dofs, holdout, degree)
    result = run_sweep(sorted(set(dofs) | set(holdout)), forms, add_cost, mul_cost, control_law)
    fits = fit_all(result, dofs, holdout, degree, quantity)
    frames = []
    for c in fits:
        f = c.to_pandas()
        f.insert(0, "form", c.label)
        frames.append(f)
    frame = pd.concat(frames, ignore_index=True)
    one = len(fits) == 1
    summary = {(k if one else f"{c.label} {k}"): v for c in fits for k, v in c.summary().items()}
    document = {
        "quantity": quantity,
        "degree": degree,
        "add_cost": add_cost,
        "mul_cost": mul_cost,
        "control_law": control_law,
        "fits": [c.to_dict() for c in fits],
        "notes": list(result.notes) + fit_notes(fits),
    }
    title = (f"opcount fit: {quantity} fitted on N = {format_dofs(dofs)}"
             + (f", held out N = {format_dofs(holdout)}" if holdout else "")
             + f", cost = {add_cost}*adds + {mul_cost}*mults")
    narrow = [c for c in frame.columns if not str(c).endswith("_rel_err")]
    emit(frame, document, fmt, output, summary, list(result.notes) + fit_notes(fits), title, narrow=narrow)
    write_plots(result, fits, plot, None, log)
