"""`opcount compare`: one table of every form side by side."""

from __future__ import annotations

import click

from ..analysis.analyze import check_cost_weight
from ..analysis.comparison import compare_forms
from ..arguments import number_from_text
from ..counting.forms import FORMS
from ..distributed.timing import DEFAULT_TIME_PER_UNIT  # one cost unit per µs, as simulate (re-exported)
from ..errors import InvalidInputError
from ..export import check_distinct_outputs
from ..plots.figure import check_plot_path
from .chain_options import chain_from_options, chain_options
from .options import DEFAULT_DOF, checked, cost_options, dof_option, output_options
from .render import emit, note, track

__all__ = ["command", "DEFAULT_TIME_PER_UNIT"]


@click.command("compare")
@dof_option()
@click.option("--form", "forms", type=click.Choice(list(FORMS)), multiple=True,
              help="Forms to compare (repeatable; default: all).")
@cost_options
@click.option("--control-law", is_flag=True, help="Count the control law of Eq. 4, not the dynamics alone.")
@click.option("--time-per-unit", type=str, default=None, callback=lambda c, p, v: _seconds(p, v),
              help="Seconds per cost unit: switches to the latency/period table (default 1e-6: an assumed "
                   "processor doing one cost unit per microsecond, as in simulate).")
@click.option("--hop-latency", type=str, default=None, callback=lambda c, p, v: _seconds(p, v),
              help="Seconds per message per hop (default 0).")
@click.option("--per-scalar", type=str, default=None, callback=lambda c, p, v: _seconds(p, v),
              help="Extra seconds per scalar in a message (default 0).")
@click.option("--topology", type=click.Choice(["chain", "bus"]), default=None,
              help="Controller network: neighbour links along the chain, or one shared bus (default chain).")
@click.option("--plot", type=str, default=None, callback=checked(check_plot_path),
              help="Also draw latency and period against hop latency (11 points from 0 to twice --hop-latency, "
                   "or to the central controller's compute time if it is 0) into FILE (.png, .svg, .pdf).")
@chain_options
@output_options
def command(dof, forms, add_cost, mul_cost, control_law, time_per_unit, hop_latency, per_scalar, topology,
            plot, urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, fmt, output):
    """Compare every form: per-joint costs, max joint cost, centralized costs, eta_d, speed-up.

    With any of --time-per-unit, --hop-latency, --per-scalar, --topology or --plot: latency
    (state sampled to last torque applied) and pipelined period of every form and of the
    load-balanced schedules, with the best named.
    """
    check_distinct_outputs(plot=plot, output=output)
    timing = any(v is not None for v in (time_per_unit, hop_latency, per_scalar, topology, plot))
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry,
                                trees="compare")
    if choice is not None and dof is not None:
        raise click.UsageError("--dof does not apply with --urdf/--dh (the file fixes N)")
    if timing:
        from ..distributed.workload import workload

        arm = workload(DEFAULT_DOF if dof is None else dof, control_law) if choice is None else \
            workload(choice.chain, control_law, **choice.analysis_options)
        _timing(arm, forms or arm.forms, add_cost, mul_cost, time_per_unit, hop_latency, per_scalar,
                topology or "chain", plot, fmt, output)
        return
    if choice is not None:
        comparison = compare_forms(choice.chain, forms or None, add_cost, mul_cost, control_law,
                                   **choice.analysis_options)
        title = f"opcount compare: {comparison.header}; cost = {add_cost}*adds + {mul_cost}*mults"
        emit(comparison.to_pandas(), comparison.to_dict(), fmt, output, None, comparison.notes, title)
        return
    dof = DEFAULT_DOF if dof is None else dof
    comparison = compare_forms(dof, forms or FORMS, add_cost, mul_cost, control_law)
    title = f"opcount compare: {dof}R planar arm, cost = {add_cost}*adds + {mul_cost}*mults"
    emit(comparison.to_pandas(), comparison.to_dict(), fmt, output, None, comparison.notes, title)


def _time(seconds) -> str:
    """A duration with a readable unit: 1e-06 -> '1 µs'."""
    from ..columns import time_scale

    unit, factor = time_scale([seconds])
    return f"{seconds / factor:.4g} {unit}"


def _seconds(param, value):
    if value is None:
        return None
    try:
        name = param.name.replace("_", " ")
        return check_cost_weight(name, number_from_text(name, value))
    except InvalidInputError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def _timing(arm, forms, add_cost, mul_cost, time_per_unit, hop_latency, per_scalar, topology, plot, fmt, output):
    """Latency and period per form (plus the load-balanced schedules) of the `Workload` `arm`;
    optionally the sweep figure."""
    from ..distributed.schedules import compare_timing, timing_sweep
    from ..distributed.timing import TimingModel, time_form

    model = TimingModel(DEFAULT_TIME_PER_UNIT if time_per_unit is None else time_per_unit,
                        hop_latency or 0, per_scalar or 0,
                        add_cost, mul_cost)
    comparison = compare_timing(arm, model, topology, forms,
                                progress=lambda steps: track(steps, len(steps), "timing schemes"))
    summary = dict(comparison.summary())
    for objective in ("period", "latency"):
        info = comparison.extra[f"balanced_{objective}"]
        summary[f"balanced_{objective}_strategy"] = info["strategy"]
        if info["bound"] is not None:
            summary[f"balanced_{objective}_lower_bound"] = info["bound"]
            summary[f"balanced_{objective}_bound_from"] = info["bound_status"]
            summary[f"balanced_{objective}_gap"] = info["gap"]
            summary[f"balanced_{objective}_heuristic_gap"] = info["heuristic_gap"]
    where = f"{arm.label} on a {topology}" if arm.is_planar else f"{arm.label}; controllers on a {topology}"
    title = (f"opcount compare: {where}; {_time(model.time_per_unit)} per cost unit, "
             f"hop {_time(model.hop_latency)} + {_time(model.per_scalar)} per scalar; "
             f"cost = {add_cost}*adds + {mul_cost}*mults")
    if plot is not None:
        top = 2 * model.hop_latency if model.hop_latency else (
            time_form(arm, "central", model, topology).latency or 1)
        grid = [top * k / 10 for k in range(11)]
        sweep = timing_sweep(arm, grid, model, topology, forms, balance=True,
                             progress=lambda xs: track(xs, len(xs), "hop latencies"))
        from ..plots.timing import save_timing_figure, timing_figure

        save_timing_figure(timing_figure(sweep, f"{arm.name}, {topology}, {_time(model.time_per_unit)} per cost unit"),
                           plot)
        note(f"wrote {plot}")
    emit(comparison.to_pandas(), comparison.to_dict(), fmt, output, summary, comparison.notes, title,
         narrow=["form", "latency", "period", "bottleneck", "rounds", "max_controller_cost", "eta_d", "correct"])
