"""Latency and sampling period of a scheme: its plan priced as an explicit task graph.

Every task of a `opcount.communication.Plan` gets a duration: a compute task
``cost * time_per_unit`` (cost = add_cost * adds + mul_cost * mults), a message
``hop_latency + per_scalar * scalars``. Each task runs on one resource (a
controller's processor, one direction of one chain link, or the shared bus) and
a resource runs one task at a time. A non-delay list schedule fixes the order on
every resource; the task graph is the data dependencies plus one edge from each
task to the next on its resource, so its longest path is that schedule's length:

* **latency**: state sampled (time 0) to the last torque applied (tau_j at node
  j): the longest path of the task graph;
* **period** with successive cycles pipelined: the largest busy time per cycle of
  any resource. It is always attainable (lay each resource's tasks back to back
  modulo the period and delay tasks by whole periods where their inputs need it),
  but a pipelined schedule may then have a longer latency than the single-cycle
  latency reported here. Without pipelining the sampling period is the latency.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real

import pandas as pd

from ..analysis.analyze import check_cost_weight, check_cost_weights
from ..arguments import instance, text
from ..counting.forms import FORMS, PAPER_FORMS
from .communication import Plan, Task, communication_plan
from .workload import Workload, workload

__all__ = [
    "DEFAULT_TIME_PER_UNIT",
    "TimingModel",
    "TaskGraph",
    "TimingResult",
    "task_graph",
    "time_plan",
    "time_form",
    "timing_model",
    "CORRECT_FORMS",
]

# Forms whose torques are the physics (the paper's published balance is not, for N >= 3).
CORRECT_FORMS = tuple(f for f in FORMS if f not in PAPER_FORMS)


#: Seconds per cost unit when none is given: an assumed processor doing one cost unit (one
#: addition) per microsecond. `compare`, `simulate` and `TimingModel()` share it.
DEFAULT_TIME_PER_UNIT = 1e-6


@dataclass(frozen=True)
class TimingModel:
    """How long work and messages take.

    Attributes
    ----------
    time_per_unit : float
        Seconds per cost unit of computation (default `DEFAULT_TIME_PER_UNIT`, 1 µs, as the CLI;
        give 1 to read every time in cost units).
    hop_latency : float
        Seconds per message per hop (one link, or one bus transfer).
    per_scalar : float
        Extra seconds per scalar a message carries.
    add_cost, mul_cost : float
        Cost units of one addition and one multiplication (the paper: 1 and 4).
    """

    time_per_unit: Real = DEFAULT_TIME_PER_UNIT
    hop_latency: Real = 0
    per_scalar: Real = 0
    add_cost: Real = 1
    mul_cost: Real = 4

    def __post_init__(self) -> None:
        for name in ("time_per_unit", "hop_latency", "per_scalar"):
            object.__setattr__(self, name, check_cost_weight(name.replace("_", " "), getattr(self, name)))
        add_cost, mul_cost = check_cost_weights(self.add_cost, self.mul_cost)
        object.__setattr__(self, "add_cost", add_cost)
        object.__setattr__(self, "mul_cost", mul_cost)

    def duration(self, task: Task) -> Real:
        return self.duration_of(task.kind, task.ops, len(task.scalars))

    def duration_of(self, kind: str, ops, scalars: int) -> Real:
        """`duration` of a task given by its kind, its ops (compute) and its scalar count (message)."""
        if kind == "compute":
            return ops.cost(self.add_cost, self.mul_cost) * self.time_per_unit
        return self.hop_latency + self.per_scalar * scalars

    def cost(self, task: Task) -> Real:
        """Cost units of a compute task (0 for a message)."""
        return task.ops.cost(self.add_cost, self.mul_cost) if task.kind == "compute" else 0

    def replace(self, **changes) -> TimingModel:
        values = {k: getattr(self, k) for k in ("time_per_unit", "hop_latency", "per_scalar", "add_cost", "mul_cost")}
        values.update(changes)
        return TimingModel(**values)


@dataclass(frozen=True)
class TaskGraph:
    """A priced, scheduled plan: nodes are tasks, edges data dependencies plus resource order.

    Attributes
    ----------
    tasks : tuple of Task
    durations : tuple of float
    data_preds : tuple of tuple of int
        Indices of the tasks each task reads from.
    resource_pred : tuple of (int or None)
        The task run just before on the same resource.
    sinks : tuple of int
        Tasks after which a torque is at its joint.
    start : tuple of float
        Start times of the list schedule.
    sequence : tuple of int
        The order in which the list scheduler placed the tasks (a topological order).
    """

    tasks: tuple[Task, ...]
    durations: tuple[Real, ...]
    data_preds: tuple[tuple[int, ...], ...]
    resource_pred: tuple[int | None, ...]
    sinks: tuple[int, ...]
    start: tuple[Real, ...]
    sequence: tuple[int, ...]

    def preds(self, i: int) -> tuple[int, ...]:
        extra = () if self.resource_pred[i] is None or self.resource_pred[i] in self.data_preds[i] else (
            self.resource_pred[i],)
        return self.data_preds[i] + extra

    @property
    def edges(self) -> list[tuple[int, int]]:
        return [(p, i) for i in range(len(self.tasks)) for p in self.preds(i)]

    def longest_path(self) -> tuple[Real, list[int]]:
        """Length and tasks of the longest path ending at a sink (dynamic programming)."""
        best: dict[int, Real] = {}
        back: dict[int, int | None] = {}
        for i in self.sequence:
            ps = self.preds(i)
            p = max(ps, key=lambda k: (best[k], -k), default=None)
            best[i] = self.durations[i] + (best[p] if p is not None else 0)
            back[i] = p
        if not self.sinks:
            return 0, []
        end = max(self.sinks, key=lambda k: (best[k], -k))
        path = []
        node: int | None = end
        while node is not None:
            path.append(node)
            node = back[node]
        return best[end], path[::-1]


def task_graph(plan: Plan, model: TimingModel) -> TaskGraph:
    """Price `plan` and order each resource's tasks with a non-delay list schedule
    (among tasks whose inputs are done, the one that can start first; ties by plan order)."""
    tasks = plan.tasks
    index = {t.name: i for i, t in enumerate(tasks)}
    durations = tuple(model.duration(t) for t in tasks)
    preds = tuple(tuple(index[a] for a in t.after) for t in tasks)
    succs: list[list[int]] = [[] for _ in tasks]
    for i, ps in enumerate(preds):
        for p in ps:
            succs[p].append(i)
    waiting = [len(ps) for ps in preds]
    finish: list[Real | None] = [None] * len(tasks)
    start: list[Real | None] = [None] * len(tasks)
    free: dict[tuple, Real] = {}
    last: dict[tuple, int] = {}
    resource_pred: list[int | None] = [None] * len(tasks)
    ready = {i for i, n in enumerate(waiting) if n == 0}
    sequence = []
    while ready:
        def earliest(i: int):
            data = max((finish[p] for p in preds[i]), default=0)
            return (max(data, free.get(tasks[i].resource, 0)), i)

        t0, i = min(earliest(k) for k in ready)
        ready.discard(i)
        res = tasks[i].resource
        start[i], finish[i] = t0, t0 + durations[i]
        resource_pred[i] = last.get(res)
        free[res], last[res] = finish[i], i
        sequence.append(i)
        for s in succs[i]:
            waiting[s] -= 1
            if waiting[s] == 0:
                ready.add(s)
    sinks = tuple(dict.fromkeys(index[name] for _, name in plan.deliveries))
    return TaskGraph(tasks, durations, preds, tuple(resource_pred), sinks, tuple(start), tuple(sequence))


@dataclass(frozen=True)
class TimingResult:
    """Latency, period and critical path of one scheme under one timing model."""

    plan: Plan
    model: TimingModel
    graph: TaskGraph
    latency: Real
    critical_path: tuple[str, ...]
    busy: tuple[tuple[tuple, Real], ...]  # (resource, busy time per cycle)
    label: str = ""
    controller_costs: tuple[Real, ...] = field(default=())

    @property
    def form(self) -> str:
        return self.label or self.plan.form

    @property
    def period(self) -> Real:
        """Pipelined sampling period: the busiest resource's time per cycle."""
        return max((b for _, b in self.busy), default=0)

    @property
    def bottleneck(self) -> str:
        if not self.busy:
            return "-"
        res, _ = max(self.busy, key=lambda rb: rb[1])
        return _resource_label(res)

    @property
    def rounds(self) -> int:
        """Messages on the critical path (sequential communication rounds)."""
        by_name = self.plan.by_name
        return sum(1 for n in self.critical_path if by_name[n].kind == "message")

    @property
    def critical_compute(self) -> Real:
        """Compute on the critical path, in cost units."""
        by_name = self.plan.by_name
        return sum(self.model.cost(by_name[n]) for n in self.critical_path)

    @property
    def max_controller_cost(self) -> Real:
        return max(self.controller_costs, default=0)

    @property
    def eta_d(self) -> float:
        """Eq. 6: (sum of controller costs / N) / max controller cost."""
        top = self.max_controller_cost
        return float("nan") if not top else float(sum(self.controller_costs) / (self.plan.dof * top))

    def schedule(self) -> pd.DataFrame:
        """Every task with its resource, start and finish, and whether it is on the critical path."""
        crit = set(self.critical_path)
        g = self.graph
        rows = [
            {"task": t.name, "kind": t.kind, "resource": _resource_label(t.resource),
             "start": g.start[i], "finish": g.start[i] + g.durations[i], "critical": t.name in crit}
            for i, t in enumerate(g.tasks)
        ]
        return pd.DataFrame(rows, columns=["task", "kind", "resource", "start", "finish", "critical"])

    def summary(self) -> dict:
        return {
            "latency": self.latency,
            "period": self.period,
            "bottleneck": self.bottleneck,
            "rounds": self.rounds,
            "critical_compute": self.critical_compute,
            "max_controller_cost": self.max_controller_cost,
            "eta_d": self.eta_d,
            "scalars_per_cycle": sum(len(m.scalars) for m in self.plan.messages),
            "messages_per_cycle": len(self.plan.messages),
        }

    def to_dict(self) -> dict:
        return {
            "form": self.form,
            "dof": self.plan.dof,
            "topology": self.plan.topology,
            **self.summary(),
            "critical_path": list(self.critical_path),
            "busy": [{"resource": _resource_label(r), "busy": b} for r, b in self.busy],
            "controller_costs": list(self.controller_costs),
        }


