"""The supervisor: starts one process per node, runs the plant loop, reaps every child.

`supervise` is the Erlang/OTP supervisor of the style guide in one function: it binds its own
sockets (one PULL for the nodes' control frames, one PULL per node for its torque), writes each
node's configuration into a private temporary folder, starts ``python -m opcount.runtime.node``
per node in its own process group (a terminal's Ctrl-C reaches the supervisor only), waits for
every HELLO, tells each node where its outgoing links end (CONNECT), waits for every READY, then
runs the cycles of `opcount.runtime.loop` and STOPs the nodes, collecting their REPORTs. A node
that exits early, says FAULT or stays silent past a deadline ends the run with `RunFault`, which
names the node and why. Whatever happens (an exception, Ctrl-C, a fault), the ``finally`` kills
every child's process group that is still alive and waits for each: no process outlives a run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import zmq

from ..errors import OpcountError
from . import wire
from .node import bind_endpoint

__all__ = ["TRANSPORTS", "RunFault", "NodeSet", "python_node", "supervise"]

#: Transports between processes (ZeroMQ's inproc joins threads of one process, not processes).
TRANSPORTS = ("ipc", "tcp")


class RunFault(OpcountError):
    """The distributed run failed: a node did not start, died, faulted or timed out."""


@dataclass
class NodeSet:
    """The running node processes and the supervisor's sockets (what `loop` drives)."""

    dof: int
    ctx: zmq.Context
    control: zmq.Socket
    torques: list
    samples: list = field(default_factory=list)
    procs: list = field(default_factory=list)
    pids: dict = field(default_factory=dict)
    stderr: list = field(default_factory=list)
    timeout: float = 5.0
    endpoints: dict = field(default_factory=dict)  # node -> its HELLO (sample and inbound link endpoints)

    def check_alive(self) -> None:
        for j, proc in enumerate(self.procs, start=1):
            code = proc.poll()
            if code is not None:
                raise RunFault(f"node K{j} exited with status {code}: {_last_line(self.stderr[j - 1])}")

    def control_frames(self, timeout_s: float):
        """Control frames (kind, document) within `timeout_s`; a FAULT raises `RunFault`."""
        if not self.control.poll(max(1, int(1000 * timeout_s))):
            return None
        msg = wire.decode(self.control.recv())
        doc = msg.document()
        if msg.kind == wire.FAULT:
            # A neighbour's timeout is often the echo of a node that died: name the dead too.
            dead = [f"K{j} exited with status {proc.poll()}" for j, proc in enumerate(self.procs, start=1)
                    if proc.poll() is not None and j != doc.get("node")]
            raise RunFault(f"node K{doc.get('node')} faulted: {doc.get('error')}"
                           + (f" ({'; '.join(dead)})" if dead else ""))
        return msg.kind, doc


def _last_line(path: Path) -> str:
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        lines = []
    return lines[-1] if lines else "(no message)"


def _reap(procs) -> None:
    for proc in procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except OSError:
                pass
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL cannot be ignored
            proc.kill()
            proc.wait()


def python_node(j: int, cfg: dict, path: Path) -> list[str]:
    """The command of a Python-hosted node (`opcount.runtime.node`) reading its configuration at `path`."""
    return [sys.executable, "-m", "opcount.runtime.node", str(path)]


