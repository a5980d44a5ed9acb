"""`opcount run`: the distributed controller run for real, one process per node (`opcount.runtime`)."""

from __future__ import annotations

import contextlib
import math
import tempfile
from pathlib import Path

import click

from ..export import check_distinct_outputs, check_writable
from .chain_options import chain_from_options, chain_options
from .options import DEFAULT_DOF, checked, dof_option, output_options
from .render import emit, note, track

__all__ = ["command", "MAX_NODES", "measured_table"]

#: At most this many node processes per run (a bounded number of processes and sockets).
MAX_NODES = 24
_FORMS = ("recursive", "central", "cse", "tree")  # opcount.runtime.runner.RUN_FORMS


def _seconds(ctx, param, value):
    if value is None:
        return None
    try:
        x = float(value)
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a number of seconds", param=param) from None
    if not (math.isfinite(x) and x > 0):
        raise click.BadParameter(f"must be a positive number of seconds, got {value}", param=param)
    return x


def _cycles(ctx, param, value):
    if value is None:
        return None
    try:
        n = int(value)
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a whole number", param=param) from None
    if not 1 <= n <= 10_000_000:
        raise click.BadParameter(f"must be between 1 and 10000000, got {value}", param=param)
    return n


def measured_table(run):
    """Measured beside predicted (µs): latency (against the timing model, and against its upper bound with
    the nodes sharing the machine's cores), the busiest processor's compute, the period held."""
    import pandas as pd

    from ..runtime.measure import stats

    m = run.measurement
    pred = m.predicted
    rows = []
    for name, values, predicted in (
        ("latency: sample sent to last torque back", m.latency, pred.get("latency")),
        ("latency, processors shared (model + W/P)", m.latency, pred.get("latency_cores_high")),
        ("busiest processor: compute per cycle", m.busiest, pred.get("busiest_cpu")),
        ("period held (model: pipelined period)", m.period, pred.get("period")),
    ):
        s = stats(values)
        rows.append({"quantity": name, "measured_median_us": s["median"] * 1e6, "measured_p99_us": s["p99"] * 1e6,
                     "predicted_us": None if predicted is None else predicted * 1e6,
                     "ratio": None if predicted is None else s["median"] / predicted})
    return pd.DataFrame(rows, columns=["quantity", "measured_median_us", "measured_p99_us", "predicted_us", "ratio"])


@click.command("run")
@dof_option()
@click.option("--form", type=click.Choice(list(_FORMS)), default="recursive", show_default=True,
              help="Scheme: the recursive split, the central controller, or the paper's per-joint scheme "
                   "(cse; tree runs the same generated C).")
@click.option("--transport", type=str, default="ipc", show_default=True,
              help="ZeroMQ transport between the processes: ipc (Unix sockets in a private folder) or tcp "
                   "(127.0.0.1, free ports).")
@click.option("--clock", type=str, default="lockstep", show_default=True,
              help="lockstep (the plant waits for every torque, then advances T_s: reproducible) or realtime "
                   "(the wall clock samples every T_s; torques applied as they arrive).")
@click.option("--ts", type=str, callback=_seconds, default=None,
              help="Sampling period T_s in s (default: 1e-3 in lock-step; in real time twice the calibrated "
                   "model's loop latency).")
@click.option("--cycles", type=str, callback=_cycles, default=None, help="Control cycles to run (default 200).")
@click.option("--duration", type=str, callback=_seconds, default=None, help="Or: seconds of (simulated) time to run.")
@click.option("--timeout", type=str, callback=_seconds, default="5", show_default=True,
              help="Deadline of every receive, in s.")
@click.option("--calibrate/--no-calibrate", default=True, show_default=True,
              help="Measure the transport and the compiled controllers first and print the timing model's "
                   "prediction beside the measurement.")
@click.option("--csv", "csv_path", type=str, callback=checked(check_writable), default=None,
              help="Write one row per cycle (time, latency, period, torques, angles) to FILE.")
@click.option("--agents-c", "agents_c", is_flag=True,
              help="Run the generated C agent programs (opcount generate --agents; built here with make agents "
                   "against libzmq) instead of the Python-hosted nodes.")
