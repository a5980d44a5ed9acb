"""One controller node K_j as its own OS process: ``python -m opcount.runtime.node CONFIG.json``.

The supervisor (`opcount.runtime.supervisor`) writes the configuration: the node's index, the
compiled controller library and its declarations, the parameter struct's bytes, the gains, the
node's actions (`opcount.runtime.assignment`), the transport and the supervisor's endpoints.
The node then

1. loads the library with cffi (nothing is compiled here), binds one PULL socket for its samples
   and one per incoming link of the Plan, and says HELLO (its endpoints) to the supervisor;
2. on CONNECT, connects one PUSH socket per outgoing link (to the neighbour's PULL) and says READY;
3. runs its actions every cycle, in Plan order: a read of its sample, the generated C, the Plan's
   messages, the torque to the plant; every receive is a poll with a deadline;
4. on STOP sends its REPORT (message counts per link, refused frames per reason, the monotonic
   stamps of every action) and exits. A receive that times out is reported as a FAULT.

Only ZeroMQ, cffi and the standard library are imported (not SymPy): a node starts fast. Linux's
PR_SET_PDEATHSIG makes a node die with its supervisor, and every wait has a deadline, so no node
outlives a run.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import signal
import sys
import time
from collections import deque

import zmq

from . import wire

__all__ = ["main", "bind_endpoint", "compile_call"]


def bind_endpoint(sock, transport: str, folder: str, name: str) -> str:
    """Bind `sock` on a fresh endpoint: an ipc path in `folder`, or 127.0.0.1 on a free port."""
    if transport == "ipc":
        endpoint = f"ipc://{os.path.join(folder, name)}.sock"
        sock.bind(endpoint)
        return endpoint
    if transport == "tcp":
        sock.bind("tcp://127.0.0.1:0")
        return sock.getsockopt_string(zmq.LAST_ENDPOINT)
    raise ValueError(f"unknown transport {transport!r}")


class _Stopped(Exception):
    pass


class _Fault(Exception):
    pass


def _die_with_parent() -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def compile_call(ffi, lib, params, gains, memory: dict, keeps: dict, fn_name: str, arg_specs: list,
                 ret: str | None):
    """A function that runs one "call" action (`opcount.runtime.assignment`): fill the argument
    structs from `memory`, call the generated C `fn_name`, read its outputs back into `memory`.
    Structs are allocated once; `keeps` holds the structs shared between calls (a node's mem)."""
    fn = getattr(lib, fn_name)
    args, fills, reads = [], [], []
    for spec in arg_specs:
        kind = spec[0]
        if kind == "param":
            args.append(params)
        elif kind == "gains":
            args.append(gains)
        elif kind == "keep":
            args.append(keeps.setdefault(spec[2], ffi.new(spec[1])))
        elif kind == "fill":
            obj = ffi.new(spec[1])
            size = ffi.sizeof(obj[0])
            ffi.memmove(obj, ffi.new("double[]", [math.nan] * (size // 8)), size)  # never filled: NaN
            fills.append((obj, spec[2]))
            args.append(obj)
        elif kind == "read":
            obj = ffi.new(spec[1])
            reads.append((obj, spec[2]))
            args.append(obj)
        elif kind == "array":
            arr = ffi.new("double[]", spec[1])
            args.append(arr)
            reads.append((arr, [[None, k, name] for k, name in enumerate(spec[2])]))

    def call():
        for obj, spec in fills:
            for field, idx, name in spec:
                if idx < 0:
                    setattr(obj, field, memory[name])
                else:
                    getattr(obj, field)[idx] = memory[name]
        value = fn(*args)
        for obj, spec in reads:
            for field, idx, name in spec:
                memory[name] = obj[idx] if field is None else getattr(obj, field)
        if ret is not None:
            memory[ret] = value

    return call


class Node:
    def __init__(self, config: dict) -> None:
        import cffi

        self.cfg = config
        self.j = config["node"]
        self.timeout_ms = int(1000 * config["timeout"])
        self.ffi = ffi = cffi.FFI()
        ffi.cdef(config["cdef"])
        self.lib = ffi.dlopen(config["library"])
        raw = bytes.fromhex(config["params"])
        self.params = ffi.new("opc_arm_params *")
        if ffi.sizeof("opc_arm_params") != len(raw):
            raise _Fault(f"parameter struct of {len(raw)} bytes, the library's has {ffi.sizeof('opc_arm_params')}")
        ffi.memmove(self.params, raw, len(raw))
        self.gains = ffi.new("opc_gains *", config["gains"])
        self.errors = {reason: 0 for reason in (*wire.REASONS, "timeout")}
        self.received: dict[str, int] = {}
        self.sent: dict[str, int] = {}
        self.memory: dict[str, float] = {}
        self.pending: deque = deque()
        self.ctx = zmq.Context()
        self.control = self._socket(zmq.PUSH)
        self.control.setsockopt(zmq.LINGER, 5000)  # the last REPORT or FAULT must get out (bounded)
        self.control.connect(config["control"])
        self.torque = self._socket(zmq.PUSH)
        self.torque.connect(config["torque"])
        self.samples = self._socket(zmq.PULL)
        self.inbound = {link: self._socket(zmq.PULL) for link in config["incoming"]}
        self.outbound: dict[str, zmq.Socket] = {}

    def _socket(self, kind):
        sock = self.ctx.socket(kind)
        sock.setsockopt(zmq.LINGER, 0)
        if kind == zmq.PUSH:
            sock.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        return sock

    def close(self) -> None:
        for sock in (self.torque, self.samples, *self.inbound.values(), *self.outbound.values()):
            sock.close(0)
        self.control.close()  # with its own linger: close(0) would drop the REPORT still queued
        self.ctx.term()

    # --- receiving -----------------------------------------------------------------------------

    def _control(self, msg: wire.Message) -> None:
        if msg.kind == wire.STOP:
            raise _Stopped()

    def _next_sample(self, last_cycle: int) -> wire.Message:
        """This cycle's sample (or STOP): frames of the wrong kind, size or an old cycle are counted."""
        deadline = time.monotonic() + self.timeout_ms / 1000
        while True:
            while self.pending:
                frame = self.pending.popleft()
                try:
                    msg = wire.decode(frame)
                    if msg.kind == wire.STOP:
                        raise _Stopped()
                    msg = wire.decode(frame, wire.SAMPLE, 5)
                    if msg.cycle <= last_cycle:
                        raise wire.WireError("cycle", f"sample of cycle {msg.cycle} after {last_cycle}")
                    return msg
                except wire.WireError as exc:
                    self.errors[exc.reason] += 1
            left = deadline - time.monotonic()
            if left <= 0 or not self.samples.poll(max(1, int(1000 * left))):
                self.errors["timeout"] += 1
                raise _Fault(f"K{self.j}: no sample within {self.timeout_ms / 1000:g} s")
            self.pending.append(self.samples.recv(copy=True))

    def _receive(self, link: str, task: int, count: int, cycle: int) -> wire.Message:
        sock = self.inbound[link]
        poller = zmq.Poller()
        poller.register(sock, zmq.POLLIN)
        poller.register(self.samples, zmq.POLLIN)
        deadline = time.monotonic() + self.timeout_ms / 1000
        while True:
            left = deadline - time.monotonic()
            ready = dict(poller.poll(max(1, int(1000 * left)))) if left > 0 else {}
            if not ready:
                self.errors["timeout"] += 1
                raise _Fault(f"K{self.j}: message {task} on link {link} of cycle {cycle} did not come "
                             f"within {self.timeout_ms / 1000:g} s")
            if self.samples in ready:  # a STOP, or the next cycle's sample (kept for later)
                frame = self.samples.recv(copy=True)
                try:
                    if wire.decode(frame).kind == wire.STOP:
                        raise _Stopped()
                except wire.WireError as exc:
                    self.errors[exc.reason] += 1
                    continue
                self.pending.append(frame)
            if sock in ready:
                frame = sock.recv(copy=True)
                try:
                    msg = wire.decode(frame, wire.DATA, count, cycle, task)
                except wire.WireError as exc:
                    self.errors[exc.reason] += 1
                    continue
                self.received[link] = self.received.get(link, 0) + 1
                return msg

    # --- the cycle -----------------------------------------------------------------------------

    def _compile_call(self, fn_name: str, arg_specs: list, ret: str | None):
        keeps = self.__dict__.setdefault("_keeps", {})
        return compile_call(self.ffi, self.lib, self.params, self.gains, self.memory, keeps, fn_name, arg_specs, ret)

    def run(self) -> dict:
        cfg, j = self.cfg, self.j
        folder, transport = cfg["dir"], cfg["transport"]
        hello = {"node": j, "pid": os.getpid(),
                 "sample": bind_endpoint(self.samples, transport, folder, f"k{j}-sample"),
                 "links": {link: bind_endpoint(sock, transport, folder, f"link-{link.replace('>', '-')}")
                           for link, sock in self.inbound.items()}}
        self.control.send(wire.encode_json(wire.HELLO, j, hello))
        if not self.samples.poll(int(1000 * cfg["startup"])):
            raise _Fault(f"K{j}: no CONNECT within {cfg['startup']:g} s")
        connect = wire.decode(self.samples.recv(), wire.CONNECT).document()
        for link, endpoint in connect["links"].items():
            sock = self.outbound[link] = self._socket(zmq.PUSH)
            sock.connect(endpoint)
        self.control.send(wire.encode_json(wire.READY, j, {"node": j}))

        memory = self.memory
        steps = []
        for action in cfg["actions"]:
            if action[0] == "call":
                steps.append(("call", self._compile_call(action[2], action[3], action[4])))
            else:
                steps.append(tuple(action))
        stamps: list[list[int]] = []
        cycles, cycle = 0, -1
        clock = time.monotonic_ns
        encode, DATA, TORQUE = wire.encode, wire.DATA, wire.TORQUE
        try:
            while True:
                row: list[int] = []
                for step in steps:
                    op = step[0]
                    t0 = clock()
                    if op == "sample":
                        msg = self._next_sample(cycle)
                        t1 = clock()
                        cycle = msg.cycle
                        memory.clear()
                        memory.update(zip(cfg["sample_names"], msg.scalars()))
                        row += (t0, t1, msg.stamp)
                    elif op == "call":
                        step[1]()
                        row += (t0, clock(), 0)
                    elif op == "recv":
                        msg = self._receive(step[2], step[1], len(step[3]), cycle)
                        t1 = clock()
                        memory.update(zip(step[3], msg.scalars()))
                        row += (t0, t1, msg.stamp)
                    elif op == "send":
                        frame = encode(DATA, j, step[1], cycle, [memory[n] for n in step[3]])
                        self.outbound[step[2]].send(frame)
                        self.sent[step[2]] = self.sent.get(step[2], 0) + 1
                        row += (t0, clock(), 0)
                    else:  # actuate
                        self.torque.send(encode(TORQUE, j, j, cycle, [memory[step[1]]]))
                        row += (t0, clock(), 0)
                stamps.append(row)
                cycles += 1
        except _Stopped:
            pass
        return {"node": j, "pid": os.getpid(), "cycles": cycles, "errors": self.errors, "received": self.received,
                "sent": self.sent, "stamps": stamps, "actions": [a[0] if a[0] != "call" else f"call {a[2]}"
                                                                  for a in cfg["actions"]]}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the supervisor stops us; a terminal's Ctrl-C is its
    with open(argv[0], encoding="utf-8") as fh:
        config = json.load(fh)
    node = None
    try:
        node = Node(config)
        report = node.run()
        node.control.send(wire.encode_json(wire.REPORT, node.j, report))
        return 0
    except (_Fault, OSError, zmq.ZMQError, AttributeError, KeyError, wire.WireError) as exc:
        if node is not None:
            try:
                node.control.send(wire.encode_json(wire.FAULT, node.j, {"node": node.j, "error": str(exc)}))
            except zmq.ZMQError:
                pass
        print(f"K{config.get('node')}: {exc}", file=sys.stderr)
        return 3
    finally:
        if node is not None:
            node.close()


if __name__ == "__main__":
    sys.exit(main())