def supervise(configs: list[dict], transport: str, body, timeout: float = 5.0, startup: float = 60.0,
              probe=None, launch=python_node, exits: dict | None = None) -> tuple[object, list[dict], dict]:
    """Start a node per entry of `configs`, connect them, run ``body(nodes)`` and stop them.

    Returns ``(body's result, the nodes' reports, pids)``. `configs` are the node configurations
    without the endpoints and folders this function adds. `probe(nodes)`, if given, is called once
    every node is READY (a test looks at the process table, or sends a bad frame, there).
    ``launch(j, cfg, path)`` gives node j's command line from its full configuration (written as
    JSON at `path`): a Python-hosted node by default, a generated agent program
    (`opcount.runtime.agents.agent_launcher`) instead. `exits`, if given, receives each node's exit
    status once it has been reaped (None: it had to be killed).
    """
    if transport not in TRANSPORTS:
        raise OpcountError(f"unknown transport {transport!r}; choose from {', '.join(TRANSPORTS)}")
    dof = len(configs)
    procs: list[subprocess.Popen] = []
    ctx = zmq.Context()
    sockets: list = []

    def socket(kind):
        s = ctx.socket(kind)
        s.setsockopt(zmq.LINGER, 0)
        sockets.append(s)
        return s

    with tempfile.TemporaryDirectory(prefix="opcount-run-") as folder:
        try:
            control = socket(zmq.PULL)
            control_ep = bind_endpoint(control, transport, folder, "supervisor")
            torques, torque_eps = [], []
            for j in range(1, dof + 1):
                s = socket(zmq.PULL)
                torque_eps.append(bind_endpoint(s, transport, folder, f"torque-{j}"))
                torques.append(s)
            nodes = NodeSet(dof, ctx, control, torques, timeout=timeout)
            for j, cfg in enumerate(configs, start=1):
                cfg = {**cfg, "node": j, "transport": transport, "dir": folder, "control": control_ep,
                       "torque": torque_eps[j - 1], "timeout": timeout, "startup": startup}
                path = Path(folder) / f"node-{j}.json"
                path.write_text(json.dumps(cfg), encoding="utf-8")
                err = Path(folder) / f"node-{j}.err"
                nodes.stderr.append(err)
                with open(err, "wb") as fh:
                    procs.append(subprocess.Popen(launch(j, cfg, path),
                                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=fh,
                                                  process_group=0))
            nodes.procs = procs
            hellos = _gather(nodes, wire.HELLO, startup, "HELLO")
            nodes.pids = {j: hellos[j]["pid"] for j in hellos}
            nodes.endpoints = hellos
            for j in range(1, dof + 1):
                s = socket(zmq.PUSH)
                s.setsockopt(zmq.SNDTIMEO, int(1000 * timeout))
                s.connect(hellos[j]["sample"])
                nodes.samples.append(s)
            for j, cfg in enumerate(configs, start=1):
                out = {link: hellos[int(link.split(">")[1])]["links"][link] for link in cfg["outgoing"]}
                nodes.samples[j - 1].send(wire.encode_json(wire.CONNECT, 0, {"links": out}))
            _gather(nodes, wire.READY, startup, "READY")
            if probe is not None:
                probe(nodes)
            result = body(nodes)
            for s in nodes.samples:
                s.send(wire.encode_json(wire.STOP, 0, {}))
            reports = _gather(nodes, wire.REPORT, max(timeout, 10.0), "REPORT", exits_ok=True)
            for proc in procs:
                try:
                    proc.wait(timeout=timeout)
                except subprocess.TimeoutExpired:
                    pass
            if exits is not None:
                exits.update({j: proc.poll() for j, proc in enumerate(procs, start=1)})
            return result, [reports[j] for j in range(1, dof + 1)], nodes.pids
        finally:
            _reap(procs)
            for s in sockets:
                s.close(0)
            ctx.term()


def _gather(nodes: NodeSet, kind: int, timeout: float, what: str, exits_ok: bool = False) -> dict[int, dict]:
    """One control frame of `kind` from every node within `timeout` seconds."""
    got: dict[int, dict] = {}
    deadline = time.monotonic() + timeout
    while len(got) < nodes.dof:
        left = deadline - time.monotonic()
        if left <= 0:
            missing = [j for j in range(1, nodes.dof + 1) if j not in got]
            why = "; ".join(f"K{j} exited with status {nodes.procs[j - 1].poll()}: "
                            f"{_last_line(nodes.stderr[j - 1])}" for j in missing
                            if nodes.procs[j - 1].poll() is not None)
            raise RunFault(f"no {what} from {', '.join(f'K{j}' for j in missing)} within {timeout:g} s"
                           + (f" ({why})" if why else ""))
        frame = nodes.control_frames(min(left, 0.2))
        if frame is None:
            if not exits_ok:
                nodes.check_alive()
            continue
        got_kind, doc = frame
        if got_kind == kind:
            got[int(doc["node"])] = doc
    return got
