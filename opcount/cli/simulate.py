"""`opcount simulate`: closed-loop runs of the generated controllers in discrete time (Figs. 6-7, Eqs. 7-8)."""

from __future__ import annotations

import math

import click

from ..errors import InvalidInputError
from ..export import check_distinct_outputs, check_writable
from ..plots.figure import check_plot_path
from .chain_options import chain_from_options, chain_options
from .options import (
    arm_from_options,
    arm_options,
    checked,
    cost_options,
    dof_option,
    output_options,
    parse_float_list,
)
from .render import emit, note, track

__all__ = ["command"]

# The simulation core (numpy, cffi, the compiled controllers) and matplotlib are imported
# inside the command: every `opcount` invocation loads this module.
_CONTROLLERS = ("distributed", "central", "pid", "paper")
_CHAIN_CONTROLLERS = ("distributed", "central", "pid", "recursive")  # opcount.simulation.chain.CHAIN_CONTROLLERS
_CHAIN_DEFAULT = ("distributed", "central", "pid")  # 'recursive' on request, as for the planar arm


def _number(ctx, param, value):
    if value is None:
        return None
    try:
        x = float(value)
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a number", param=param) from None
    if not math.isfinite(x):
        raise click.BadParameter(f"{value!r} is not finite", param=param)
    return x


def _list(ctx, param, value):
    if value is None:
        return None
    # the option as typed (param.name of --sweep-time-per-unit is `sweep`); click's message names it, so no prefix
    opt = param.opts[0]
    try:
        return parse_float_list(value, opt)
    except InvalidInputError as exc:
        raise click.BadParameter(str(exc).removeprefix(f"{opt}: "), param=param) from None


def _positive_list(ctx, param, value):
    values = _list(ctx, param, value)
    bad = [x for x in values or () if not x > 0]
    if bad:
        raise click.BadParameter(f"values must be positive, got {bad[0]:g}", param=param)
    return values


_writable = checked(check_writable)
_plot_path = checked(check_plot_path)


def _num(name, default, help_text):
    return click.option(name, type=str, default=default, callback=_number, show_default=default is not None,
                        help=help_text)


def _vec(name, help_text):
    return click.option(name, type=str, default=None, callback=_list, help=help_text)


@click.command("simulate")
@dof_option(required=False)
@arm_options
@click.option("--controller", "-c", "controllers", type=click.Choice([*_CONTROLLERS, "recursive"]), multiple=True,
              help="Controller to run; repeat for several (default: distributed, central, pid and, for the planar "
                   "arm, paper; 'recursive' on request).")
@_num("--duration", "10", "Simulated time in s.")
@click.option("--accounting", type=click.Choice(["paper", "honest"]), default=None,
              help="paper: tree per joint, central pays the sum (C_Tc); honest: cse per joint vs central form "
                   "(default: paper for the planar arm, honest for --urdf/--dh).")
@_num("--time-per-unit", "1e-6", "Seconds per cost unit: T_d = cost x this (unless --td).")
@_num("--ts", None, "Sampling period T_s in s for every controller (default: T_s = T_d).")
@_num("--td", None, "Computation delay T_d in s for every controller (default: from the cost).")
@_num("--hop-latency", "0", "Seconds per message hop in the recursive controller's delay (timing model).")
@cost_options
@_vec("--kp", "Position gain(s) of the model-based law, 1/s^2 (default 100).")
@_vec("--kv", "Velocity gain(s), 1/s (default 2*sqrt(kp): critically damped).")
@_vec("--amplitude", "Desired sinusoid amplitude(s) in rad, m for a prismatic joint (default 0.5).")
@_vec("--frequency", "Desired sinusoid frequency(ies) in Hz (default 0.2).")
@_vec("--phase", "Desired sinusoid phase(s) in rad (default 0).")
@_vec("--offset", "Desired sinusoid offset(s) in rad or m (default 0).")
@_vec("--initial-error", "E(0) = q_des(0) - q(0) in rad or m (default 0).")
@_vec("--initial-rate-error", "dE/dt(0) in rad/s or m/s (default 0).")
@_vec("--pid-kp", "PID proportional gain(s), N m/rad or N/m (default 3 J w^2, J = M_ii at q_des(0), w = sqrt(kp)).")
@_vec("--pid-kv", "PID derivative gain(s), N m s/rad or N s/m (default 3 J w).")
@_vec("--pid-ki", "PID integral gain(s), N m/(rad s) or N/(m s) (default J w^3).")
@_num("--plant-step", "1e-4", "Longest RK4 step of the plant in s.")
@click.option("--backend", type=click.Choice(["auto", "c", "python"]), default="auto", show_default=True,
              help="Generated C through cffi (auto: if a compiler works) or the same programs in Python.")
@_num("--divergence-limit", "10", "Error (rad, or m at a prismatic joint) beyond which a run counts as diverged.")
@click.option("--csv", "csv_path", type=str, callback=_writable, default=None,
              help="Write the time series (per controller: t, q_des, q, error, tau per joint) to FILE.")
@_num("--csv-step", "1e-3", "Time between rows of --csv in s (0: every plant step; --plot draws at most "
                            "2000 points a line, each stretch's min and max).")
@click.option("--plot", "plot_path", type=str, callback=_plot_path, default=None,
              help="Write a figure (.png/.svg/.pdf): tracking per joint and controller, or with "
                   "--sweep-time-per-unit, RMS error against T_d.")
