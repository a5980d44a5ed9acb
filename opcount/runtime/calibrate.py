"""The timing model's constants measured on this machine, before a run, with the run's own parts.

* **transport** (`calibrate_transport`): a child process echoes DATA frames of 1 .. 64 scalars
  over the run's transport (ZeroMQ PUSH/PULL, one socket per direction, as between two nodes);
  one hop = half the round trip, which includes encoding, the send, the receiver's poll wake-up
  and decoding, as a node's hop does. A least-squares line over the sizes gives ``hop_latency``
  (intercept) and ``per_scalar`` (slope), from the medians of each size.
* **compute** (`calibrate_compute`): every compute task of the Plan, called in this process
  exactly as its node calls it (`opcount.runtime.node.compile_call`: structs filled from memory,
  the generated C through cffi, outputs read back), many times; ``time_per_unit`` = the sum of
  the tasks' median times over the sum of their costs (1 per addition, 4 per multiplication),
  so a scheme's total compute is right; the per-call overhead this averages in is reported
  apart (`per_call`, the intercept of time against cost).

Each measurement is taken **cold**: after `GAP` (1 ms) asleep, as a node sleeps in its poll
between its turns of a cycle. Measured back to back instead (hot, also reported), a hop was
63 µs against 88 µs cold, and a node's compute call 2.8 µs against 14 µs, on this machine under
load: a process that has just woken runs on cold caches, and the one it talks to must be woken
too. The run's nodes meet the cold figures, so the prediction uses them.

`Calibration.predict(plan)` prices the Plan with `opcount.distributed.timing.time_plan` and adds
the loop's two hops (the sample to each node, 5 scalars; the torque back, 1 scalar). The timing
model gives every node its own processor; here N + 1 processes share the machine's cores, so
`predict` also states the cycle's processor work per core (`work_per_core`: compute plus the
calibrated processor time of every message end, over the cores) and the two bounds of a task
graph on that many processors (Graham): ``latency_cores_low`` = max(latency, work per core) and
``latency_cores_high`` = latency + work per core.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import zmq

from ..distributed.communication import Plan
from ..distributed.timing import TimingModel, time_plan
from . import wire
from .node import bind_endpoint, compile_call
from .supervisor import RunFault, _reap

__all__ = ["Calibration", "calibrate_transport", "calibrate_compute", "calibrate"]

SIZES = (1, 4, 16, 64)
#: Seconds asleep before each calibration measurement (see the module docstring).
GAP = 1e-3


@dataclass(frozen=True)
class Calibration:
    """Measured timing constants (seconds)."""

    transport: str
    hop_latency: float
    per_scalar: float
    time_per_unit: float
    per_call: float = 0.0
    hop_spread: float = 0.0  # p90 - p10 of the one-scalar hop
    hot_hop_latency: float = 0.0  # the same measured back to back (for comparison; not used)
    hot_time_per_unit: float = 0.0
    gap: float = GAP
    cpu_per_end: float = 0.0  # processor time per message end (a send or a receive), both processes
    cores: int = 1

    @property
    def model(self) -> TimingModel:
        return TimingModel(self.time_per_unit, self.hop_latency, self.per_scalar)

    def hop(self, scalars: int) -> float:
        return self.hop_latency + self.per_scalar * scalars

    def predict(self, plan: Plan) -> dict:
        r = time_plan(plan, self.model)
        loop = self.hop(5) + float(r.latency) + self.hop(1)
        cpu = max((b for res, b in r.busy if res[0] == "cpu"), default=0)
        # Processor work of one cycle on the machine's cores: compute plus every message end
        # (the Plan's messages, the N samples and the N torques, each sent and received).
        compute = sum(float(t.ops.cost(1, 4)) * self.time_per_unit for t in plan.computes)
        ends = 2 * (len(plan.messages) + 2 * plan.dof)
        work = (compute + ends * self.cpu_per_end) / max(1, self.cores)
        return {"latency": loop, "plan_latency": float(r.latency), "period": float(r.period),
                "busiest_cpu": float(cpu), "work_per_core": work, "latency_cores_low": max(loop, work),
                "latency_cores_high": loop + work,
                "bottleneck": r.bottleneck, "critical_path": list(r.critical_path)}

    def to_dict(self) -> dict:
        return {"transport": self.transport, "hop_latency": self.hop_latency, "per_scalar": self.per_scalar,
                "time_per_unit": self.time_per_unit, "per_call": self.per_call, "hop_spread": self.hop_spread,
                "hot_hop_latency": self.hot_hop_latency, "hot_time_per_unit": self.hot_time_per_unit,
                "gap": self.gap, "cpu_per_end": self.cpu_per_end, "cores": self.cores}


@lru_cache(maxsize=8)
def calibrate_transport(transport: str = "ipc", repeats: int = 150, timeout: float = 10.0, gap: float = GAP) -> tuple:
    """(hop_latency, per_scalar, spread of the 1-scalar hop, processor time per message end) of
    `transport` on this machine, each round trip after `gap` seconds asleep (0: back to back).

    The processor time is both processes' (this one's `time.process_time`, the echo's utime and
    stime from /proc, in clock ticks) over the round trips, divided by their 4 message ends."""
    ctx = zmq.Context()
    pull, push = ctx.socket(zmq.PULL), ctx.socket(zmq.PUSH)
    for s in (pull, push):
        s.setsockopt(zmq.LINGER, 0)
    procs = []
    try:
        with tempfile.TemporaryDirectory(prefix="opcount-calibrate-") as folder:
            back = bind_endpoint(pull, transport, folder, "back")
            cfg = Path(folder) / "echo.json"
            cfg.write_text(json.dumps({"transport": transport, "dir": folder, "back": back, "timeout": timeout}))
            procs.append(subprocess.Popen([sys.executable, "-m", "opcount.runtime.echo", str(cfg)],
                                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, process_group=0))
            if not pull.poll(int(1000 * timeout)):
                raise RunFault(f"the calibration's echo process did not start within {timeout:g} s")
            push.connect(wire.decode(pull.recv(), wire.HELLO).document()["endpoint"])
            medians, ones = [], []
            cpu0, echo0, trips = time.process_time(), _cpu_seconds(procs[0].pid), 0
            for size in SIZES:
                values = [0.5] * size
                times = []
                for r in range(repeats + 30):
                    if gap:
                        time.sleep(gap)
                    t0 = time.monotonic_ns()
                    push.send(wire.encode(wire.DATA, 0, 0, r, values))
                    if not pull.poll(int(1000 * timeout)):
                        raise RunFault("the calibration's echo process stopped answering")
                    wire.decode(pull.recv(), wire.DATA, size)
                    trips += 1
                    if r >= 30:  # warm-up first
                        times.append((time.monotonic_ns() - t0) * 0.5e-9)
                medians.append(float(np.median(times)))
                if size == 1:
                    ones = times
            per_end = (time.process_time() - cpu0 + _cpu_seconds(procs[0].pid) - echo0) / (4 * trips)
            push.send(wire.encode_json(wire.STOP, 0, {}))
            slope, intercept = np.polyfit(np.array(SIZES, float), np.array(medians), 1)
            spread = float(np.percentile(ones, 90) - np.percentile(ones, 10))
            return max(0.0, float(intercept)), max(0.0, float(slope)), spread, per_end
    finally:
        _reap(procs)
        pull.close(0)
        push.close(0)
        ctx.term()


def _cpu_seconds(pid: int) -> float:
    """utime + stime of process `pid` (Linux /proc), in seconds."""
    import os

    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def calibrate_compute(plan: Plan, configs: list[dict], lib, params: bytes, repeats: int = 100,
                      gap: float = GAP) -> tuple:
    """(time_per_unit, per_call) of the Plan's compute tasks, each called as its node calls it,
    each call after `gap` seconds asleep (0: back to back)."""
    ffi = lib.ffi
    p = ffi.new("opc_arm_params *")
    ffi.memmove(p, params, len(params))
    by_name = plan.by_name
    medians, costs = [], []
    for cfg in configs:
        gains = ffi.new("opc_gains *", cfg["gains"])
        memory: dict[str, float] = {}
        keeps: dict = {}
        calls = []
        for action in cfg["actions"]:
            if action[0] == "call":
                calls.append((action[1], compile_call(ffi, lib.lib, p, gains, memory, keeps, action[2], action[3],
                                                      action[4])))
        # every name a call reads, at a plausible magnitude (no NaN: some C paths branch on signs)
        for action in cfg["actions"]:
            for spec in (action[3] if action[0] == "call" else ()):
                if spec[0] == "fill":
                    for _, _, name in spec[2]:
                        memory.setdefault(name, 0.3)
        for name, call in calls:
            times = []
            for r in range(repeats + 20):
                if gap:
                    time.sleep(gap)
                t0 = time.perf_counter_ns()
                call()
                if r >= 20:
                    times.append((time.perf_counter_ns() - t0) * 1e-9)
            medians.append(float(np.median(times)))
            costs.append(float(by_name[name].ops.cost(1, 4)))
    total_cost = sum(costs)
    tpu = sum(medians) / total_cost if total_cost else 0.0
    per_call = 0.0
    if len(set(costs)) > 1:
        slope, intercept = np.polyfit(np.array(costs), np.array(medians), 1)
        per_call = float(intercept)
    return tpu, per_call


def calibrate(plan: Plan, configs: list[dict], lib, params: bytes, transport: str) -> Calibration:
    """Cold constants for the prediction, hot ones beside them (see the module docstring)."""
    import os

    hop, per_scalar, spread, per_end = calibrate_transport(transport)
    hot_hop = calibrate_transport(transport, gap=0.0)[0]
    tpu, per_call = calibrate_compute(plan, configs, lib, params)
    hot_tpu = calibrate_compute(plan, configs, lib, params, gap=0.0)[0]
    return Calibration(transport, hop, per_scalar, tpu, per_call, spread, hot_hop, hot_tpu, GAP, per_end,
                       os.cpu_count() or 1)