def _resource_label(res: tuple) -> str:
    if res[0] == "cpu":
        return f"K{res[1]}"
    if res[0] == "link":
        return f"K{res[1]}->K{res[2]}"
    return "bus"


def timing_model(model: TimingModel | None) -> TimingModel:
    """`model`, or the default `TimingModel()` for None; anything else is refused (naming `model`)."""
    return TimingModel() if model is None else instance("model", model, TimingModel)


def time_plan(plan: Plan, model: TimingModel, label: str = "",
              controller_costs: Sequence[Real] | None = None) -> TimingResult:
    """Latency, period and critical path of `plan` under `model`.

    `controller_costs` (cost units per controller, for eta_d) defaults to the summed
    cost of each node's compute tasks.
    """
    instance("plan", plan, Plan, "from communication_plan or build_plan")
    instance("model", model, TimingModel)
    text("label", label)
    graph = task_graph(plan, model)
    latency, path = graph.longest_path()
    busy: dict[tuple, Real] = {("cpu", k): 0 for k in range(1, plan.dof + 1)}
    for ch in plan.channels():
        busy[ch] = 0
    for t, d in zip(graph.tasks, graph.durations):
        busy[t.resource] = busy.get(t.resource, 0) + d
    if controller_costs is None:
        per = {k: 0 for k in range(1, plan.dof + 1)}
        for t in plan.computes:
            per[t.node] += model.cost(t)
        controller_costs = [per[k] for k in sorted(per)]
    return TimingResult(plan, model, graph, latency, tuple(graph.tasks[i].name for i in path),
                        tuple(busy.items()), label, tuple(controller_costs))


def time_form(arm: int | Workload, form: str, model: TimingModel | None = None, topology: str = "chain",
              control_law: bool = False) -> TimingResult:
    """Latency and period of `form` on `topology` under `model`, for the planar arm's N or a
    `Workload` (`opcount.distributed.workload`).

    Examples
    --------
    >>> r = time_form(3, "recursive", TimingModel(time_per_unit=1, hop_latency=10))
    >>> r.latency, r.period, r.rounds
    (203, 72, 4)
    """
    model = timing_model(model)
    work = workload(arm, control_law)
    plan = communication_plan(work, form, topology)
    costs = [c.ops.cost(model.add_cost, model.mul_cost) for c in work.controller_counts(form)]
    if form == "central":  # one controller at node 1, the others only relay
        costs = costs + [0] * (work.dof - 1)
    return time_plan(plan, model, form, costs)
