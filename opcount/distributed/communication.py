"""Who computes what, and what has to travel between the controllers, for every form.

A `Plan` is the explicit task list of one control cycle: compute tasks (a block
of quantities on one controller) and message tasks (scalars sent over one link of
the controller chain, or over a shared bus), each with the tasks it waits for.
It carries no durations; `opcount.timing` prices it.

The schemes:

* ``tree``, ``paper``, ``paper-terms``, ``cse`` (the paper's scheme, Fig. 5):
  every joint's state is forwarded hop by hop until every K_i has all of it,
  then each K_i computes its own torque alone. The state of joint j is the
  scalars Eq. 4 reads: q_j, qd_j, qdd_j (inverse dynamics) or q_j, qd_j, q_des_j,
  qd_des_j, qdd_des_j (control law). The measured acceleration the paper's Fig. 5
  text also mentions is read by no torque, so it is not sent.
* ``central``: one controller at node 1 (the base end of the chain) gathers every
  state, computes everything once and scatters the torques back.
* ``recursive``: a forward sweep (K_i sends K_{i+1} what link i+1's quantities
  read from link i) and a backward sweep (K_{i+1} sends K_i f_{i+1}, n_{i+1} and
  the angle q_{i+1}); see `opcount.recursive`. Each step pulls the scalars its
  `Step.receives` names, so a chain's split (where a backward step may read a
  state of the previous joint, or a node relays what a farther one needs) still
  sends one message per link direction and sweep.

Message rules (the same for every form, including load-balanced assignments):
a value a compute task needs and its node does not hold is routed from the
nearest node holding it; everything one compute task needs that crosses the same
link in the same direction travels in one message, sent when all of it is
available at the sender; torques travel to their joints the same way, one
message per link and producing task. A value that has reached a node stays
there for later tasks. On a ``bus`` every message is a broadcast heard by all
nodes, and all messages share the one medium.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from numbers import Real

import pandas as pd
import sympy as sp

from ..arguments import instance
from ..counting.ops import OpCount
from ..dynamics.program import Quantity
from ..dynamics.signals import Signals
from ..errors import InvalidInputError, OpcountError
from ..model.arm import PlanarArm, check_vector
from .workload import Workload, workload

__all__ = [
    "TOPOLOGIES",
    "CENTRAL_NODE",
    "Task",
    "Plan",
    "SegmentSpec",
    "check_topology",
    "build_plan",
    "communication_plan",
    "run_plan",
    "execute_plan",
]

TOPOLOGIES = ("chain", "bus")
CENTRAL_NODE = 1  # the central controller sits with K_1, at the base end of the chain


@dataclass(frozen=True)
class Task:
    """One compute block or one message of a control cycle.

    Attributes
    ----------
    name : str
        Unique within its plan ("K2.fwd", "central", "2>1:central", ...).
    kind : {"compute", "message"}
    resource : tuple
        ``("cpu", node)``, ``("link", src, dst)`` (one direction of a chain link)
        or ``("bus",)``; tasks on one resource run one at a time.
    after : tuple of str
        Tasks whose results this one reads (data dependencies).
    node : int
        The computing node, or the sender of a message.
    dest : int or None
        Receiver of a message; None for a bus broadcast and for compute tasks.
    ops : OpCount or None
        Operations of a compute task.
    scalars : tuple of Symbol
        Wire scalars a message carries.
    quantities : tuple of Quantity
        What a compute task evaluates, in order.
    """

    name: str
    kind: str
    resource: tuple
    after: tuple[str, ...]
    node: int
    dest: int | None = None
    ops: OpCount | None = None
    scalars: tuple[sp.Symbol, ...] = ()
    quantities: tuple[Quantity, ...] = ()


@dataclass(frozen=True)
class SegmentSpec:
    """A compute task to place: `quantities` evaluated on `node`, priced as `ops`.

    `receives` names wire scalars to bring to `node` with the task's own inputs even if it does
    not read them (the recursive split's messages, which carry what later steps and farther
    nodes need along with them).
    """

    name: str
    node: int
    quantities: tuple[Quantity, ...]
    ops: OpCount
    receives: tuple[sp.Symbol, ...] = ()


def check_topology(topology: str) -> str:
    if topology not in TOPOLOGIES:
        raise InvalidInputError(f"unknown topology {topology!r}; choose from {', '.join(TOPOLOGIES)}")
    return topology


@dataclass(frozen=True)
class Plan:
    """The task list of one control cycle of a scheme.

    Attributes
    ----------
    tasks : tuple of Task
        In construction order (every task after the tasks it waits for).
    deliveries : tuple of (int, str)
        (j, task): tau_j is at node j once `task` has finished.
    """

    dof: int
    form: str
    topology: str
    control_law: bool
    tasks: tuple[Task, ...]
    deliveries: tuple[tuple[int, str], ...]

    @property
    def by_name(self) -> dict[str, Task]:
        return {t.name: t for t in self.tasks}

    @property
    def messages(self) -> tuple[Task, ...]:
        return tuple(t for t in self.tasks if t.kind == "message")

    @property
    def computes(self) -> tuple[Task, ...]:
        return tuple(t for t in self.tasks if t.kind == "compute")

    def channels(self) -> list[tuple]:
        """Every link direction of the chain (``("link", k, k+1)``, ``("link", k+1, k)``), or the bus."""
        if self.topology == "bus":
            return [("bus",)]
        out = []
        for k in range(1, self.dof):
            out += [("link", k, k + 1), ("link", k + 1, k)]
        return out

    def scalars_on(self, channel: tuple) -> int:
        """Scalars sent over `channel` per control cycle."""
        return sum(len(m.scalars) for m in self.messages if m.resource == channel)

    def messages_on(self, channel: tuple) -> int:
        return sum(1 for m in self.messages if m.resource == channel)

    def _path_max(self, weight) -> int | Real:
        """Max over data paths ending at a delivery of the summed `weight(task)`."""
        best: dict[str, Real] = {}
        for t in self.tasks:
            best[t.name] = weight(t) + max((best[a] for a in t.after), default=0)
        return max((best[name] for _, name in self.deliveries), default=0)

    @property
    def rounds(self) -> int:
        """Sequential message hops on the longest chain of data dependencies (duration-free)."""
        return self._path_max(lambda t: 1 if t.kind == "message" else 0)

    def compute_depth(self, add_cost: Real = 1, mul_cost: Real = 4) -> Real:
        """Compute cost along the costliest chain of data dependencies: the latency
        when communication is free."""
        return self._path_max(lambda t: t.ops.cost(add_cost, mul_cost) if t.kind == "compute" else 0)

    def to_pandas(self) -> pd.DataFrame:
        """One row per link direction (or the bus): scalars and messages per cycle, and what they carry."""
        rows = []
        for ch in self.channels():
            msgs = [m for m in self.messages if m.resource == ch]
            if ch == ("bus",):
                link, direction, src, dst = "bus", "shared", "any", "all"
            else:
                _, a, b = ch
                link, direction, src, dst = f"{min(a, b)}-{max(a, b)}", "out" if b > a else "in", f"K{a}", f"K{b}"
            rows.append({
                "link": link, "direction": direction, "from": src, "to": dst,
                "scalars": sum(len(m.scalars) for m in msgs), "messages": len(msgs),
                "carries": "; ".join(" ".join(s.name for s in m.scalars) for m in msgs),
            })
        return pd.DataFrame(rows, columns=["link", "direction", "from", "to", "scalars", "messages", "carries"])

    def to_dict(self) -> dict:
        return {
            "dof": self.dof,
            "form": self.form,
            "topology": self.topology,
            "control_law": self.control_law,
            "rounds": self.rounds,
            "links": self.to_pandas().to_dict("records"),
            "tasks": [
                {
                    "name": t.name, "kind": t.kind, "resource": list(t.resource), "after": list(t.after),
                    "node": t.node, "dest": t.dest,
                    **({"adds": t.ops.adds, "mults": t.ops.mults, "divs": t.ops.divs} if t.ops else {}),
                    **({"scalars": [s.name for s in t.scalars]} if t.kind == "message" else {}),
                    **({"quantities": [q.name for q in t.quantities]} if t.kind == "compute" else {}),
                }
                for t in self.tasks
            ],
            "deliveries": [{"joint": j, "after": name} for j, name in self.deliveries],
        }


class _Builder:
    """Places compute tasks and routes what they need; frozen into a `Plan` at the end."""

    def __init__(self, dof: int, signals: Signals, topology: str) -> None:
        self.dof = dof
        self.topology = topology
        self.signals = signals
        # value -> {node: event at which it became available there (None: sampled at time 0)}
        self.holders: dict[sp.Symbol, dict[int, str | None]] = {s: {j: None} for s, j in self.signals.home.items()}
        self.tasks: dict[str, dict] = {}

    def _message(self, name: str, resource: tuple, src: int, dst: int | None) -> dict:
        if name not in self.tasks:
            self.tasks[name] = {"kind": "message", "resource": resource, "node": src, "dest": dst,
                                "scalars": {}, "after": {}}
        return self.tasks[name]

    @staticmethod
    def _load(msg: dict, value: sp.Symbol, event: str | None) -> None:
        # dicts as ordered sets: a plan at N = 200 loads millions of scalars (list scans were most of the time)
        msg["scalars"][value] = None
        if event is not None:
            msg["after"][event] = None

    def need(self, value: sp.Symbol, node: int, key: str | None) -> str | None:
        """Make `value` available at `node`; return the event after which it is there.

        `key` groups messages (the consuming task); None groups torque deliveries by
        the task that produced the torque.
        """
        hold = self.holders.get(value)
        if not hold:
            raise OpcountError(f"{value} is needed at K{node} but computed nowhere before it")
        if node in hold:
            return hold[node]
        if self.topology == "bus":
            src = next(iter(hold))
            event = hold[src]
            tag = key if key is not None else f"tau@{event}"
            name = f"bus {src}:{tag}"
            self._load(self._message(name, ("bus",), src, None), value, event)
            for n in range(1, self.dof + 1):
                hold.setdefault(n, name)
            return name
        src = min(hold, key=lambda p: (abs(p - node), p))
        event = hold[src]
        tag = key if key is not None else f"tau@{event}"
        step = 1 if node > src else -1
        k = src
        while k != node:
            nxt = k + step
            name = f"{k}>{nxt}:{tag}"
            self._load(self._message(name, ("link", k, nxt), k, nxt), value, event)
            hold.setdefault(nxt, name)
            event, k = name, nxt
        return event

    def add_segment(self, spec: SegmentSpec) -> None:
        if spec.name in self.tasks:
            raise OpcountError(f"duplicate task name {spec.name!r}")
        if not 1 <= spec.node <= self.dof:
            raise OpcountError(f"task {spec.name!r} placed on K{spec.node}, outside 1..{self.dof}")
        computed = {q.symbol for q in spec.quantities}
        needed = set(spec.receives)
        for qty in spec.quantities:
            needed |= _wires(self.signals, qty)
        needed -= computed
        after = []
        for value in sorted(needed, key=self.signals.state_order):
            event = self.need(value, spec.node, spec.name)
            if event is not None and event not in after:
                after.append(event)
        self.tasks[spec.name] = {"kind": "compute", "resource": ("cpu", spec.node), "node": spec.node,
                                 "dest": None, "ops": spec.ops, "after": after, "quantities": tuple(spec.quantities)}
        for sym in computed:
            self.holders.setdefault(sym, {}).setdefault(spec.node, spec.name)

    def freeze(self, form: str, control_law: bool, outputs: Sequence[sp.Symbol]) -> Plan:
        deliveries = []
        for j, tau in enumerate(outputs, start=1):
            event = self.need(tau, j, None)
            if event is None:
                raise OpcountError(f"tau_{j} is never computed")
            deliveries.append((j, event))
        tasks = []
        for name, t in self.tasks.items():
            scalars = tuple(sorted(t.get("scalars", ()), key=self.signals.state_order))
            tasks.append(Task(name, t["kind"], t["resource"], tuple(t["after"]), t["node"], t["dest"],
                              t.get("ops"), scalars, t.get("quantities", ())))
        return Plan(self.dof, form, self.topology, control_law, _topological(tasks), tuple(deliveries))


_WIRES: dict[int, tuple] = {}  # id(quantity) -> (weak reference to it, its wires): does not keep programs alive


def _wires(signals: Signals, qty) -> frozenset:
    """The scalars that carry `qty`'s operands between nodes (constants dropped), memoized per quantity
    object (by identity: comparing quantities compares their expressions, which is slow)."""
    key = id(qty)
    hit = _WIRES.get(key)
    if hit is not None and hit[0]() is qty:
        return hit[1]
    out = frozenset(w for w in map(signals.wire, qty.operands) if w is not None)
    _WIRES[key] = (weakref.ref(qty, lambda _, key=key: _WIRES.pop(key, None)), out)
    return out


def _topological(tasks: list[Task]) -> tuple[Task, ...]:
    """Order tasks so every task follows those it waits for (messages are created
    while their consumer is placed, so construction order is not enough)."""
    by_name = {t.name: t for t in tasks}
    done: dict[str, None] = {}
    visiting: set[str] = set()

    def visit(name: str) -> None:
        if name in done:
            return
        if name in visiting:
            raise OpcountError(f"cyclic dependency through {name!r}")
        visiting.add(name)
        for a in by_name[name].after:
            visit(a)
        visiting.discard(name)
        done[name] = None

    for t in tasks:
        visit(t.name)
    return tuple(by_name[n] for n in done)


def build_plan(arm: int | Workload, segments: Iterable[SegmentSpec], topology: str = "chain",
               control_law: bool = False, form: str = "custom") -> Plan:
    """Route the messages that compute tasks `segments` (placed in this order) need.

    `arm` is the planar arm's N or a `Workload` (`opcount.distributed.workload`). Every quantity
    a segment reads must be computed by itself or by an earlier segment; torques are delivered
    to their joints.
    """
    work = workload(arm, control_law)
    check_topology(topology)
    builder = _Builder(work.dof, work.signals, topology)
    for spec in segments:
        builder.add_segment(spec)
    return builder.freeze(form, work.control_law, work.program.outputs)


def form_segments(arm: int | Workload, form: str, control_law: bool = False) -> list[SegmentSpec]:
    """Compute tasks of `form`: one per controller for the paper's scheme, one central
    task, or the forward and backward steps of the recursive split."""
    work = workload(arm, control_law)
    work.check_form(form)
    if form == "recursive":
        return [SegmentSpec(s.name, s.controller, s.quantities, s.ops, s.receives) for s in work.scheme.steps]
    program = work.form_program(form)
    counts = work.controller_counts(form)
    if form == "central":
        return [SegmentSpec("central", CENTRAL_NODE, program.quantities, counts[0].ops)]
    return [
        SegmentSpec(f"K{i}", i, tuple(program.ancestors([tau])), counts[i - 1].ops)
        for i, tau in enumerate(program.outputs, start=1)
    ]


def communication_plan(arm: int | Workload, form: str, topology: str = "chain", control_law: bool = False) -> Plan:
    """The task list of one control cycle of `form` on `topology`, for the planar arm's N or a
    `Workload` (a chain's: `opcount.distributed.workload.chain_workload`).

    Examples
    --------
    >>> plan = communication_plan(3, "recursive")
    >>> plan.scalars_on(("link", 1, 2)), plan.scalars_on(("link", 2, 1)), plan.rounds
    (4, 4, 4)
    """
    work = workload(arm, control_law)
    work.check_form(form)
    check_topology(topology)
    return _plan(work, form, topology)


@lru_cache(maxsize=256)
def _plan(work: Workload, form: str, topology: str) -> Plan:
    builder = _Builder(work.dof, work.signals, topology)
    for spec in form_segments(work, form):
        builder.add_segment(spec)
    return builder.freeze(form, work.control_law, work.form_program(form).outputs)


def run_plan(plan: Plan, arm, q, qd, qdd):
    """Execute an inverse-dynamics `plan` of the planar arm `arm` numerically (`execute_plan`)
    at the state q, qd, qdd; returns the torques."""
    instance("plan", plan, Plan, "from communication_plan or build_plan")
    instance("arm", arm, PlanarArm)
    q, qd, qdd = (check_vector(name, x, plan.dof) for name, x in (("q", q), ("qd", qd), ("qdd", qdd)))
    if plan.control_law:
        raise InvalidInputError("run_plan evaluates inverse-dynamics plans (control_law=False)")
    n = plan.dof
    values = {"g": float(arm.gravity)}
    for j in range(1, n + 1):
        values.update({f"m{j}": float(arm.masses[j - 1]), f"l{j}": float(arm.lengths[j - 1]),
                       f"q{j}": float(q[j - 1]), f"qd{j}": float(qd[j - 1]), f"qdd{j}": float(qdd[j - 1])})
    return execute_plan(plan, workload(n), values)


def execute_plan(plan: Plan, arm: int | Workload, values):
    """Execute `plan` numerically with one private memory per node.

    `values` maps every input of `arm`'s program that is not a sin/cos (a Symbol or its name)
    to a number. Each node starts with the constants and its own joint's states; a compute
    task reads only its node's memory, a message copies its scalars from the sender's memory
    to the receiver's (every node's, on a bus), and a node that receives or samples an angle
    evaluates its sin and cos itself. tau_j is read from node j's memory. A plan that forgets
    to send something fails with a KeyError naming it.
    """
    import numpy as np

    from ..counting.recursive import compile_block, node_memories

    work = workload(arm, plan.control_law)
    program = work.program
    memories, store = node_memories(program, work.signals, values)
    mem = dict(enumerate(memories, start=1))
    for task in plan.tasks:
        if task.kind == "compute":
            compile_block(task.quantities, task.name)(mem[task.node])
            continue
        sent = {s.name: mem[task.node][s.name] for s in task.scalars}
        for dest in ([task.dest] if task.dest is not None else mem):
            store(mem[dest], sent)
    return np.array([mem[j][tau.name] for j, tau in enumerate(program.outputs, start=1)])
