"""The plant's side of the loop: sample every joint, send each node its sample, apply the torques.

Two clocks:

* `lockstep`: cycle k samples the plant at simulated time k T_s, sends the samples, waits for all
  N torques of cycle k and then advances the plant by T_s holding them (zero-order hold, applied
  at once: simulated time does not depend on how long the nodes took, so a run is reproducible).
* `realtime`: cycle k samples at wall time t0 + k T_s (CLOCK_MONOTONIC); each torque is applied
  the moment it arrives (zero-order hold per joint) and the plant is integrated between events up
  to the wall clock. Before the first torque of a joint arrives its torque is 0. A torque (one
  joint, one cycle) that arrives more than T_s after its cycle's sample, or never, is a deadline
  miss (`LoopRecord.misses` counts torques, up to N per cycle); a sample sent more than T_s after
  its tick is an overrun of the plant process itself.

Both return a `LoopRecord`: per cycle the samples sent, the stamps, the torques and when each
arrived. Torque frames of the wrong version, size or cycle are refused and counted.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import zmq

from . import wire
from .supervisor import NodeSet, RunFault

__all__ = ["LoopRecord", "lockstep", "realtime", "MAX_PLANT_STEP"]

#: Longest RK4 step of the plant (s).
MAX_PLANT_STEP = 1e-4


@dataclass
class LoopRecord:
    clock: str
    ts: float
    samples: np.ndarray  # (cycles, 5, N): q, qd, q_des, qd_des, qdd_des sent in each cycle
    sent: np.ndarray  # (cycles,) monotonic ns just before the first sample of the cycle was sent
    torques: np.ndarray  # (cycles, N)
    arrived: np.ndarray  # (cycles, N) monotonic ns when tau_j of the cycle reached the plant (0: never)
    states: np.ndarray  # (cycles, 2N): the plant state sampled
    times: np.ndarray  # (cycles,) simulated (lock-step) or wall (real-time, from t0) time of each sample
    errors: dict = field(default_factory=dict)
    misses: int = 0
    overruns: int = 0


_ROWS = 64  # rows of the plant's trace buffer: a longer stretch is integrated in chunks


def _integrate(step, x, tau, dt):
    if dt <= 0:
        return
    n = max(1, math.ceil(dt / MAX_PLANT_STEP))
    h = dt / n
    while n > 0:
        chunk = min(n, _ROWS)
        if step(tau, h, chunk, 0) >= 0:
            raise RunFault("the plant's state is no longer finite (the arm diverged)")
        n -= chunk


def _send_samples(nodes: NodeSet, k: int, q, qd, q_des, qd_des, qdd_des) -> None:
    for j in range(nodes.dof):
        nodes.samples[j].send(wire.encode(wire.SAMPLE, 0, j + 1, k, (q[j], qd[j], q_des[j], qd_des[j], qdd_des[j])))


def _poller(nodes: NodeSet) -> zmq.Poller:
    poller = zmq.Poller()
    for s in nodes.torques:
        poller.register(s, zmq.POLLIN)
    poller.register(nodes.control, zmq.POLLIN)
    return poller


def _take(nodes: NodeSet, sock, errors: dict, cycles: int):
    """One torque frame from `sock`: (cycle, joint, tau, arrival ns) or None if refused."""
    frame = sock.recv()
    now = time.monotonic_ns()
    try:
        msg = wire.decode(frame, wire.TORQUE, 1)
        if not 0 <= msg.cycle < cycles or not 1 <= msg.message <= nodes.dof:
            raise wire.WireError("cycle", f"torque of cycle {msg.cycle}, joint {msg.message}")
    except wire.WireError as exc:
        errors[exc.reason] = errors.get(exc.reason, 0) + 1
        return None
    return msg.cycle, msg.message, msg.scalars()[0], now


def _new_record(clock, ts, cycles, n) -> LoopRecord:
    return LoopRecord(clock, ts, np.zeros((cycles, 5, n)), np.zeros(cycles, np.int64), np.full((cycles, n), np.nan),
                      np.zeros((cycles, n), np.int64), np.zeros((cycles, 2 * n)), np.zeros(cycles))


def lockstep(nodes: NodeSet, plant, x0, trajectory, ts: float, cycles: int, progress=None) -> LoopRecord:
    n = nodes.dof
    x = np.array(x0, dtype=float)
    step = plant.integrator(x, np.zeros((_ROWS, 2 * n)))
    rec = _new_record("lockstep", ts, cycles, n)
    poller = _poller(nodes)
    ks = range(cycles)
    for k in (progress(ks) if progress else ks):
        t = k * ts
        q_des, qd_des, qdd_des = trajectory.at(t)
        q, qd = x[:n].tolist(), x[n:].tolist()
        rec.samples[k] = (q, qd, q_des, qd_des, qdd_des)
        rec.states[k] = x
        rec.times[k] = t
        rec.sent[k] = time.monotonic_ns()
        _send_samples(nodes, k, q, qd, q_des, qd_des, qdd_des)
        missing = n
        deadline = time.monotonic() + nodes.timeout
        while missing:
            left = deadline - time.monotonic()
            ready = dict(poller.poll(max(1, int(1000 * left)))) if left > 0 else {}
            if not ready:
                nodes.check_alive()
                late = [f"K{j + 1}" for j in range(n) if not rec.arrived[k, j]]
                raise RunFault(f"no torque from {', '.join(late)} for cycle {k} within {nodes.timeout:g} s")
            if nodes.control in ready:
                nodes.control_frames(0.001)  # a FAULT raises
            for sock in nodes.torques:
                if sock in ready:
                    got = _take(nodes, sock, rec.errors, cycles)
                    if got is None or got[0] != k or rec.arrived[k, got[1] - 1]:
                        if got is not None:
                            rec.errors["cycle"] = rec.errors.get("cycle", 0) + 1
                        continue
                    _, j, tau, now = got
                    rec.torques[k, j - 1], rec.arrived[k, j - 1] = tau, now
                    missing -= 1
        _integrate(step, x, rec.torques[k].tolist(), ts)
    return rec


def realtime(nodes: NodeSet, plant, x0, trajectory, ts: float, cycles: int, progress=None) -> LoopRecord:
    n = nodes.dof
    x = np.array(x0, dtype=float)
    step = plant.integrator(x, np.zeros((_ROWS, 2 * n)))
    rec = _new_record("realtime", ts, cycles, n)
    poller = _poller(nodes)
    tau = [0.0] * n
    ts_ns = int(round(ts * 1e9))
    t0 = time.monotonic_ns() + 10 * ts_ns
    last = t0  # wall time up to which the plant has been integrated

    def advance(until_ns):
        nonlocal last
        _integrate(step, x, tau, (until_ns - last) * 1e-9)
        last = until_ns

    def receive(until_ns):
        """Apply torques as they arrive until `until_ns`."""
        while True:
            left = until_ns - time.monotonic_ns()
            if left <= 0:
                return
            ready = dict(poller.poll(max(0, left // 1_000_000)))  # ms granularity, then spin
            if not ready and left < 1_000_000:
                ready = dict(poller.poll(0))
            if nodes.control in ready:
                nodes.control_frames(0.001)
            for sock in nodes.torques:
                if sock in ready:
                    got = _take(nodes, sock, rec.errors, cycles)
                    if got is None:
                        continue
                    k, j, value, now = got
                    if rec.arrived[k, j - 1]:
                        rec.errors["cycle"] = rec.errors.get("cycle", 0) + 1
                        continue
                    if max(now, t0) > last:
                        advance(max(now, t0))
                    rec.torques[k, j - 1], rec.arrived[k, j - 1] = value, now
                    tau[j - 1] = value
                    if k + 1 < cycles and now > rec.sent[k] + ts_ns:
                        rec.misses += 1

    ks = range(cycles)
    for k in (progress(ks) if progress else ks):
        tick = t0 + k * ts_ns
        receive(tick)
        advance(max(tick, last))
        now = time.monotonic_ns()
        if now - tick > ts_ns:
            rec.overruns += 1
        q_des, qd_des, qdd_des = trajectory.at((tick - t0) * 1e-9)
        q, qd = x[:n].tolist(), x[n:].tolist()
        rec.samples[k] = (q, qd, q_des, qd_des, qdd_des)
        rec.states[k] = x
        rec.times[k] = (tick - t0) * 1e-9
        rec.sent[k] = time.monotonic_ns()
        _send_samples(nodes, k, q, qd, q_des, qd_des, qdd_des)
    end = time.monotonic_ns() + int(nodes.timeout * 1e9)
    while (rec.arrived[-1] == 0).any() and time.monotonic_ns() < end:
        receive(min(end, time.monotonic_ns() + 10_000_000))
    never = int((rec.arrived == 0).sum())
    rec.misses += never
    return rec
