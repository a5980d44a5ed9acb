"""Load balancing: place every quantity of the shared (central) computation on one controller.

The shared program computes each quantity once; an assignment puts each one on
a controller K_1..K_N, and `opcount.communication` routes what the others need
(one message per consuming task and link direction). `opcount.timing` prices the
result. Objectives: the pipelined **period** (the busiest processor or link per
cycle) or the **latency** (state sampled to last torque applied).

Heuristics:

* ``sweep`` (period): the recursive scheme's order of the quantities, cut into
  2N-1 contiguous blocks placed on K_1, K_2, ..., K_N, ..., K_2, K_1 (out along
  the chain and back), the cuts moved one to three quantities at a time while the
  period drops; started from the recursive split and from a compute-balanced one.
* ``list`` (latency): a list scheduler. Quantities in order of decreasing upward
  rank, each on the controller where it (and, for a torque, its delivery to its
  joint) would finish first, messages estimated at one hop latency plus one
  scalar per hop; several weights of that estimate are tried.

Every candidate, including the paper's scheme with correct shared dynamics
(``cse``: each K_i computes its own torque's quantities, states forwarded to all)
and the ``recursive`` and ``central`` schemes, is priced by the same timing model
and the best is kept, so the result is never slower than any of them.

Lower bounds on the period, so that the result comes with a stated gap:

* for every N and every scheme, `simple_period_bound`: ceil(C/N) for the busiest
  processor, one message per link direction (chain) or per node (bus);
* for N <= 4, `scipy.optimize.milp` over every single-copy assignment: each
  processor's load exact, each link direction charged one hop latency if
  anything crosses it plus the per-scalar time of every value that must cross (a
  value computed at p and read at c crosses every link between them). Its own
  assignment is priced as one more candidate.

A gap of zero proves the schedule optimal in the model.
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
import pandas as pd
import sympy as sp

from ..arguments import flag, real
from ..counting.ops import dag_count
from ..dynamics.program import Quantity
from ..errors import InvalidInputError, shown
from ..quiet import captured_fds
from .communication import SegmentSpec, build_plan, check_topology, communication_plan
from .timing import TimingModel, TimingResult, time_form, time_plan, timing_model
from .workload import Workload, workload

__all__ = ["OBJECTIVES", "MILP_MAX_DOF", "MILP_NODE_LIMIT", "Balance", "balance", "sweep_candidates", "list_candidates",
           "period_bound", "simple_period_bound", "segments_from_nodes"]

OBJECTIVES = ("period", "latency")
MILP_MAX_DOF = 4
#: Branch-and-bound nodes the MILP may explore: a work limit, not a clock, so results repeat.
MILP_NODE_LIMIT = 1000


@dataclass(frozen=True)
class Balance:
    """The best schedule found for one objective, with the candidates and the MILP bound.

    Attributes
    ----------
    timing : TimingResult
        The chosen schedule, labelled ``balanced-<objective>``.
    strategy : str
        The candidate that won ("sweep", "list/w=2", "milp", "recursive", "cse", "central").
    assignment : tuple of (str, int) or None
        Quantity name -> controller; None if the winner is the paper's replicated scheme.
    candidates : tuple of (str, float, float)
        (strategy, latency, period) of every candidate priced.
    bound : float or None
        MILP lower bound on the period over all single-copy assignments (N <= 4, period objective).
    bound_status : str
    """

    dof: int
    topology: str
    control_law: bool
    model: TimingModel
    objective: str
    timing: TimingResult
    strategy: str
    assignment: tuple[tuple[str, int], ...] | None
    candidates: tuple[tuple[str, Real, Real], ...]
    bound: Real | None = None
    bound_status: str = "not computed"
    heuristic: tuple[str, Real] | None = None  # best heuristic candidate and its objective value

    @property
    def value(self) -> Real:
        return self.timing.period if self.objective == "period" else self.timing.latency

    @property
    def gap(self) -> Real | None:
        """Best period found minus the MILP lower bound (None without a bound)."""
        if self.bound is None:
            return None
        return max(0, self.value - self.bound)

    @property
    def heuristic_gap(self) -> Real | None:
        """Best heuristic (sweep or list) value minus the MILP bound."""
        if self.bound is None or self.heuristic is None:
            return None
        return max(0, self.heuristic[1] - self.bound)

    @property
    def eta_d(self) -> float:
        return self.timing.eta_d

    def to_pandas(self) -> pd.DataFrame:
        """The candidates priced, best first for the objective."""
        key = 2 if self.objective == "period" else 1
        rows = sorted(self.candidates, key=lambda c: (c[key], c[3 - key]))
        return pd.DataFrame(rows, columns=["strategy", "latency", "period"])

    def to_dict(self, include_timing: bool = True) -> dict:
        out = {
            "objective": self.objective,
            "strategy": self.strategy,
            "latency": self.timing.latency,
            "period": self.timing.period,
            "eta_d": self.eta_d,
            "controller_costs": list(self.timing.controller_costs),
            "bound": self.bound,
            "bound_status": self.bound_status,
            "gap": self.gap,
            "heuristic": None if self.heuristic is None else {"strategy": self.heuristic[0],
                                                               "value": self.heuristic[1]},
            "heuristic_gap": self.heuristic_gap,
            "candidates": [{"strategy": s, "latency": lat, "period": per} for s, lat, per in self.candidates],
            "assignment": dict(self.assignment) if self.assignment is not None else None,
        }
        if include_timing:
            out["timing"] = self.timing.to_dict()
        return out


def segments_from_nodes(order: Sequence[Quantity], nodes: Sequence[int]) -> list[SegmentSpec]:
    """Compute tasks of an assignment: maximal runs of `order` placed on the same node."""
    specs: list[SegmentSpec] = []
    count: dict[int, int] = {}
    start = 0
    for k in range(1, len(order) + 1):
        if k == len(order) or nodes[k] != nodes[start]:
            specs.append(_spec(list(order[start:k]), nodes[start], count))
            start = k
    return specs


def _spec(run: list[Quantity], node: int, count: dict[int, int]) -> SegmentSpec:
    count[node] = count.get(node, 0) + 1
    return SegmentSpec(f"K{node}.{count[node]}", node, tuple(run), dag_count(run))


def _price(work, specs, model, topology, label) -> TimingResult:
    plan = build_plan(work, specs, topology, form=label)
    return time_plan(plan, model, label)


def _busy_key(work, specs, model, topology) -> tuple:
    """(period, sum of squared busy times): the period without scheduling, and a tie-breaker
    that rewards evening out the load."""
    return _busy(work, specs, model, topology)[0]


#: What the balancer remembers per workload across timing models (a timing sweep prices the same
#: partitions at every hop latency; UR5 `compare --plot`: 22 s -> 11 s): each priced partition's
#: (resource, kind, ops, scalars) per task, not its tasks (260 kB a plan at 50 joints, not 860 kB),
#: at most _PLAN_LOADS_BUDGET records, oldest dropped first; and the sweep's balanced start per
#: cost weights. Gone with the workload.
_REMEMBERED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_PLAN_LOADS_BUDGET = 1 << 18  # ≈ 40 MB


@dataclass
class _Remembered:
    plans: OrderedDict = field(default_factory=OrderedDict)
    records: int = 0
    starts: dict = field(default_factory=dict)  # (add_cost, mul_cost) -> balanced sweep cuts


def _remembered(work: Workload) -> _Remembered:
    return _REMEMBERED.setdefault(work, _Remembered())


def _plan_loads(work: Workload, specs, topology: str) -> tuple:
    """(resource, kind, ops, number of scalars) of each task of `build_plan(work, specs, topology)`,
    in plan order, remembered per workload."""
    key = (topology, tuple((s.node, tuple(q.name for q in s.quantities)) for s in specs))
    kept = _remembered(work)
    if key in kept.plans:
        kept.plans.move_to_end(key)
        return kept.plans[key]
    loads = kept.plans[key] = tuple((t.resource, t.kind, t.ops, len(t.scalars))
                                    for t in build_plan(work, specs, topology).tasks)
    kept.records += len(loads)
    while kept.records > _PLAN_LOADS_BUDGET and len(kept.plans) > 1:
        kept.records -= len(kept.plans.popitem(last=False)[1])
    return loads


def _busy(work, specs, model, topology) -> tuple[tuple, tuple]:
    """`_busy_key` and the busiest resource (``("cpu", k)``, ``("link", k, k+1)`` or ``("bus",)``)."""
    busy: dict[tuple, Real] = {}
    for resource, kind, ops, scalars in _plan_loads(work, specs, topology):
        busy[resource] = busy.get(resource, 0) + model.duration_of(kind, ops, scalars)
    values = list(busy.values())
    peak = max(values)
    bottleneck = next(r for r, v in busy.items() if v == peak)
    # Squares relative to the peak: absolute ones underflow when times are tiny (1e-200 s per unit).
    return (peak, sum((float(v) / float(peak)) ** 2 for v in values) if peak else 0.0), bottleneck


# -- sweep heuristic (period) ------------------------------------------------------------------


def _sweep_nodes(dof: int) -> list[int]:
    return list(range(1, dof + 1)) + list(range(dof - 1, 0, -1))


def _nodes_from_cuts(cuts: Sequence[int], seq: Sequence[int], length: int) -> list[int]:
    nodes = []
    for b, node in enumerate(seq):
        nodes += [node] * (cuts[b + 1] - cuts[b])
    assert len(nodes) == length
    return nodes


def _greedy_cuts(prefix: np.ndarray, rec_cuts: Sequence[int], dof: int, bound: float) -> list[int] | None:
    """Cuts of the out-and-back sweep giving every controller at most `bound`, or None.

    Controller k (k < N), in turn, takes one block from the front of what is left
    and one from the back, as much work as fits under `bound` in total (ties: the
    split closest to its recursive steps' proportion); K_N takes the middle.
    """
    L = len(prefix) - 1
    front, back = 0, L
    fronts, backs = [], []
    eps = 1e-9 * max(1.0, float(prefix[-1]))
    for k in range(1, dof):
        f_rec = prefix[rec_cuts[k]] - prefix[rec_cuts[k - 1]]
        b_rec = prefix[rec_cuts[2 * dof - k]] - prefix[rec_cuts[2 * dof - 1 - k]]
        share = f_rec / (f_rec + b_rec) if f_rec + b_rec else 0.5
        f_max = int(np.searchsorted(prefix, prefix[front] + bound + eps, side="right")) - 1
        best = None
        for f_end in range(front, min(max(f_max, front), back) + 1):
            taken_f = prefix[f_end] - prefix[front]
            room = bound - taken_f
            b_start = int(np.searchsorted(prefix, prefix[back] - room - eps, side="left"))
            b_start = min(max(b_start, f_end), back)
            total = taken_f + prefix[back] - prefix[b_start]
            cand = (-round(total / (prefix[-1] or 1.0), 12), abs(taken_f - share * total), f_end, b_start)
            best = cand if best is None or cand < best else best
        _, _, f_end, b_start = best
        fronts.append(f_end)
        backs.append(b_start)
        front, back = f_end, b_start
    if prefix[back] - prefix[front] > bound + eps:
        return None
    return [0, *fronts, *reversed(backs), L]


def _balanced_start(work: Workload, prefix: np.ndarray, rec_cuts: Sequence[int], model: TimingModel) -> list[int]:
    """Cuts of the out-and-back sweep with the least largest controller load (a bisection over
    `_greedy_cuts`), remembered per workload and cost weights: the communication times of a
    timing sweep do not change them."""
    starts = _remembered(work).starts
    weights = (model.add_cost, model.mul_cost)
    if weights not in starts:
        dof = work.dof
        lo, hi = prefix[-1] / dof, prefix[-1]
        best_cuts = _greedy_cuts(prefix, rec_cuts, dof, hi)
        for _ in range(60):  # bisection on the largest controller load
            mid = (lo + hi) / 2
            cuts = _greedy_cuts(prefix, rec_cuts, dof, mid)
            if cuts is None:
                lo = mid
            else:
                hi, best_cuts = mid, cuts
        starts[weights] = tuple(best_cuts)
    return list(starts[weights])


def sweep_candidates(arm: int | Workload, model: TimingModel, topology: str = "chain", control_law: bool = False,
                     max_passes: int | None = None) -> list[tuple[str, list[int]]]:
    """Node per quantity (in the recursive sweep order) of the tuned sweep partitions
    (`arm`: the planar arm's N or a `Workload`)."""
    work = workload(arm, control_law)
    dof = work.dof
    scheme = work.scheme
    order = scheme.sweep_order
    seq = _sweep_nodes(dof)
    costs = [float(q_cost(q, model)) for q in order]  # cost units: the cut search is scale-free
    prefix = np.concatenate([[0.0], np.cumsum(costs)])
    # Recursive cuts: one block per step, K_N's two steps merged.
    sizes = [len(s.quantities) for s in scheme.steps]
    sizes[dof - 1: dof + 1] = [sizes[dof - 1] + sizes[dof]]
    rec_cuts = [0, *np.cumsum(sizes).tolist()]
    starts = [("sweep/recursive-start", rec_cuts)]
    if dof > 1:
        starts.append(("sweep/balanced-start", _balanced_start(work, prefix, rec_cuts, model)))
    free_comm = not model.hop_latency and not model.per_scalar

    def key(c):
        if free_comm:  # only the processors are busy: loads from prefix sums
            load = [0.0] * (dof + 1)
            for blk, node in enumerate(seq):
                load[node] += prefix[c[blk + 1]] - prefix[c[blk]]
            return (max(load), sum(v * v for v in load))
        nodes = _nodes_from_cuts(c, seq, len(order))
        return _busy_key(work, segments_from_nodes(order, nodes), model, topology)

    small = free_comm or dof <= 6  # each trial is cheap: search wider
    if max_passes is None:
        max_passes = 50 if small else 2
    if not small:  # each trial routes every message of a plan (0.3 s at N = 200): only moves that can help
        return [(label, _nodes_from_cuts(_bottleneck_search(cuts, seq, order, model, topology, work,
                                                            max_passes * _TRIALS_PER_PASS), seq, len(order)))
                for label, cuts in starts]
    deltas = (1, -1, 2, -2, 3, -3)
    out = []
    for label, cuts in starts:
        cuts = list(cuts)
        best = key(cuts)
        for _ in range(max_passes):
            improved = False
            for blk in range(1, len(cuts) - 1):
                for delta in deltas:
                    pos = cuts[blk] + delta
                    if not cuts[blk - 1] <= pos <= cuts[blk + 1]:
                        continue
                    trial = cuts[:blk] + [pos] + cuts[blk + 1:]
                    k = key(trial)
                    if k < best:
                        best, cuts, improved = k, trial, True
                        break
            if not improved:
                break
        out.append((label, _nodes_from_cuts(cuts, seq, len(order))))
    return out


#: Trials per pass of the bottleneck search (N > 6 with communication costs): bounded, not ~4N.
_TRIALS_PER_PASS = 24


def _bottleneck_search(cuts, seq, order, model, topology, work, budget: int) -> list[int]:
    """Local search on the cuts, trying only moves of cuts that bound a block on the busiest
    resource (a processor, or the two ends of the busiest link): a move elsewhere cannot lower the
    period. At most `budget` plans are built; the first improving move is taken each time."""
    cuts = list(cuts)

    def busy(c):
        return _busy(work, segments_from_nodes(order, _nodes_from_cuts(c, seq, len(order))), model, topology)

    best, neck = busy(cuts)
    trials = 0
    while trials < budget:
        nodes = {neck[1]} if neck[0] == "cpu" else set(neck[1:]) if neck[0] == "link" else set(seq)
        movable = sorted({i for b, node in enumerate(seq) if node in nodes for i in (b, b + 1)
                          if 0 < i < len(cuts) - 1})
        improved = False
        for blk in movable:
            for delta in (1, -1):
                pos = cuts[blk] + delta
                if not cuts[blk - 1] <= pos <= cuts[blk + 1] or trials >= budget:
                    continue
                trial = cuts[:blk] + [pos] + cuts[blk + 1:]
                trials += 1
                key, where = busy(trial)
                if key < best:
                    best, neck, cuts, improved = key, where, trial, True
                    break
            if improved:
                break
        if not improved:
            break
    return cuts


def q_cost(qty: Quantity, model: TimingModel) -> Real:
    """Cost units of one quantity under `model`'s weights."""
    return dag_count([qty]).cost(model.add_cost, model.mul_cost)


# -- list scheduler (latency) ------------------------------------------------------------------


def list_candidates(arm: int | Workload, model: TimingModel, topology: str = "chain", control_law: bool = False,
                    weights: Sequence[float] = (0.5, 1.0, 2.0, 4.0)) -> list[tuple[str, list[SegmentSpec]]]:
    """Compute tasks of list schedules (one per weight of the communication estimate;
    `arm`: the planar arm's N or a `Workload`)."""
    work = workload(arm, control_law)
    dof, program, signals = work.dof, work.program, work.signals
    quantities = program.quantities
    index = {q.symbol: k for k, q in enumerate(quantities)}
    wires = [sorted({w for s in q.operands if (w := signals.wire(s)) is not None}, key=signals.state_order)
             for q in quantities]
    cost = [q_cost(q, model) * model.time_per_unit for q in quantities]
    succs: list[list[int]] = [[] for _ in quantities]
    for k, ws in enumerate(wires):
        for w in ws:
            if w in index:
                succs[index[w]].append(k)
    rank = [0.0] * len(quantities)
    for k in reversed(range(len(quantities))):
        rank[k] = float(cost[k]) + max((rank[s] for s in succs[k]), default=0.0)
    tau_joint = {tau: j for j, tau in enumerate(program.outputs, start=1)}
    out = []
    for w in weights:
        hop = float(model.hop_latency + model.per_scalar) * w

        def delay(p: int, k: int, hop: float = hop) -> float:
            if p == k:
                return 0.0
            return hop * (abs(p - k) if topology == "chain" else 1)

        where: dict[sp.Symbol, tuple[int, float]] = {s: (j, 0.0) for s, j in signals.home.items()}
        free = [0.0] * (dof + 1)
        placed: dict[int, tuple[int, float]] = {}
        waiting = [sum(1 for x in ws if x in index) for ws in wires]
        ready = {k for k, n in enumerate(waiting) if n == 0}
        while ready:
            k = max(ready, key=lambda i: (rank[i], -i))
            ready.discard(k)
            qty = quantities[k]
            best = None
            for node in range(1, dof + 1):
                arrive = max((where[x][1] + delay(where[x][0], node) for x in wires[k]), default=0.0)
                begin = max(arrive, free[node])
                end = begin + float(cost[k])
                eff = end + (delay(node, tau_joint[qty.symbol]) if qty.symbol in tau_joint else 0.0)
                cand = (eff, abs(node - qty.link), node, begin, end)
                best = cand if best is None or cand < best else best
            _, _, node, begin, end = best
            free[node] = end
            placed[k] = (node, begin)
            where[qty.symbol] = (node, end)
            for s in succs[k]:
                waiting[s] -= 1
                if waiting[s] == 0:
                    ready.add(s)
        out.append((f"list/w={w:g}", _segments_from_schedule(quantities, wires, placed, signals)))
    return out


def _segments_from_schedule(quantities, wires, placed, signals) -> list[SegmentSpec]:
    """Group each node's quantities, in start order, into tasks that begin where a
    quantity needs something from another node; order the tasks by start time."""
    by_node: dict[int, list[int]] = {}
    for k, (node, _) in placed.items():
        by_node.setdefault(node, []).append(k)
    groups = []  # (begin, node, [k...])
    for node, ks in by_node.items():
        ks.sort(key=lambda k: (placed[k][1], k))
        local = {s for s, j in signals.home.items() if j == node}
        current: list[int] = []
        for k in ks:
            remote = [w for w in wires[k] if w not in local]
            if remote and current:
                groups.append((placed[current[0]][1], node, current))
                current = []
            current.append(k)
            local.add(quantities[k].symbol)
        if current:
            groups.append((placed[current[0]][1], node, current))
    groups.sort(key=lambda g: (g[0], min(g[2])))
    count: dict[int, int] = {}
    return [_spec([quantities[k] for k in sorted(ks)], node, count) for _, node, ks in groups]


# -- MILP lower bound (period) -----------------------------------------------------------------


def period_bound(arm: int | Workload, model: TimingModel, topology: str = "chain", control_law: bool = False,
                 time_limit: float = 60.0, node_limit: int | None = None) -> tuple[Real | None, str, list[int] | None]:
    """Lower bound on the period of every single-copy assignment, by `scipy.optimize.milp`.

    The solver stops after `node_limit` branch-and-bound nodes (default `MILP_NODE_LIMIT`), so
    the same question gets the same answer on any machine; `time_limit` is only a safety net.

    Returns
    -------
    bound : float or None
    status : str
        "optimal" or the solver's message.
    nodes : list of int or None
        The solver's assignment (node per quantity in program order), if it found one.
    """
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    work = workload(arm, control_law)
    dof, program, signals = work.dof, work.program, work.signals
    Q = list(program.quantities)
    qi = {q.symbol: k for k, q in enumerate(Q)}
    # Sorted, not sets: sympy symbols hash by string, and set order would change the MILP (and
    # the solution it stops at) with PYTHONHASHSEED.
    wires_of = [sorted({w for s in q.operands if (w := signals.wire(s)) is not None}, key=signals.state_order)
                for q in Q]
    values = sorted({w for ws in wires_of for w in ws} | set(qi), key=signals.state_order)
    vi = {v: k for k, v in enumerate(values)}
    N, nv, nq = dof, len(values), len(Q)
    links = ([(k, k + 1) for k in range(N - 1)] + [(k + 1, k) for k in range(N - 1)]) if topology == "chain" else []

    # Variable layout.
    X = 0  # x[q, k]
    NEED = X + nq * N  # need[v, k]
    Y = NEED + nv * N  # chain: y[v, e]; bus: b[v]
    ny = nv * len(links) if topology == "chain" else nv
    USED = Y + ny  # chain: used[e]; bus: sends[k]
    nused = len(links) if topology == "chain" else N
    SENDV = USED + nused  # bus only: z[v, k] = v sent by k
    nz = nv * N if topology == "bus" else 0
    T = SENDV + nz
    nvar = T + 1

    def x(q, k):
        return X + q * N + k

    def need(v, k):
        return NEED + v * N + k

    rows: list[tuple[dict[int, float], float, float]] = []  # (coefs, lb, ub)

    def loc(v: int) -> list[tuple[str, float]]:
        """'Value v is located at node k', per k: ("var", index) or ("const", 0 or 1)."""
        sym = values[v]
        if sym in qi:
            return [("var", x(qi[sym], k)) for k in range(N)]
        return [("const", 1.0 if signals.home[sym] == k + 1 else 0.0) for k in range(N)]

    for q in range(nq):
        rows.append(({x(q, k): 1.0 for k in range(N)}, 1.0, 1.0))
    for q, ws in enumerate(wires_of):
        for w in ws:
            for k in range(N):
                rows.append(({need(vi[w], k): 1.0, x(q, k): -1.0}, 0.0, np.inf))
    lower = np.zeros(nvar)
    for j, tau in enumerate(program.outputs):
        lower[need(vi[tau], j)] = 1.0

    def add_ge(target: int, terms: list[tuple[tuple[str, float], float]], const: float) -> None:
        """target >= sum(coef * term) + const."""
        coefs = {target: 1.0}
        rhs = const
        for (kind, val), coef in terms:
            if kind == "const":
                rhs += coef * val
            else:
                coefs[int(val)] = coefs.get(int(val), 0.0) - coef
        rows.append((coefs, rhs, np.inf))

    # Times in units of the largest model time: the solver's tolerances are absolute, so the
    # same arm timed in seconds or in microseconds must give it the same numbers.
    scale = float(max(model.time_per_unit, model.hop_latency, model.per_scalar)) or 1.0
    hop, per = float(model.hop_latency) / scale, float(model.per_scalar) / scale
    if topology == "chain":
        for e, (a, b) in enumerate(links):
            side = [k for k in range(N) if (k <= a if b > a else k >= a)]
            far = [k for k in range(N) if (k >= b if b > a else k <= b)]
            for v in range(nv):
                L = loc(v)
                yv = Y + v * len(links) + e
                if all(L[p][0] == "const" and L[p][1] == 0 for p in side):
                    continue  # v never starts on the sending side
                for c in far:
                    add_ge(yv, [*((L[p], 1.0) for p in side), (("var", need(v, c)), 1.0)], -1.0)
                rows.append(({USED + e: 1.0, yv: -1.0}, 0.0, np.inf))
            coefs = {T: 1.0, USED + e: -hop}
            for v in range(nv):
                coefs[Y + v * len(links) + e] = -per
            rows.append((coefs, 0.0, np.inf))
    else:
        for v in range(nv):
            L = loc(v)
            bv = Y + v
            for c in range(N):
                # broadcast if needed at a node it is not at; the node that holds it sends
                add_ge(bv, [(("var", need(v, c)), 1.0), (L[c], -1.0)], 0.0)
                zk = SENDV + v * N + c
                add_ge(zk, [(("var", bv), 1.0), (L[c], 1.0)], -1.0)
                rows.append(({USED + c: 1.0, zk: -1.0}, 0.0, np.inf))
        coefs = {T: 1.0}
        for k in range(N):
            coefs[USED + k] = -hop
        for v in range(nv):
            coefs[Y + v] = -per
        rows.append((coefs, 0.0, np.inf))
    for k in range(N):
        coefs = {T: 1.0}
        for q in range(nq):
            coefs[x(q, k)] = -float(q_cost(Q[q], model) * model.time_per_unit) / scale
        rows.append((coefs, 0.0, np.inf))

    r_idx, c_idx, vals = [], [], []
    for r, (coefs, _, _) in enumerate(rows):
        for col, val in coefs.items():
            r_idx.append(r)
            c_idx.append(col)
            vals.append(val)
    A = coo_matrix((vals, (r_idx, c_idx)), shape=(len(rows), nvar))
    lb = np.array([lo for _, lo, _ in rows])
    ub = np.array([hi for _, _, hi in rows])
    c = np.zeros(nvar)
    c[T] = 1.0
    integrality = np.zeros(nvar)
    integrality[X: X + nq * N] = 1
    upper = np.ones(nvar)
    upper[T] = np.inf
    with captured_fds():  # HiGHS prints from C to fd 1 even with disp=False
        res = milp(c, constraints=LinearConstraint(A.tocsr(), lb, ub), integrality=integrality,
                   bounds=Bounds(lower, upper),
                   options={"time_limit": time_limit, "node_limit": node_limit or MILP_NODE_LIMIT, "disp": False})
    nodes = None
    if res.x is not None:
        xs = res.x[X: X + nq * N].reshape(nq, N)
        nodes = [int(np.argmax(row)) + 1 for row in xs]
    # With integer weights every period is an integer: round the solver's float up.
    integral = all(isinstance(getattr(model, k), int)
                   for k in ("time_per_unit", "hop_latency", "per_scalar", "add_cost", "mul_cost"))

    def tidy(value: float) -> Real:
        value *= scale
        return math.ceil(value - 1e-6 * scale) if integral else float(value)

    if res.status == 0:
        return tidy(res.fun), "optimal", nodes
    bound = getattr(res, "mip_dual_bound", None)
    if bound is None or not np.isfinite(bound):
        return None, _solver_status(res), nodes
    return tidy(bound), f"bound only ({_solver_status(res)})", nodes


def _solver_status(res) -> str:
    """The solver's stop reason in words (scipy passes HiGHS's node-limit stop on as 'not recognized')."""
    text = str(res.message)
    return "node limit reached" if "Solution limit reached" in text or "status code was not recognized" in text \
        else text


def simple_period_bound(arm: int | Workload, model: TimingModel, topology: str = "chain",
                        control_law: bool = False) -> Real:
    """A lower bound on the period of every scheme, replicated or not.

    Some controller does at least 1/N of the shared program's work. A link direction of the
    chain carries at least one message of at least one scalar if some torque tau_j reads a
    joint's state sampled on the other side of it; on a bus, node k sends at least one if
    another joint's torque reads joint k's state. (For the planar arm with N >= 2 that is every
    link direction and every node: tau_N reads joint 1's state, tau_1 reads joint N's.)
    """
    work = workload(arm, control_law)
    dof = work.dof
    total = sum(q_cost(q, model) for q in work.program.quantities) * model.time_per_unit
    integral = all(isinstance(getattr(model, k), int)
                   for k in ("time_per_unit", "hop_latency", "per_scalar", "add_cost", "mul_cost"))
    cpu = -(-total // dof) if integral else total / dof
    if dof == 1:
        return cpu
    message = model.hop_latency + model.per_scalar
    reads = _state_homes(work)  # joint j -> the nodes whose sampled state tau_j reads
    if topology == "chain":
        crossing = any(min(homes, default=j) < j or max(homes, default=j) > j for j, homes in reads.items())
        return max(cpu, message) if crossing else cpu
    senders = {k for j, homes in reads.items() for k in homes if k != j}
    return max(cpu, len(senders) * message)


def _state_homes(work: Workload) -> dict[int, set[int]]:
    """Per joint j, the nodes that sample an input tau_j reads (through its ancestors)."""
    program, signals = work.program, work.signals
    out = {}
    for j, tau in enumerate(program.outputs, start=1):
        wires = (signals.wire(leaf) for leaf in program.input_leaves([tau]))
        out[j] = {signals.home[w] for w in wires if w is not None and w in signals.home}
    return out


# -- the balancer ------------------------------------------------------------------------------


def balance(arm: int | Workload, model: TimingModel | None = None, topology: str = "chain", control_law: bool = False,
            objective: str = "period", exact: bool | None = None, time_limit: float = 60.0) -> Balance:
    """The best schedule found for `objective` under `model`.

    Parameters
    ----------
    arm : int or Workload
        The planar arm's N, or a `Workload` (a chain's: `opcount.distributed.workload.chain_workload`).
    model : TimingModel
    topology : {"chain", "bus"}
    control_law : bool
        For an int `arm` (a workload fixes its own).
    objective : {"period", "latency"}
    exact : bool or None
        Run the MILP bound (period objective only); default: for N <= `MILP_MAX_DOF`.
    time_limit : float
        Safety limit in seconds for the MILP solver, which stops after `MILP_NODE_LIMIT` nodes.

    The candidates always include the paper's scheme with correct shared dynamics
    (``cse``), ``recursive`` and ``central``, so the result is never worse than any
    of them under `model`.
    """
    work = workload(arm, control_law)
    dof, control_law = work.dof, work.control_law
    model = timing_model(model)
    check_topology(topology)
    exact = None if exact is None else flag("exact", exact)
    time_limit = real("time_limit", time_limit, positive=True)
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InvalidInputError(f"unknown objective {shown(objective)}; choose from {', '.join(OBJECTIVES)}")
    label = f"balanced-{objective}"
    priced: list[tuple[str, TimingResult, tuple | None]] = []
    for form in ("cse", "recursive", "central"):
        r = time_form(work, form, model, topology)
        assignment = None
        if form != "cse":  # single-copy schemes: record who computes what
            assignment = tuple((t_q, t.node) for t in communication_plan(work, form, topology).computes
                               for t_q in _names_of(t.name, work, form))
        priced.append((form, r, assignment))
    order = work.scheme.sweep_order
    program = work.program
    proposals: list[tuple[str, list[SegmentSpec], tuple]] = []
    if objective == "period":
        for name, nodes in sweep_candidates(work, model, topology):
            proposals.append((name, segments_from_nodes(order, nodes), tuple(zip((q.name for q in order), nodes))))
    else:
        for name, specs in list_candidates(work, model, topology):
            proposals.append((name, specs, tuple((q.name, s.node) for s in specs for q in s.quantities)))
    for name, specs, assignment in proposals:
        priced.append((name, _price(work, specs, model, topology, label), assignment))
    bound, status = None, "not computed"
    if objective == "period" and (exact if exact is not None else dof <= MILP_MAX_DOF):
        best_so_far = min(r.period for _, r, _ in priced)
        bound, status, nodes = period_bound(work, model, topology, time_limit=time_limit)
        if status != "optimal" and bound is not None and bound >= best_so_far:
            status = "bound meets the best schedule (solver stopped early)"
        if nodes is not None:
            by_name = dict(zip((q.name for q in program.quantities), nodes))
            sweep_nodes = [by_name[q.name] for q in order]
            specs = segments_from_nodes(order, sweep_nodes)
            priced.append(("milp", _price(work, specs, model, topology, label),
                           tuple(zip((q.name for q in order), sweep_nodes))))
    if objective == "period":
        simple = simple_period_bound(work, model, topology)
        if bound is None or simple > bound:
            status = "simple bound" + ("" if bound is None else f" (above the MILP's {bound}: {status})")
            bound = simple

    def key(item):
        r = item[1]
        return (r.period, r.latency) if objective == "period" else (r.latency, r.period)

    name, best, assignment = min(priced, key=key)
    heuristics = [(n, r) for n, r, _ in priced if n.startswith(("sweep", "list"))]
    heuristic = None
    if heuristics:
        h_name, h_r = min(heuristics, key=lambda item: key((None, item[1])))
        heuristic = (h_name, h_r.period if objective == "period" else h_r.latency)
    timing = TimingResult(best.plan, best.model, best.graph, best.latency, best.critical_path, best.busy, label,
                          best.controller_costs)
    candidates = tuple((n, r.latency, r.period) for n, r, _ in priced)
    return Balance(dof, topology, control_law, model, objective, timing, name, assignment, candidates, bound, status,
                   heuristic)


def _names_of(task_name: str, work: Workload, form: str) -> list[str]:
    """Quantity names a compute task of a single-copy form computes."""
    if form == "central":
        return [q.name for q in work.program.quantities]
    return [q.name for s in work.scheme.steps if s.name == task_name for q in s.quantities]
