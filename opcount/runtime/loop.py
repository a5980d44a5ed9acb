"""The plant's side of the loop: sample every joint, send each node its sample, apply the torques.

Two clocks:

* `lockstep`: cycle k samples the plant at simulated time k T_s, sends the samples, waits for all
  N torques of cycle k and then advances the plant by T_s holding them (zero-order hold, applied
  at once: simulated time does not depend on how long the nodes took, so a run is reproducible).
* `realtime`: the clock ticks at wall time t0 + k T_s (CLOCK_MONOTONIC; the plant process sleeps
  between ticks, it never spins: it shares the cores with the nodes). A receiver thread reads
  each torque the moment it arrives and stamps it; at each tick the plant is integrated up to the
  tick with every torque taking effect at its arrival stamp (zero-order hold per joint). Before
  the first torque of a joint arrives its torque is 0. A torque (one joint, one cycle) that
  arrives more than T_s after its cycle's sample, or never, is a deadline miss
  (`LoopRecord.misses` counts torques, up to N per cycle); a sample sent more than T_s after its
  tick is an overrun of the plant process itself. At most one cycle is in flight: a tick at
  which a torque of the previous cycle is still missing sends no sample (`LoopRecord.skipped`;
  the torques are held), so a scheme slower than T_s runs at its own pace instead of queueing
  samples without bound, and every node sees the same cycles in order. The clock runs
  ``cycles`` ticks; the cycles actually sampled are the record's rows.

Both return a `LoopRecord`: per cycle the samples sent, the stamps, the torques and when each
arrived. Torque frames of the wrong version, size or cycle are refused and counted.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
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
    skipped: int = 0  # real time: ticks at which the previous cycle was still in flight (no sample sent)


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
    tau = [0.0] * n
    ts_ns = int(round(ts * 1e9))
    t0 = time.monotonic_ns() + 10 * ts_ns
    last = t0  # wall time up to which the plant has been integrated
    arrivals: deque = deque()  # (arrival ns, cycle, joint, tau) from the receiver thread
    faults: list = []
    stop = threading.Event()

    def receiver():
        """Reads every torque the moment it arrives (its stamp is exact) while the main thread
        sleeps until the next tick; only this thread touches the torque and control sockets."""
        poller = _poller(nodes)
        try:
            while not stop.is_set():
                ready = dict(poller.poll(20))
                if nodes.control in ready:
                    nodes.control_frames(0.001)
                for sock in nodes.torques:
                    if sock in ready:
                        got = _take(nodes, sock, rec.errors, cycles)
                        if got is not None:
                            arrivals.append((got[3], got[0], got[1], got[2]))
        except Exception as exc:  # a FAULT or a dead socket: the main thread raises it
            faults.append(exc)

    def apply(until_ns):
        """Integrate the plant up to `until_ns`, each torque taking effect at its arrival stamp."""
        nonlocal last
        while arrivals and arrivals[0][0] <= until_ns:
            now, k, j, value = arrivals.popleft()
            if rec.arrived[k, j - 1]:
                rec.errors["cycle"] = rec.errors.get("cycle", 0) + 1
                continue
            if now > last:
                _integrate(step, x, tau, (now - last) * 1e-9)
                last = now
            rec.torques[k, j - 1], rec.arrived[k, j - 1] = value, now
            tau[j - 1] = value
            if now > rec.sent[k] + ts_ns:
                rec.misses += 1
        if until_ns > last:
            _integrate(step, x, tau, (until_ns - last) * 1e-9)
            last = until_ns

    thread = threading.Thread(target=receiver, name="opcount-torques", daemon=True)
    thread.start()
    sent = 0  # cycles sent: at most one in flight, so every node sees the same cycles, in order
    try:
        ks = range(cycles)
        for tick_index in (progress(ks) if progress else ks):
            tick = t0 + tick_index * ts_ns
            wait = tick - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait * 1e-9)
            if faults:
                raise faults[0]
            apply(tick)
            if time.monotonic_ns() - tick > ts_ns:
                rec.overruns += 1
            if sent and (rec.arrived[sent - 1] == 0).any():
                rec.skipped += 1  # the previous cycle is still in flight: this tick samples nothing
                continue
            k = sent
            q_des, qd_des, qdd_des = trajectory.at((tick - t0) * 1e-9)
            q, qd = x[:n].tolist(), x[n:].tolist()
            rec.samples[k] = (q, qd, q_des, qd_des, qdd_des)
            rec.states[k] = x
            rec.times[k] = (tick - t0) * 1e-9
            rec.sent[k] = time.monotonic_ns()
            _send_samples(nodes, k, q, qd, q_des, qd_des, qdd_des)
            sent += 1
        end = time.monotonic() + nodes.timeout
        while sent and time.monotonic() < end:
            apply(time.monotonic_ns())
            if not (rec.arrived[sent - 1] == 0).any():
                break
            if faults:
                raise faults[0]
            time.sleep(0.001)
    finally:
        stop.set()
        thread.join(5)
    for name in ("samples", "sent", "torques", "arrived", "states", "times"):
        setattr(rec, name, getattr(rec, name)[:sent])
    rec.misses += int((rec.arrived == 0).sum())
    return rec