@chain_options
@output_options
def command(dof, form, transport, clock, ts, cycles, duration, timeout, calibrate, csv_path, agents_c, urdf,
            dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, fmt, output):
    """Run a scheme's controllers as one OS process per joint over ZeroMQ, and measure it against the model."""
    from ..runtime.runner import CLOCKS
    from ..runtime.supervisor import TRANSPORTS

    check_distinct_outputs(csv=csv_path, output=output)
    if transport not in TRANSPORTS:
        raise click.BadParameter(f"unknown transport {transport!r}; choose from {', '.join(TRANSPORTS)} "
                                 "(inproc joins threads of one process, not processes)", param_hint="'--transport'")
    if clock not in CLOCKS:
        raise click.BadParameter(f"unknown clock {clock!r}; choose from {', '.join(CLOCKS)}", param_hint="'--clock'")
    if cycles is not None and duration is not None:
        raise click.UsageError("give --cycles or --duration, not both")
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, trees="run")
    if choice is not None and dof is not None:
        raise click.UsageError("--dof does not apply with --urdf/--dh (the file fixes N)")
    if choice is not None and (numeric_inertia or symbolic_geometry):
        raise click.UsageError("--numeric-inertia and --symbolic-geometry are not run yet (the runtime derives "
                               "the chain with symbolic inertia and numeric geometry)")
    arm = choice.chain if choice is not None else (DEFAULT_DOF if dof is None else dof)
    n = arm.dof if choice is not None else arm
    if n > MAX_NODES:
        raise click.BadParameter(f"at most {MAX_NODES} node processes per run, got N = {n}", param_hint="'--dof'")
    from ..runtime.runner import run_controller

    calibration = None
    if calibrate or (clock == "realtime" and ts is None):
        calibration = _calibrate(arm, form, transport)
    if ts is None:
        ts = 1e-3 if clock == "lockstep" else 2 * calibration.predict(_plan(arm, form))["latency"]
        if clock == "realtime":
            note(f"T_s = {ts * 1e6:.0f} µs: twice the calibrated model's loop latency")
    elif clock == "realtime" and calibration is not None:
        floor = calibration.predict(_plan(arm, form))["latency"]
        if ts < floor:
            raise click.BadParameter(f"T_s = {ts:g} s is below the calibrated loop latency {floor:.3g} s: every "
                                     "cycle would miss its deadline", param_hint="'--ts'")
    if cycles is None and duration is None:
        cycles = 200
    with _agents(agents_c, arm, form) as agents:
        run = run_controller(arm, form, transport, ts, cycles, duration, clock, timeout, calibration,
                             progress=lambda ks: track(ks, len(ks), f"{form}: cycles"), agents=agents)
    kind = "C agent" if agents_c else "node"
    notes = [f"{run.dof} {kind} processes (pids {', '.join(str(p) for p in run.summary()['node_pids'])}), "
             f"{transport}, {clock} clock, T_s = {run.ts:g} s, {run.cycles} cycles"]
    if clock == "lockstep":
        notes.append(f"torques vs the one-process generated C: max |difference| = {run.max_deviation:.3g}")
    wrong = [m for m in run.messages if m["sent"] != m["plan_per_cycle"] * run.cycles
             or m["received"] != m["plan_per_cycle"] * run.cycles]
    notes.append("messages per link equal the Plan's" if not wrong else
                 "messages per link differ from the Plan's on " + ", ".join(m["link"] for m in wrong))
    if run.refused:
        notes.append("refused frames: " + ", ".join(f"{k} {v}" for k, v in sorted(run.refused.items())))
    if clock == "realtime":
        notes.append(f"deadline misses (torques later than T_s): {run.record.misses}; ticks skipped with a cycle "
                     f"still in flight: {run.record.skipped}; overruns of the plant: {run.record.overruns}")
    if calibration is not None:
        c = calibration
        notes.append(f"calibration ({transport}): hop {c.hop_latency * 1e6:.1f} µs + {c.per_scalar * 1e9:.2f} ns per "
                     f"scalar, {c.time_per_unit * 1e9:.2f} ns per cost unit (per call {c.per_call * 1e6:.2f} µs)")
    if csv_path is not None:
        from ..export import write_atomic

        write_atomic(csv_path, run.to_pandas().to_csv(index=False))
    title = f"opcount run: {run.arm_label}, form {form}, one process per joint"
    emit(measured_table(run), run.to_dict(), fmt, output, None, notes, title)


@contextlib.contextmanager
def _agents(wanted: bool, arm, form: str):
    """The C agents of `form` on `arm`, built in a private folder for this run (None: Python nodes)."""
    if not wanted:
        yield None
        return
    from ..runtime.agentbuild import build_agents
    from ..runtime.agents import AGENT_FORMS

    if form not in AGENT_FORMS:
        raise click.BadParameter(f"C agents run {', '.join(AGENT_FORMS)}, not {form!r}", param_hint="'--form'")
    note(f"building the C agents of {form} (make agents)")
    with tempfile.TemporaryDirectory(prefix="opcount-agents-") as folder:
        yield build_agents(arm, form, Path(folder) / "agents")


def _plan(arm, form):
    from ..runtime.runner import prepare

    return prepare(arm, form).plan


def _calibrate(arm, form, transport):
    from ..runtime.runner import calibrate_for

    return calibrate_for(arm, form, transport)