@click.option("--sweep-time-per-unit", "sweep", type=str, callback=_positive_list, default=None,
              help="Comma-separated times per unit: one run each, RMS error against the delay.")
@output_options
@chain_options
def command(dof, masses, lengths, gravity, params, controllers, duration, accounting, time_per_unit, ts, td,
            hop_latency, add_cost, mul_cost, kp, kv, amplitude, frequency, phase, offset, initial_error,
            initial_rate_error, pid_kp, pid_kv, pid_ki, plant_step, backend, divergence_limit, csv_path, csv_step,
            plot_path, sweep, fmt, output, urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry):
    """Simulate the arm under each controller, sampled every T_s, torques applied T_d later.

    Defaults: the paper's 3R arm, each joint following 0.5 sin(2 pi 0.2 t) rad for 10 s,
    kp = 100, kv = 20, T_d = cost x 1e-6 s (paper accounting), T_s = T_d.

    With --urdf FILE or --dh FILE.toml: that serial chain, its plant the generated
    opc_mass_matrix and opc_bias (Cholesky solve, RK4); controllers distributed, central and
    pid; every joint following 0.3 + 0.2 sin(2 pi 0.2 t) rad; honest accounting by default.
    """
    from ..simulation import simulate as sim
    from ..simulation.trajectory import chain_trajectory, default_trajectory

    check_distinct_outputs(csv=csv_path, plot=plot_path, output=output)
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry,
                                trees="simulate")
    if choice is not None:
        if dof is not None or masses or lengths or params or gravity is not None:
            raise click.UsageError("--dof, --masses, --lengths, --gravity and --params describe the planar arm; "
                                   "drop them with --urdf/--dh")
        if numeric_inertia or symbolic_geometry:
            raise click.UsageError("simulate runs the chain's generated C with the file's values as run-time "
                                   "parameters: --numeric-inertia and --symbolic-geometry do not apply")
        if snap != 1e-9:
            raise click.BadParameter("simulate derives the chain with the default snap (1e-9)",
                                     param_hint="'--snap'")
        bad = [c for c in controllers if c not in _CHAIN_CONTROLLERS]
        if bad:
            raise click.BadParameter(f"{bad[0]!r} is the planar arm's only; for a chain choose from "
                                     f"{', '.join(_CHAIN_CONTROLLERS)}", param_hint="'--controller'")
        if backend == "python":
            raise click.BadParameter("a chain runs its generated C only; use auto or c", param_hint="'--backend'")
        arm = choice.chain
    else:
        arm = arm_from_options(dof, masses, lengths, gravity, params)
    chain = choice is not None
    accounting = accounting or ("honest" if chain else "paper")
    n = arm.dof
    label = arm.label if chain else f"{n}R arm"
    if csv_step < 0:
        raise click.BadParameter("must be >= 0", param_hint="--csv-step")
    if sweep is not None and csv_path is not None:
        raise click.UsageError("--csv writes one run's time series; it does not combine with --sweep-time-per-unit")
    pid = None
    if pid_kp or pid_kv or pid_ki:
        if not (pid_kp and pid_kv and pid_ki):
            raise click.UsageError("give all of --pid-kp, --pid-kv and --pid-ki, or none")
        pid = (pid_kp, pid_kv, pid_ki)
    given = lambda **kw: {k: v for k, v in kw.items() if v is not None}  # noqa: E731
    make_trajectory = chain_trajectory if chain else default_trajectory
    trajectory = make_trajectory(n, **given(amplitude=amplitude, frequency=frequency, phase=phase, offset=offset))
    scenario = sim.default_scenario(arm, duration, trajectory=trajectory, pid_gains=pid, kv=kv,
                                    **given(kp=kp, initial_error=initial_error,
                                            initial_rate_error=initial_rate_error))
    if hop_latency < 0:
        raise click.BadParameter(f"must be >= 0, got {hop_latency:g}", param_hint="'--hop-latency'")
    timing = sim.Timing(accounting, time_per_unit, ts, td, add_cost, mul_cost, hop_latency)
    names = tuple(dict.fromkeys(controllers)) or (_CHAIN_DEFAULT if chain else _CONTROLLERS)
    if sweep is not None:
        result = sim.sweep_time_per_unit(scenario, sweep, names, timing, plant_step, backend, divergence_limit,
                                         progress=track)
        title = f"opcount simulate: {label}, RMS error against the delay, accounting '{accounting}'"
        if plot_path is not None:
            from ..plots.simulation import save_figure, sweep_figure

            note(f"wrote {save_figure(sweep_figure(result), plot_path) or plot_path}")
        emit(result.to_pandas(), result.to_dict(), fmt, output, result.summary(), result.notes, title)
        return
    result = sim.simulate(scenario, names, timing, plant_step, backend, divergence_limit, progress=track)
    if csv_path is not None:
        from ..export import write_atomic

        write_atomic(csv_path, result.time_series(csv_step).to_csv(index=False))
        note(f"wrote {csv_path}")
    if plot_path is not None:
        from ..plots.simulation import save_figure, tracking_figure

        note(f"wrote {save_figure(tracking_figure(result), plot_path) or plot_path}")
    title = f"opcount simulate: {label}, {duration:g} s, accounting '{accounting}'"
    emit(result.to_pandas(), result.to_dict(), fmt, output, result.summary(), result.notes, title)

