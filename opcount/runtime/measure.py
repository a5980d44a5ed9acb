"""What a run measured, on one clock, beside what the timing model predicts.

Every stamp is ``time.monotonic_ns()`` (CLOCK_MONOTONIC). On Linux that clock is one counter for
the whole machine (it is not per process and not adjusted by NTP steps), so stamps taken in the
plant process and in every node process are directly comparable: no reconciliation is needed and
none is done. A message's transit time is its receiver's stamp when the frame was read minus the
sender's stamp in the header, just before sending.

Per cycle k:

* **latency**: the plant's stamp just before it sent the first sample of cycle k to the last
  torque of cycle k read by the plant. It spans one sample hop, the scheme's cycle (the Plan's
  tasks and messages) and one torque hop;
* **period**: between the plant's sends of cycles k and k + 1 (in lock-step that is the latency
  plus the plant's own step; in real time it is the clock's T_s with its jitter);
* **busiest node**: per node the time it spent in the generated C (its compute tasks, called
  through cffi), the largest node's; its counterpart is the model's busiest processor (the
  model's period is the busiest resource, processor or link, and assumes pipelined cycles).

With a `Calibration` the prediction is `opcount.distributed.timing.time_plan` of the same Plan
with the calibrated constants, plus the sample hop (5 scalars) and the torque hop (1 scalar):
the latency the model predicts for this loop. Ratio = measured median / predicted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..distributed.communication import Plan

__all__ = ["Measurement", "measure", "stats"]


def stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"median": float("nan"), "p99": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {"median": float(np.median(v)), "p99": float(np.percentile(v, 99)), "min": float(v.min()),
            "max": float(v.max()), "n": int(v.size)}


@dataclass(frozen=True)
class Measurement:
    """Per-cycle figures of a run (seconds) and, with a calibration, the model's prediction."""

    latency: np.ndarray
    joint_latency: np.ndarray
    period: np.ndarray
    busiest: np.ndarray
    node_busy: np.ndarray  # (cycles, N)
    compute: dict  # task -> durations
    transit: dict  # message task (or "sample K<j>") -> transit times
    predicted: dict = field(default_factory=dict)
    calibration: dict = field(default_factory=dict)
    insitu: dict = field(default_factory=dict)

    @property
    def jitter(self) -> float:
        """Standard deviation of the period (s)."""
        p = self.period[np.isfinite(self.period)]
        return float(p.std()) if p.size else float("nan")

    def summary(self) -> dict:
        lat, per, busy = stats(self.latency), stats(self.period), stats(self.busiest)
        out = {"latency_median": lat["median"], "latency_p99": lat["p99"], "period_median": per["median"],
               "period_p99": per["p99"], "jitter": self.jitter, "busiest_node_median": busy["median"]}
        if self.insitu:
            out.update({"insitu_predicted_latency": self.insitu["latency"],
                        "insitu_measured_latency": self.insitu["measured_latency"],
                        "insitu_ratio": self.insitu["measured_latency"] / self.insitu["latency"]})
        if self.predicted:
            out.update({"predicted_latency": self.predicted["latency"],
                        "latency_ratio": lat["median"] / self.predicted["latency"],
                        "predicted_period": self.predicted["period"],
                        "predicted_busiest_cpu": self.predicted["busiest_cpu"],
                        "predicted_cores_low": self.predicted["latency_cores_low"],
                        "predicted_cores_high": self.predicted["latency_cores_high"],
                        "cores_ratio": lat["median"] / self.predicted["latency_cores_high"],
                        "busiest_ratio": busy["median"] / self.predicted["busiest_cpu"]})
        return out

    def to_dict(self) -> dict:
        return {"latency": stats(self.latency), "period": stats(self.period), "jitter": self.jitter,
                "busiest_node": stats(self.busiest),
                "compute": {k: stats(v) for k, v in self.compute.items()},
                "transit": {k: stats(v) for k, v in self.transit.items()},
                "predicted": self.predicted, "calibration": self.calibration, "insitu": self.insitu}


