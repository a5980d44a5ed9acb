"""The distributed controller run for real, measured beside the calibrated timing model (run by hand).

    python benchmarks/bench_runtime.py [--reps R] [--cycles C] [--transport ipc|tcp] [--ur5] [N ...]

For each arm (the planar N-R arms given, default 3 and 6; the UR5 from example-robot-data with
--ur5) and scheme (recursive, central, cse) it runs R lock-step runs of C cycles, one process per
joint, each after a fresh calibration (`opcount.runtime.calibrate`), and prints the median over
the runs of: the loop latency measured (median and p99 per run) and predicted, their ratio, the
busiest processor's compute per cycle measured and predicted, the period held (lock-step: not
pipelined) and the model's pipelined period; the spread is min..max over the R runs.
"""

from __future__ import annotations

import argparse
import os
import sysconfig
from pathlib import Path

import numpy as np

from opcount.model.arm import default_arm
from opcount.runtime.calibrate import calibrate_transport
from opcount.runtime.runner import run_controller

FORMS = ("recursive", "central", "cse")


def ur5():
    from opcount.model.urdf import chain_from_urdf

    robots = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
    return chain_from_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf", tip="tool0")


def one(arm, form, cycles, transport):
    calibrate_transport.cache_clear()
    run = run_controller(arm, form, transport, cycles=cycles, calibration="auto")
    assert run.max_deviation <= 1e-12
    s = run.summary()
    return {"lat": s["latency_median"], "p99": s["latency_p99"], "pred": s["predicted_latency"],
            "ratio": s["latency_ratio"], "busy": s["busiest_node_median"], "busy_pred": s["predicted_busiest_cpu"],
            "period": s["period_median"], "model_period": s["predicted_period"],
            "hop": run.measurement.calibration["hop_latency"], "insitu": s["insitu_predicted_latency"],
            "insitu_ratio": s["insitu_ratio"], "cores_low": s["predicted_cores_low"],
            "cores_high": s["predicted_cores_high"], "cores_ratio": s["cores_ratio"],
            "end": run.measurement.calibration["cpu_per_end"]}


def closed_loop(arm, form, duration, transport):
    """A real-time run's RMS tracking error beside `opcount simulate` with the run's measured
    median period as T_s and median latency as T_d (the central controller: the same torques)."""
    from opcount.simulation.simulate import Timing, default_scenario, simulate

    calibrate_transport.cache_clear()
    probe = run_controller(arm, form, transport, cycles=100, calibration="auto")
    ts = 2 * probe.measurement.predicted["latency"]
    run = run_controller(arm, form, transport, ts=ts, duration=duration, clock="realtime")
    rec = run.record
    err = rec.samples[:, 2, :] - rec.samples[:, 0, :]
    rms_run = float(np.sqrt(np.mean(err ** 2)))
    s = run.summary()
    period, td = s["period_median"], s["latency_median"]
    sim = simulate(default_scenario(arm, duration=duration), ["central"], Timing(ts=period, td=min(td, period)),
                   comparisons=False)
    e = sim.run("central").error
    rms_sim = float(np.sqrt(np.mean(np.asarray(e) ** 2)))
    print(f"closed loop {form}: T_s asked {ts * 1e6:.0f} µs, {run.cycles} cycles sampled, {rec.skipped} ticks skipped, "
          f"{rec.misses} torques late; measured period {period * 1e6:.0f} µs, latency {td * 1e6:.0f} µs; "
          f"RMS error real time {rms_run:.3g} rad, simulate at the measured T_s/T_d {rms_sim:.3g} rad "
          f"(ratio {rms_run / rms_sim:.2f})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dofs", nargs="*", type=int, default=[3, 6])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=300)
    ap.add_argument("--transport", default="ipc")
    ap.add_argument("--ur5", action="store_true")
    ap.add_argument("--closed-loop", type=float, default=None, metavar="SECONDS",
                    help="instead: a real-time run of SECONDS per scheme beside simulate at the measured T_s, T_d")
    args = ap.parse_args()
    if args.closed_loop:
        for label, arm in [(f"{n}R", n) for n in args.dofs] + ([("UR5", ur5())] if args.ur5 else []):
            print(label, f"load average {os.getloadavg()[0]:.2f}")
            for form in FORMS:
                closed_loop(default_arm(arm) if isinstance(arm, int) else arm, form, args.closed_loop, args.transport)
        return
    arms = [(f"{n}R", n) for n in args.dofs] + ([("UR5", ur5())] if args.ur5 else [])
    print(f"cores {os.cpu_count()}, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{args.transport}, {args.reps} runs x {args.cycles} cycles (µs; median over runs [min..max])")
    head = ("arm", "form", "hop", "latency", "p99", "predicted", "ratio", "busiest", "pred", "period", "model period",
            "in-situ predicted", "in-situ ratio", "cpu/end", "cores low", "cores high", "ratio to high")
    print(" | ".join(head))
    for label, arm in arms:
        for form in FORMS:
            rows = [one(arm, form, args.cycles, args.transport) for _ in range(args.reps)]

            def cell(key, scale=1e6, fmt="{:.0f}", rows=rows):
                v = np.array([r[key] for r in rows]) * scale
                return f"{fmt.format(np.median(v))} [{fmt.format(v.min())}..{fmt.format(v.max())}]"

            print(" | ".join([label, form, cell("hop"), cell("lat"), cell("p99"), cell("pred"),
                              cell("ratio", 1, "{:.2f}"), cell("busy", 1e6, "{:.1f}"),
                              cell("busy_pred", 1e6, "{:.1f}"), cell("period"), cell("model_period"),
                              cell("insitu"), cell("insitu_ratio", 1, "{:.2f}"), cell("end"), cell("cores_low"),
                              cell("cores_high"), cell("cores_ratio", 1, "{:.2f}")]), flush=True)


if __name__ == "__main__":
    main()
