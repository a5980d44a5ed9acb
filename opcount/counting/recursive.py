"""The ``recursive`` form: the Newton-Euler recursion itself split along the controller chain.

Controller K_i computes only link i's quantities (``Quantity.link == i``) of the
correct program, in two steps::

    K_1 ──fwd──▶ K_2 ──fwd──▶ ... ──fwd──▶ K_N
     ▲            │  ▲          │            │
     └────bwd─────┘  └───bwd────┘   ◀──bwd───┘

* forward step: the quantities of link i that the tip acceleration a_i needs
  (omega_i, alpha_i, p_i, the centripetal and tangential terms, a_i; with the
  control law also u_i), from what K_{i-1} sends;
* backward step: the rest of link i (F_i, r_i, f_i, n_i = tau_i), from what
  K_{i+1} sends.

What crosses a boundary is read off the quantities' operands: every operand that
K_i neither computes nor samples itself (see `opcount.signals`). For interior
joints that is omega_{i-1}, alpha_{i-1}, a_{i-1} forward and f_{i+1}, n_{i+1} and
the angle q_{i+1} (for the rotation R_{i+1}) backward: four scalars each way, so
every interior controller does the same work whatever N is.

`run_recursive` executes the scheme as a chain of isolated controllers, each with
only its own memory and the messages it receives, so a missing scalar is an
error, not a silently shared global.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import sympy as sp
from sympy.printing.pycode import pycode

from ..arguments import flag, instance, naming, optional_callable
from ..dynamics.newton_euler import derive_program
from ..dynamics.program import Program, Quantity
from ..dynamics.signals import signals_of
from ..errors import InvalidInputError, OpcountError
from ..model.arm import check_dof
from .ops import ControllerCount, OpCount, dag_count

__all__ = [
    "Step",
    "RecursiveScheme",
    "recursive_scheme",
    "recursive_scheme_of",
    "program_recursive_counts",
    "recursive_counts",
    "control_law_part",
    "run_recursive",
    "run_recursive_control",
    "compile_block",
    "node_memories",
    "run_scheme",
]


@dataclass(frozen=True)
class Step:
    """One step of one controller.

    Attributes
    ----------
    controller : int
        i of K_i (1-based).
    phase : {"forward", "backward"}
    quantities : tuple of Quantity
        What the step computes, in evaluation order.
    receives : tuple of Symbol
        Wire scalars the step needs from the neighbour: K_{i-1} for the forward
        step, K_{i+1} for the backward step (empty at the chain's ends).
    sends : tuple of Symbol
        Wire scalars this step hands on: to K_{i+1} (forward) or K_{i-1} (backward).
    """

    controller: int
    phase: str
    quantities: tuple[Quantity, ...]
    receives: tuple[sp.Symbol, ...]
    sends: tuple[sp.Symbol, ...]

    @property
    def name(self) -> str:
        return f"K{self.controller}.{'fwd' if self.phase == 'forward' else 'bwd'}"

    @property
    def ops(self) -> OpCount:
        return dag_count(self.quantities)


@dataclass(frozen=True)
class RecursiveScheme:
    """The recursive split of the correct program of a `dof`-R arm."""

    dof: int
    control_law: bool
    program: Program
    forward: tuple[Step, ...]  # K_1..K_N
    backward: tuple[Step, ...]  # K_1..K_N (executed N..1)

    @property
    def steps(self) -> tuple[Step, ...]:
        """All steps in execution order: forward 1..N, then backward N..1."""
        return self.forward + tuple(reversed(self.backward))

    def controller_ops(self, i: int) -> OpCount:
        return self.forward[i - 1].ops + self.backward[i - 1].ops

    def trig(self, i: int) -> int:
        """Distinct sin/cos values K_i evaluates (its own angle and the next one's)."""
        used = set()
        for step in (self.forward[i - 1], self.backward[i - 1]):
            for qty in step.quantities:
                used.update(s for s in qty.operands if s in self.program.trig_inputs)
        return len(used)

    def critical_path(self, cost: Callable[[OpCount], float]) -> float:
        """The longest chain of steps that wait for each other, by `cost` of their counts: one
        cycle's latency with free messages and each controller on its own processor. Branches of
        a tree run in parallel, so it follows the deepest path, not the joint count (on a chain,
        the sum of every step)."""
        parents = self.program.parents
        fwd_done = [0.0] * (self.dof + 1)
        for i in range(1, self.dof + 1):  # parents come first
            fwd_done[i] = fwd_done[parents[i - 1]] + cost(self.forward[i - 1].ops)
        bwd_done = list(fwd_done)
        for i in range(self.dof, 0, -1):  # children come first
            bwd_done[i] += cost(self.backward[i - 1].ops)
            p = parents[i - 1]
            if p:
                bwd_done[p] = max(bwd_done[p], bwd_done[i])
        return max(bwd_done[i] for i in range(1, self.dof + 1) if parents[i - 1] == 0)

    @cached_property
    def sweep_order(self) -> tuple[Quantity, ...]:
        """Every quantity once, in the order the steps compute them (a topological order)."""
        return tuple(qty for step in self.steps for qty in step.quantities)

    @cached_property
    def blocks(self) -> dict[str, Callable[[dict], None]]:
        """Every step compiled (`compile_block`), by step name: compiled once per scheme."""
        return {step.name: compile_block(step.quantities, step.name) for step in self.steps}


def _forward_sets(program: Program, roots=None) -> list[list[Quantity]]:
    """Per link i, the link-i ancestors of `roots(i)`; by default the roots are the quantities of
    link i that later links use, and those that use an earlier link's quantities (the outward
    recursion: at the tip nothing later uses them, yet they need K_{i-1}'s message)."""
    n = program.dof
    if roots is None:
        outward: list[list[sp.Symbol]] = [[] for _ in range(n + 1)]
        for qty in program.quantities:
            for sym in qty.operands:
                src = program.by_symbol.get(sym)
                if src is not None and 0 < src.link < qty.link:
                    outward[src.link].append(sym)
                    outward[qty.link].append(qty.symbol)
        roots = outward.__getitem__
    return [[qty for qty in program.ancestors(roots(i)) if qty.link == i] for i in range(1, n + 1)]


def _planar_tips(program: Program):
    """The planar arm's forward roots: the tip acceleration a_i (so the last link's outward
    quantities are a forward step too, as the paper's chain runs them)."""
    return lambda i: [program.by_name[n].symbol for n in (f"a{i}x", f"a{i}y") if n in program.by_name]


def recursive_scheme(dof: int, control_law: bool = False) -> RecursiveScheme:
    """Split the correct Newton-Euler program of a planar `dof`-R arm into per-joint steps
    (`recursive_scheme_of` its program). Cached (``recursive_scheme.cache_clear()`` empties it)."""
    with naming("dof"):
        dof = check_dof(dof)  # before the cache: a list would be unhashable there
    return _recursive_scheme(dof, flag("control_law", control_law))


@lru_cache(maxsize=4)  # one N at a time (see dynamics.newton_euler._derived)
def _recursive_scheme(dof: int, control_law: bool) -> RecursiveScheme:
    program = derive_program(dof, "correct", control_law)
    return recursive_scheme_of(program, control_law, _planar_tips(program), relay=False)


recursive_scheme.cache_clear = _recursive_scheme.cache_clear


def recursive_scheme_of(program: Program, control_law: bool = False, forward_roots=None,
                        relay: bool = True) -> RecursiveScheme:
    """Split any chain program into per-joint steps: K_i's forward step computes the quantities
    of link i that later links use (and their link-i ancestors), its backward step the rest of
    link i. Inputs are placed by name (`opcount.dynamics.signals.signals_of`).
    `forward_roots(i)`, when given, names the symbols whose link-i ancestors form the forward step.
    With `relay` a node passes on what a farther node needs (a chain program passes values
    through a link unchanged, unnamed: w_2y = -qd_1, a_6y = a_5y); without it every scalar must
    come from a neighbour, and a backward step only uses what it receives from K_{i+1} (the planar
    arm's program, whose split needs no more).

    Raises
    ------
    OpcountError
        If a step would need a scalar its neighbour does not have (the split would
        not be a chain recursion). A Newton-Euler program never does.
    """
    instance("program", program, Program, "from derive_program or derive_chain(...).program")
    control_law, relay = flag("control_law", control_law), flag("relay", relay)
    optional_callable("forward_roots", forward_roots)
    dof = program.dof
    signals = signals_of(program)
    forward_q, backward_q = [], []
    for i, fwd in enumerate(_forward_sets(program, forward_roots), start=1):
        fwd_syms = {q.symbol for q in fwd}
        forward_q.append(fwd)
        backward_q.append([q for q in program.quantities if q.link == i and q.symbol not in fwd_syms])
    stray = [q.name for q in program.quantities if not 1 <= q.link <= dof]
    if stray:
        raise OpcountError(f"quantities {stray[:3]} belong to no link 1..{dof}: the program cannot be split")

    origin: dict[sp.Symbol, tuple[int, str]] = {}  # wire scalar -> (node, "state" | phase)
    for sym, j in signals.home.items():
        origin[sym] = (j, "state")
    for k in range(dof):
        for q in forward_q[k]:
            origin[q.symbol] = (k + 1, "forward")
        for q in backward_q[k]:
            origin[q.symbol] = (k + 1, "backward")

    def needs(qs) -> set:
        out = set()
        for qty in qs:
            for sym in qty.operands:
                w = signals.wire(sym)
                if w is not None:
                    out.add(w)
        return out

    # The controllers form the model's tree (a chain: K_{i-1} - K_i - K_{i+1}). What each node needs
    # from its ancestors is carried down the edges by forward messages (relayed), what it needs
    # from its descendants comes up by backward messages. A forward step cannot use what a
    # descendant computes, nor anything an ancestor's backward step computes (it runs later); no
    # step may need a node on another branch.
    parents = program.parents
    below = [set() for _ in range(dof + 1)]  # below[i]: the subtree of K_i (K_i included)
    for i in range(dof, 0, -1):
        below[i].add(i)
        below[parents[i - 1]] |= below[i]

    def ancestor(j: int, i: int) -> bool:
        return j != i and i in below[j]

    def via(i: int, j: int) -> int:
        """The neighbour of K_i on the way to K_j."""
        if ancestor(j, i):
            return parents[i - 1]
        return next(c for c in range(i + 1, dof + 1) if parents[c - 1] == i and j in below[c])

    from_before: list[set] = [set() for _ in range(dof + 2)]
    from_after: list[set] = [set() for _ in range(dof + 2)]
    for k in range(dof):
        i = k + 1
        for phase, qs in (("forward", forward_q[k]), ("backward", backward_q[k])):
            for w in needs(qs):
                j, kind = origin.get(w, (None, None))
                if j is None:
                    raise OpcountError(f"{phase} step of K{i} needs {w}, which no controller has")
                if j != i and not ancestor(j, i) and not ancestor(i, j):
                    raise OpcountError(f"{phase} step of K{i} needs {w} from K{j}, on another branch of the tree")
                if not relay and j != i and (via(i, j) != j or (phase == "backward" and ancestor(j, i))):
                    raise OpcountError(f"{phase} step of K{i} needs {w} from K{j}, not all held by its "
                                       f"neighbour K{via(i, j)}")
                if ancestor(j, i):
                    if kind == "backward":
                        raise OpcountError(f"{phase} step of K{i} needs {w} from K{j}'s backward step")
                    from_before[i].add(w)
                elif j != i:
                    if phase == "forward":
                        raise OpcountError(f"forward step of K{i} needs {w} from K{j}, a later controller")
                    from_after[i].add(w)
    # Down the edge parent(i) -> i: what K_i's subtree needs from outside it. Up the edge
    # i -> parent(i): what the rest needs from K_i's subtree.
    down, up = {}, {}
    for i in range(1, dof + 1):
        if parents[i - 1] == 0:
            continue
        inside = below[i]
        wanted = set().union(*(from_before[k] for k in inside))
        down[i] = tuple(sorted((w for w in wanted if origin[w][0] not in inside), key=signals.state_order))
        wanted = set().union(*(from_after[k] for k in range(1, dof + 1) if k not in inside))
        up[i] = tuple(sorted((w for w in wanted if origin[w][0] in inside), key=signals.state_order))

    def joined(messages) -> tuple:
        out = list(dict.fromkeys(w for m in messages for w in m))
        return tuple(sorted(out, key=signals.state_order)) if len(messages) > 1 else tuple(out)

    children = [[c for c in range(1, dof + 1) if parents[c - 1] == i] for i in range(dof + 1)]
    forward = tuple(
        Step(i, "forward", tuple(forward_q[i - 1]), down.get(i, ()), joined([down[c] for c in children[i]]))
        for i in range(1, dof + 1)
    )
    backward = tuple(
        Step(i, "backward", tuple(backward_q[i - 1]), joined([up[c] for c in children[i]]), up.get(i, ()))
        for i in range(1, dof + 1)
    )
    return RecursiveScheme(dof, control_law, program, forward, backward)


def recursive_counts(dof: int, control_law: bool = False):
    """`ControllerCount` of every K_i under the recursive form (what `controller_counts` returns)."""
    return _scheme_counts(recursive_scheme(dof, control_law))


def program_recursive_counts(program: Program, sign_inputs=frozenset()):
    """`ControllerCount` of every K_i of the recursive split of any chain program."""
    return _scheme_counts(recursive_scheme_of(program), frozenset(sign_inputs))


def _scheme_counts(scheme: RecursiveScheme, sign_inputs=frozenset()):
    out = []
    for i in range(1, scheme.dof + 1):
        used = {s for step in (scheme.forward[i - 1], scheme.backward[i - 1]) for q in step.quantities
                for s in q.operands}
        out.append(ControllerCount(str(i), scheme.controller_ops(i), scheme.trig(i), len(used & sign_inputs)))
    return out


def control_law_part(dof: int):
    """Per-controller counts of the control law's own part (the commanded accelerations u_i of Eq. 4).

    Under the recursive split K_i computes u_i and nothing else of the control law, so
    every controller's part is the same: 4 additions and 2 multiplications.
    """
    scheme = recursive_scheme(dof, control_law=True)
    out = []
    for i in range(1, dof + 1):
        qs = [q for step in (scheme.forward[i - 1], scheme.backward[i - 1]) for q in step.quantities]
        out.append(ControllerCount(str(i), dag_count(q for q in qs if q.name.startswith("u_")), 0))
    return out


# -- execution as isolated controllers ---------------------------------------------------------


def compile_block(quantities: Sequence[Quantity], label: str = "block") -> Callable[[dict], None]:
    """``f(mem)``: evaluate `quantities` in order, reading every operand from the dict
    `mem` (one controller's memory) and writing the results back into it."""
    computed = {q.symbol for q in quantities}
    operands = sorted({s for q in quantities for s in q.operands if s not in computed}, key=lambda s: s.name)
    lines = ["def _block(mem):"]
    lines += [f"    {s.name} = mem[{s.name!r}]" for s in operands]
    lines += [f"    {q.name} = {pycode(q.expr, fully_qualified_modules=False)}" for q in quantities]
    lines += [f"    mem[{q.name!r}] = {q.name}" for q in quantities]
    if len(lines) == 1:
        lines.append("    pass")
    namespace: dict = {}
    exec(compile("\n".join(lines), f"<opcount {label}>", "exec"), namespace)
    return namespace["_block"]


def _compiled(dof: int, control_law: bool):
    """The planar scheme and its compiled steps (both cached with `recursive_scheme`)."""
    scheme = recursive_scheme(dof, control_law)
    return scheme, scheme.blocks


def _vec(name: str, x, dof: int) -> list[float]:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (dof,):
        raise ValueError(f"{name} must have {dof} entries, got {arr.size}")
    return arr.tolist()


def _planar_values(arm, **vectors) -> dict[str, float]:
    """The inputs of the planar arm's program by name: g, m_j, l_j and, per joint, every
    vector in `vectors` (its keyword is the stem: q, qd, kp, ...), each checked to have N entries."""
    n = arm.dof
    values = {"g": float(arm.gravity)}
    for stem, vec in {"m": arm.masses, "l": arm.lengths, **vectors}.items():
        values.update({f"{stem}{j}": x for j, x in enumerate(_vec(stem, vec, n), start=1)})
    return values


def run_recursive(arm, q, qd, qdd) -> np.ndarray:
    """Inverse dynamics computed by the chain K_1..K_N exchanging only the scheme's messages.

    Parameters
    ----------
    arm : PlanarArm
    q, qd, qdd : array_like, shape (N,)

    Returns
    -------
    numpy.ndarray
        tau_1..tau_N, each read from its own controller's memory.
    """
    scheme, blocks = _compiled(arm.dof, False)
    return run_scheme(scheme, _planar_values(arm, q=q, qd=qd, qdd=qdd), blocks)


def run_recursive_control(arm, q, qd, q_des, qd_des, qdd_des, kp, kv) -> np.ndarray:
    """The control law of Eq. 4 computed by the chain K_1..K_N under the recursive split."""
    scheme, blocks = _compiled(arm.dof, True)
    values = _planar_values(arm, q=q, qd=qd, q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, kp=kp, kv=kv)
    return run_scheme(scheme, values, blocks)


def node_memories(program: Program, signals, values: dict):
    """The private memories of nodes 1..N at the start of a cycle, and how a node stores values.

    `values` maps every input of `program` that is not a sin/cos (a Symbol or its name) to a
    number. Node i starts with the constants (every input that is not a state) and its own
    joint's states. Returns ``(memories, store)``: ``memories[i - 1]`` is node i's dict, and
    ``store(mem, items)`` writes the dict `items` into `mem`, evaluating sin/cos of an angle
    in it (a node that samples or receives an angle evaluates them itself).

    Raises
    ------
    InvalidInputError
        If `values` lacks an input.
    """
    by_name = {(k.name if hasattr(k, "name") else str(k)): float(v) for k, v in values.items()}
    trig: dict[str, list[str]] = {}  # angle -> the sin/cos inputs it gives
    for t in program.trig_inputs:
        trig.setdefault(signals.wire(t).name, []).append(t.name)
    inputs = set(program.inputs)
    constants = [s.name for s in program.inputs if s not in signals.home and s not in program.trig_inputs]

    def store(mem: dict, items: dict) -> None:
        mem.update(items)
        for name, value in items.items():
            for t in trig.get(name, ()):
                mem[t] = math.sin(value) if t.startswith("s") else math.cos(value)

    memories: list[dict] = [{} for _ in range(program.dof)]
    try:
        for mem in memories:
            store(mem, {name: by_name[name] for name in constants})
        for sym, i in signals.home.items():
            if sym in inputs:
                store(memories[i - 1], {sym.name: by_name[sym.name]})
    except KeyError as exc:
        raise InvalidInputError(f"no value for input {exc.args[0]}") from None
    return memories, store


def run_scheme(scheme: RecursiveScheme, values: dict, blocks=None) -> np.ndarray:
    """Execute any `RecursiveScheme` as isolated controllers, each with only its own memory.

    `values` maps every non-trig input symbol (or its name) to a number: node i starts with the
    constants (every input that is not a state) and its own joint's states; sin/cos of an angle
    are evaluated by the node that holds the angle (`node_memories`). `blocks`, by step name,
    are the compiled steps (default `RecursiveScheme.blocks`). Returns tau_i read from node i's memory.
    """
    program = scheme.program
    blocks = scheme.blocks if blocks is None else blocks
    memories, store = node_memories(program, signals_of(program), values)
    parents = program.parents
    for step in scheme.steps:
        k = step.controller - 1
        if step.receives:
            # Forward: from the parent; backward: from each child, what that child sends.
            if step.phase == "forward":
                senders = [(parents[k] - 1, step.receives)]
            else:
                senders = [(c, [s for s in step.receives if s in set(scheme.backward[c].sends)])
                           for c in range(k + 1, scheme.dof) if parents[c] == k + 1]
            for src, wanted in senders:
                try:
                    message = {s.name: memories[src][s.name] for s in wanted}
                except KeyError as exc:  # the sender does not have what it should send
                    raise OpcountError(f"K{src + 1} cannot send {exc.args[0]} to {step.name}") from None
                store(memories[k], message)
        blocks[step.name](memories[k])
    return np.array([memories[i][tau.name] for i, tau in enumerate(program.outputs)])