def measure(plan: Plan, configs: list[dict], record, reports: list[dict], calibration=None) -> Measurement:
    """Figures of one run from the plant's record and the nodes' stamps (`opcount.runtime.node`)."""
    n = plan.dof
    arrived = record.arrived.astype(float)
    arrived[record.arrived == 0] = np.nan
    joint = (arrived - record.sent[:, None]) * 1e-9
    latency = np.nanmax(joint, axis=1) if joint.size else np.zeros(0)
    period = np.append(np.diff(record.sent) * 1e-9, np.nan) if len(record.sent) else np.zeros(0)
    cycles = len(record.sent)
    busy = np.full((cycles, n), np.nan)
    compute: dict[str, list] = {}
    transit: dict[str, list] = {}
    names = {i: t.name for i, t in enumerate(plan.tasks)}
    for j, (cfg, rep) in enumerate(zip(configs, reports), start=1):
        actions = cfg["actions"]
        rows = rep["stamps"][:cycles]
        for k, row in enumerate(rows):
            total = 0
            for a, action in enumerate(actions):
                t0, t1, sent = row[3 * a: 3 * a + 3]
                op = action[0]
                if op == "call":
                    compute.setdefault(action[1], []).append((t1 - t0) * 1e-9)
                    total += t1 - t0
                elif op == "recv":
                    transit.setdefault(names[action[1]], []).append((t1 - sent) * 1e-9)
                elif op == "sample":
                    transit.setdefault(f"sample K{j}", []).append((t1 - sent) * 1e-9)
            busy[k, j - 1] = total * 1e-9
    busiest = np.nanmax(busy, axis=1) if busy.size else np.zeros(0)
    predicted, cal = {}, {}
    if calibration is not None:
        predicted = calibration.predict(plan)
        cal = calibration.to_dict()
    insitu = insitu_prediction(plan, configs, record, reports) if cycles >= 8 else {}
    return Measurement(latency, joint, period, busiest, busy, {k: np.array(v) for k, v in compute.items()},
                       {k: np.array(v) for k, v in transit.items()}, predicted, cal, insitu)


def insitu_prediction(plan: Plan, configs: list[dict], record, reports: list[dict]) -> dict:
    """The timing model with constants measured in the first half of the run's own cycles,
    against the latency of the second half (held out).

    From the first half: hop_latency and per_scalar by least squares of each message's transit
    time against its scalar count (every message of every cycle), time_per_unit as the summed
    median durations of the compute tasks over their summed costs, the sample hop as the median
    over nodes and cycles of a sample's transit and the torque hop as the median time from a
    node's actuation stamp to the plant reading the torque. What this prediction gets right and
    the a-priori one does not is the effect of running the nodes together on this machine (more
    processes than cores, cold caches after each wait); what both share is the Plan's critical path.
    """
    from ..distributed.timing import TimingModel, time_plan

    cycles = len(record.sent)
    half = cycles // 2
    xs, ys, samples, torque = [], [], [], []
    compute: dict[str, list] = {}
    for j, (cfg, rep) in enumerate(zip(configs, reports), start=1):
        actions = cfg["actions"]
        for k, row in enumerate(rep["stamps"][:half]):
            for a, action in enumerate(actions):
                t0, t1, sent = row[3 * a: 3 * a + 3]
                if action[0] == "recv":
                    xs.append(len(action[3]))
                    ys.append((t1 - sent) * 1e-9)
                elif action[0] == "sample":
                    samples.append((t1 - sent) * 1e-9)
                elif action[0] == "call":
                    compute.setdefault(action[1], []).append((t1 - t0) * 1e-9)
                elif action[0] == "actuate" and record.arrived[k, j - 1]:
                    torque.append((int(record.arrived[k, j - 1]) - t0) * 1e-9)
    if len(set(xs)) > 1:
        slope, intercept = np.polyfit(np.array(xs, float), np.array(ys), 1)
        hop, per_scalar = max(0.0, float(intercept)), max(0.0, float(slope))
    else:
        hop, per_scalar = (float(np.median(ys)) if ys else 0.0), 0.0
    by_name = plan.by_name
    cost = sum(float(by_name[name].ops.cost(1, 4)) for name in compute)
    tpu = sum(float(np.median(v)) for v in compute.values()) / cost if cost else 0.0
    model = TimingModel(tpu, hop, per_scalar)
    r = time_plan(plan, model)
    sample_hop, torque_hop = float(np.median(samples)), float(np.median(torque))
    held = np.asarray(latency_of(record))[half:]
    return {"hop_latency": hop, "per_scalar": per_scalar, "time_per_unit": tpu, "sample_hop": sample_hop,
            "torque_hop": torque_hop, "latency": sample_hop + float(r.latency) + torque_hop,
            "measured_latency": float(np.nanmedian(held)), "fitted_cycles": half, "held_out_cycles": cycles - half}


def latency_of(record) -> np.ndarray:
    arrived = record.arrived.astype(float)
    arrived[record.arrived == 0] = np.nan
    return np.nanmax((arrived - record.sent[:, None]) * 1e-9, axis=1)
