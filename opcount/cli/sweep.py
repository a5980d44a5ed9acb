"""`opcount sweep`: counts, costs and eta_d for a range of N (the paper's Table 2 and Fig. 3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click
import pandas as pd

from ..analysis.sweep import QUANTITIES, SweepResult, check_forms, parse_dof_range, sweep
from ..counting.forms import FORMS
from ..errors import InvalidInputError
from ..export import check_distinct_outputs
from ..plots.figure import check_plot_path
from .options import absent, checked, cost_options, output_options
from .render import emit, note, track

if TYPE_CHECKING:
    from ..analysis.costfit import FitComparison

# costfit (scipy) and plots (matplotlib) are imported where used: every `opcount`
# command loads this module, and those imports cost seconds.
DEFAULT_DEGREE = 4  # = opcount.costfit.DEFAULT_DEGREE (a test checks they agree)

__all__ = ["command", "dof_range_option", "forms_option", "fit_options", "plot_option", "run_sweep",
           "check_holdout", "fit_all", "write_plots"]


def _range(ctx, param, value):
    if absent(param, value):
        return None
    if param.name == "holdout" and value.strip().lower() == "none":
        return ()
    try:
        return parse_dof_range(value)
    except InvalidInputError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def dof_range_option(default: str | None = None, what: str = "N to sweep"):
    return click.option("--dof", "-n", "dofs", type=str, callback=_range, required=default is None,
                        default=default, show_default=default is not None,
                        help=f"{what}: 2..6 (the paper's range), 2,4,8, 2..4,8 or 5.")


def forms_option(f):
    return click.option("--form", "forms", type=click.Choice([*FORMS, "all"]), multiple=True,
                        default=("tree",), show_default=True,
                        help="Form to sweep; repeat for several, or 'all'.")(f)


_plot = checked(check_plot_path)


def plot_option(name: str, help_text: str):
    return click.option(name, type=str, default=None, callback=_plot, help=help_text)


def fit_options(holdout_default: str | None):
    def decorate(f):
        f = click.option("--quantity", type=click.Choice(list(QUANTITIES)), default="n_arith", show_default=True,
                         help="Fit N_Arith (adds + mults) or the centralized cost C_Tc.")(f)
        f = click.option("--degree", type=click.IntRange(0, 12), default=DEFAULT_DEGREE, show_default=True,
                         help="Polynomial degree (Eq. 3: 4).")(f)
        f = click.option("--holdout", type=str, callback=_range, default=holdout_default,
                         show_default=holdout_default is not None,
                         help="N the fits do not see, judged by prediction error ('none' for no held-out set).")(f)
        return f
    return decorate


def run_sweep(dofs, forms, add_cost, mul_cost, control_law, family=None, symbolic_geometry=False) -> SweepResult:
    """The sweep, with a progress bar on a terminal."""
    return sweep(dofs, forms, add_cost, mul_cost, control_law, progress=track, family=family,
                 symbolic_geometry=symbolic_geometry)


def check_holdout(fit_dofs, holdout, degree: int | None = None) -> None:
    """Before any work: a held-out N must not also be fitted, and there must be enough N to fit."""
    if overlap := sorted(set(fit_dofs) & set(holdout)):
        raise click.BadParameter(f"N {', '.join(map(str, overlap))} both fitted and held out",
                                 param_hint="'--holdout'")
    if degree is not None:
        from ..analysis.costfit import check_enough_points

        check_enough_points(len(set(fit_dofs)), degree)


def fit_all(result: SweepResult, fit_dofs, holdout, degree, quantity) -> list[FitComparison]:
    """One `FitComparison` per swept form."""
    from ..analysis.costfit import fit_sweep

    return [fit_sweep(result, form, quantity, fit_dofs, holdout, degree) for form in result.forms]


def write_plots(result: SweepResult, fits, plot, eta_plot, log: bool | None = None) -> None:
    """Render and write the requested figures (paths already checked); `log` None is log scale."""
    if plot is None and eta_plot is None:
        return
    from ..plots.sweep import figure_counts, figure_eta, save_figure

    if plot is not None:
        note(f"wrote {save_figure(figure_counts(result, fits, log is not False), plot)}")
    if eta_plot is not None:
        note(f"wrote {save_figure(figure_eta(result), eta_plot)}")


def fit_notes(fits) -> list[str]:
    """Each distinct warning once (the exact-interpolation note is the same for every form)."""
    out: list[str] = []
    for c in fits:
        for text in c.notes:
            if text not in out:
                out.append(text)
    return out


def _with_fits(frame: pd.DataFrame, fits: list[FitComparison]) -> pd.DataFrame:
    """The sweep rows plus, per model, its prediction and actual/predicted ratio."""
    parts = []
    for c in fits:
        f = c.to_pandas().drop(columns=["actual"])
        f = f[[col for col in f.columns if not col.endswith("_rel_err")]]
        f.insert(1, "form", c.label)
        parts.append(f)
    return frame.merge(pd.concat(parts, ignore_index=True), on=["N", "form"], how="left")


@click.command("sweep")
@dof_range_option(default="2..6")
@forms_option
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@click.option("--fit", "do_fit", is_flag=True, help="Also fit cost models (see `opcount fit`) on --dof.")
@fit_options(holdout_default=None)
@plot_option("--plot", "PNG, SVG or PDF (by suffix): operations and cost against N per form, with any fits.")
@plot_option("--eta-plot", "PNG, SVG or PDF (by suffix): eta_d against N per form.")
@click.option("--log/--linear", "log", default=None,
              help="Logarithmic (the default: counts span decades) or linear y axes in --plot.")
@click.option("--family", type=str, default=None,
              help="Sweep a generated chain family instead of the planar point-mass arm: 'planar-inertia' "
                   "(planar N-R, full symbolic link inertia) or 'spatial' (a DH arm with alternating twists).")
@click.option("--symbolic-geometry", is_flag=True,
              help="With --family: lengths, offsets and gravity as symbols (default: numeric, exploited).")
@output_options
def command(dofs, forms, add_cost, mul_cost, control_law, do_fit, holdout, degree, quantity, plot, eta_plot,
            log, family, symbolic_geometry, fmt, output):
    """Counts, costs and eta_d for every N and form: one row per (N, form).

    `--form paper --dof 2..6` is the paper's Table 2. With --fit, models are fitted on
    --dof and judged on --holdout (which is swept too).
    """
    if log is not None and plot is None:
        raise click.UsageError(f"--{'log' if log else 'linear'} only changes --plot; give --plot FILE")
    check_distinct_outputs(plot=plot, eta_plot=eta_plot, output=output)
    ctx = click.get_current_context()
    for name in ("degree", "quantity"):
        if not do_fit and ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE:
            raise click.UsageError(f"--{name} needs --fit (or use `opcount fit`)")
    if not do_fit and holdout is not None:
        raise click.UsageError("--holdout needs --fit (or use `opcount fit`)")
    holdout = holdout or ()
    check_holdout(dofs, holdout, degree if do_fit else None)
    if family is not None:
        from ..model.families import FAMILIES

        if family not in FAMILIES:
            raise click.BadParameter(f"unknown family {family!r}; choose from {', '.join(FAMILIES)}",
                                     param_hint="'--family'")
    else:
        if symbolic_geometry:
            raise click.UsageError("--symbolic-geometry needs --family")
        forms = check_forms(forms)
    result = run_sweep(sorted(set(dofs) | set(holdout)), forms, add_cost, mul_cost, control_law, family,
                       symbolic_geometry)
    forms = result.forms
    frame, document, summary, notes = result.to_pandas(), result.to_dict(), None, list(result.notes)
    if family is not None:
        notes.insert(0, f"model: family '{family}', {result.results[0].header.split(': ', 1)[1]}")
    fits: list = []
    if do_fit:
        fits = fit_all(result, dofs, holdout, degree, quantity)
        frame = _with_fits(frame, fits)
        document["fits"] = [c.to_dict() for c in fits]
        summary = {f"{c.label} {k}": v for c in fits for k, v in c.summary().items()}
        notes += fit_notes(fits)
    n = ", ".join(map(str, result.dofs)) if len(result.dofs) < 8 else f"{result.dofs[0]}..{result.dofs[-1]}"
    model = f"family '{family}' ({result.results[0].header.split(': ', 1)[1]}), " if family else ""
    title = f"opcount sweep: {model}N = {n}, cost = {add_cost}*adds + {mul_cost}*mults"

    # What a narrow terminal keeps, most wanted first; with --fit the fitted quantity and each
    # model's actual/predicted ratio and prediction come first, since they are what was asked.
    fitted = [c for c in frame.columns if c.endswith("_ratio")] + \
             [c for c in frame.columns if c.startswith("poly") or c == "exp"]
    counts = ["adds", "mults", "n_arith", "centralized_cost", "max_joint_cost", "eta_d", "speedup"]
    if fitted:
        target = "n_arith" if quantity == "n_arith" else "centralized_cost"
        narrow = ["N", "form", target, *fitted, "set", *(c for c in counts if c != target)]
    else:
        narrow = ["N", "form", *counts]
    emit(frame, document, fmt, output, summary, notes, title, narrow=narrow)
    write_plots(result, fits, plot, eta_plot, log)
