"""The controllers the simulation compares, and what each costs to compute.

* ``distributed``: the paper's joint-level controllers K_1..K_N (Eq. 4), one call per joint
  of the generated ``opc_joint_<i>_control`` (form ``cse``: correct dynamics).
* ``central``: one controller computing all N torques, the generated ``opc_central_control``.
* ``paper``: ``distributed`` built from the paper's form (``generate --form paper``): its
  incomplete moment balance, wrong for N >= 3, to show what the omission costs in tracking.
* ``pid``: independent-joint PID (the paper's decentralized baseline, Fig. 6); no model.

The model-based laws run the emitted C (`opcount.cbuild`) when a C compiler works; otherwise
the same programs are evaluated in Python (`evaluate.compile_program`), and the controller's
``backend`` says so.

A controller is a pure function of its memory: ``tau, memory = ctrl(memory, dt, q, qd, q_des,
qd_des, qdd_des)`` (only PID keeps memory: its integral). Costs, which set the computation
delay, follow an *accounting* (`controller_cost`):

``paper``  each joint evaluates its inlined ``tree`` torque (control law included); the central
           controller pays the sum of the joint costs (the paper's C_Tc); ``paper`` is the
           paper's inlined tree.
``honest`` each joint computes its quantities once (``cse``); the central controller is the
           shared ``central`` form; ``paper`` is the DAG of its own program.

PID costs the same under both: per joint 5 additions and 4 multiplications (two error
differences, the integral update I += dt*e, and kp*e + kv*ed + ki*I). So does ``recursive``:
its own count, the 2N sweep steps in sequence with every quantity once (199 units on the 3R
arm), since the split has no inlined-tree version; under ``paper`` it is therefore not on the
basis of ``distributed`` and ``central`` (1476, 2276), under ``honest`` it is (``central``: 199).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..counting.forms import controller_counts, form_program
from ..counting.ops import OpCount, dag_count
from ..counting.recursive import run_recursive_control
from ..dynamics.evaluate import compile_program, mass_matrix
from ..dynamics.program import Program
from ..errors import InvalidInputError, OpcountError
from ..model.arm import PlanarArm
from ..model.chain import Chain

__all__ = [
    "CONTROLLERS",
    "EXTRA_CONTROLLERS",
    "ACCOUNTINGS",
    "PID_OPS",
    "ControllerCost",
    "controller_cost",
    "joint_costs",
    "ControlLaw",
    "python_law",
    "c_law",
    "make_law",
    "ModelBasedController",
    "PIDController",
    "default_pid_gains",
    "make_controller",
]

CONTROLLERS = ("distributed", "central", "pid", "paper")
#: Run only when asked for: ``recursive``, the Newton-Euler recursion split along the chain
#: (`opcount.recursive`, C from `opcount.recursive_codegen`); its delay comes from `opcount.timing`.
EXTRA_CONTROLLERS = ("recursive",)
ACCOUNTINGS = ("paper", "honest")

#: One PID joint controller per sample: e, ed (2 adds), I += dt*e (1 add, 1 mult),
#: kp*e + kv*ed + ki*I (2 adds, 3 mults).
PID_OPS = OpCount(5, 4, 0)


# --- costs -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ControllerCost:
    """What sets a controller's computation delay.

    Attributes
    ----------
    controller, accounting : str
    ops : OpCount
        The operations of the slowest processor (the max joint for distributed controllers,
        the whole controller for ``central``).
    cost : number
        ``ops`` weighted by the add and multiply costs.
    basis : str
        One line saying where the count comes from.
    """

    controller: str
    accounting: str
    ops: OpCount
    cost: float | int
    basis: str


def _max_joint(counts, add_cost, mul_cost):
    costs = [c.ops.cost(add_cost, mul_cost) for c in counts]
    k = max(range(len(costs)), key=costs.__getitem__)
    return counts[k], costs[k]


def controller_cost(controller: str, dof: int, accounting: str = "paper",
                    add_cost: float | int = 1, mul_cost: float | int = 4) -> ControllerCost:
    """The cost per sample of `controller` under `accounting` (see the module docstring).

    Counts include the control law (commanded accelerations u_j); sin/cos are not charged.
    `dof` may be a `Chain`: then its spatial program's counts (`_chain_cost`).
    """
    if isinstance(dof, Chain):
        return _chain_cost(controller, dof, accounting, add_cost, mul_cost)[0]
    if controller not in CONTROLLERS + EXTRA_CONTROLLERS:
        raise InvalidInputError(f"unknown controller {controller!r}; choose from "
                                f"{', '.join(CONTROLLERS + EXTRA_CONTROLLERS)}")
    if accounting not in ACCOUNTINGS:
        raise InvalidInputError(f"unknown accounting {accounting!r}; choose from {', '.join(ACCOUNTINGS)}")
    if controller == "pid":
        return ControllerCost("pid", accounting, PID_OPS, PID_OPS.cost(add_cost, mul_cost),
                              "one PID joint: 5 adds, 4 mults")
    if controller == "recursive":  # same under both accountings: the sweeps run one step after another
        ops = sum((c.ops for c in controller_counts(dof, "recursive", control_law=True)), OpCount(0, 0, 0))
        return ControllerCost(controller, accounting, ops, ops.cost(add_cost, mul_cost),
                              "recursive: all 2N steps in sequence (every quantity once)")
    if accounting == "paper":
        if controller == "paper":
            c, cost = _max_joint(controller_counts(dof, "paper", control_law=True), add_cost, mul_cost)
            return ControllerCost(controller, accounting, c.ops, cost, f"paper inlined tree, joint {c.label}")
        counts = controller_counts(dof, "tree", control_law=True)
        if controller == "distributed":
            c, cost = _max_joint(counts, add_cost, mul_cost)
            return ControllerCost(controller, accounting, c.ops, cost, f"tree, joint {c.label} (max)")
        total = sum((c.ops for c in counts), OpCount(0, 0, 0))
        return ControllerCost(controller, accounting, total, total.cost(add_cost, mul_cost),
                              "sum of the N tree joint costs (the paper's C_Tc)")
    if controller == "central":
        (c,) = controller_counts(dof, "central", control_law=True)
        return ControllerCost(controller, accounting, c.ops, c.ops.cost(add_cost, mul_cost),
                              "central form, every quantity once")
    if controller == "distributed":
        c, cost = _max_joint(controller_counts(dof, "cse", control_law=True), add_cost, mul_cost)
        return ControllerCost(controller, accounting, c.ops, cost, f"cse, joint {c.label} (max)")
    program = form_program(dof, "paper", control_law=True)
    ops = [dag_count(program.ancestors([tau])) for tau in program.outputs]
    costs = [o.cost(add_cost, mul_cost) for o in ops]
    k = max(range(dof), key=costs.__getitem__)
    return ControllerCost(controller, accounting, ops[k], costs[k], f"paper program DAG, joint {k + 1} (max)")


@lru_cache(maxsize=64)
def _chain_counts(chain: Chain, form: str):
    from ..counting.forms import program_counts
    from ..dynamics.spatial import derive_chain

    d = derive_chain(chain, control_law=True)
    return tuple(program_counts(d.program, form, d.sign_inputs))


def _chain_cost(controller: str, chain: Chain, accounting: str, add_cost, mul_cost):
    """(ControllerCost, joint costs or None) of a chain's controller, as for the planar arm:
    ``paper`` inlined trees per joint and central the sum of them (C_Tc); ``honest`` cse per
    joint and the shared central form; ``recursive`` all 2N steps of its split in sequence under
    either. Only distributed, central, pid and recursive exist for a chain."""
    if controller not in ("distributed", "central", "pid", "recursive"):
        raise InvalidInputError(f"controller {controller!r} is not available for a chain (the planar arm's "
                                f"only); choose from distributed, central, pid, recursive")
    if accounting not in ACCOUNTINGS:
        raise InvalidInputError(f"unknown accounting {accounting!r}; choose from {', '.join(ACCOUNTINGS)}")
    if controller == "recursive":  # as the planar arm's: the sweeps run one step after another
        ops = sum((c.ops for c in _chain_counts(chain, "recursive")), OpCount(0, 0, 0))
        return (ControllerCost(controller, accounting, ops, ops.cost(add_cost, mul_cost),
                               "recursive: all 2N steps in sequence (every quantity once)"), None)
    if controller == "pid":
        unit = PID_OPS.cost(add_cost, mul_cost)
        return (ControllerCost("pid", accounting, PID_OPS, unit, "one PID joint: 5 adds, 4 mults"),
                (unit,) * chain.dof)
    counts = _chain_counts(chain, "tree" if accounting == "paper" else "cse")
    own = tuple(c.ops.cost(add_cost, mul_cost) for c in counts)
    if controller == "distributed":
        c, cost = _max_joint(counts, add_cost, mul_cost)
        form = "tree" if accounting == "paper" else "cse"
        return ControllerCost(controller, accounting, c.ops, cost, f"{form}, joint {c.label} (max)"), own
    if accounting == "paper":
        total = sum((c.ops for c in counts), OpCount(0, 0, 0))
        return (ControllerCost(controller, accounting, total, total.cost(add_cost, mul_cost),
                               "sum of the N tree joint costs (the paper's C_Tc)"), None)
    (c,) = _chain_counts(chain, "central")
    return (ControllerCost(controller, accounting, c.ops, c.ops.cost(add_cost, mul_cost),
                           "central form, every quantity once"), None)


def joint_costs(controller: str, dof: int, accounting: str = "paper", add_cost: float | int = 1,
                mul_cost: float | int = 4) -> tuple | None:
    """Each joint processor's own cost per sample (None for a controller on one processor:
    central, recursive). The largest is `controller_cost`'s cost: it sets T_d."""
    if isinstance(dof, Chain):
        return _chain_cost(controller, dof, accounting, add_cost, mul_cost)[1]
    if controller in ("central", "recursive"):
        return None
    if controller == "pid":
        return (PID_OPS.cost(add_cost, mul_cost),) * dof
    if accounting == "paper":
        form = "paper" if controller == "paper" else "tree"
        return tuple(c.ops.cost(add_cost, mul_cost) for c in controller_counts(dof, form, control_law=True))
    if controller == "distributed":
        return tuple(c.ops.cost(add_cost, mul_cost) for c in controller_counts(dof, "cse", control_law=True))
    program = form_program(dof, "paper", control_law=True)
    return tuple(dag_count(program.ancestors([tau])).cost(add_cost, mul_cost) for tau in program.outputs)


# --- control laws (the generated programs, compiled or in Python) -----------------------------------


@dataclass(frozen=True)
class ControlLaw:
    """Eq. 4 for one arm, gains fixed: ``joint(i, ...)`` is tau_i (K_i, i from 1),
    ``central(...)`` all N torques. Arguments: q, qd, q_des, qd_des, qdd_des as float lists.

    Attributes
    ----------
    form : str
        ``"cse"`` (correct dynamics) or ``"paper"``.
    backend : str
        ``"c"`` (the compiled generated code) or ``"python"``.
    """

    form: str
    backend: str
    joint: Callable[..., float] = field(repr=False)
    central: Callable[..., list] = field(repr=False)
    joints: Callable[..., list] = field(repr=False)
    _keep: Any = field(default=None, repr=False, compare=False)


def _sub_program(program: Program, k: int) -> Program:
    """The part of `program` that tau_{k+1} needs: what controller K_{k+1} evaluates."""
    tau = program.outputs[k]
    return Program(program.dof, program.variant, program.inputs, tuple(program.ancestors([tau])), (tau,),
                   program.trig_inputs)


@lru_cache(maxsize=32)
def _joint_functions(dof: int, form: str):
    program = form_program(dof, form, control_law=True)
    # the central controller is always the correct shared program, as in the generated central.c
    central = compile_program(form_program(dof, "central", control_law=True))
    return tuple(compile_program(_sub_program(program, k)) for k in range(dof)), central


def python_law(arm: PlanarArm, form: str, kp: Sequence[float], kv: Sequence[float]) -> ControlLaw:
    """The control-law programs of `form`, per joint, evaluated in Python."""
    functions, whole = _joint_functions(arm.dof, form)
    m, ln, g = list(arm.masses), list(arm.lengths), arm.gravity
    kp, kv = list(kp), list(kv)

    def joint(i, q, qd, q_des, qd_des, qdd_des):
        return functions[i - 1](q, qd, q_des, qd_des, qdd_des, kp, kv, m, ln, g)[0]

    def joints(q, qd, q_des, qd_des, qdd_des):
        return [f(q, qd, q_des, qd_des, qdd_des, kp, kv, m, ln, g)[0] for f in functions]

    def central(q, qd, q_des, qd_des, qdd_des):
        return list(whole(q, qd, q_des, qd_des, qdd_des, kp, kv, m, ln, g))

    return ControlLaw(form, "python", joint, central, joints)


#: ``progress(iterable, total, description)`` for the compiler runs of the current `c_law` call
#: (set around it by `make_controller`; a context variable, so the cached builder stays a function of N).
_BUILD_PROGRESS: ContextVar[Callable | None] = ContextVar("build_progress", default=None)


@lru_cache(maxsize=1)
def _generator_fingerprint() -> str:
    """A hash of everything that shapes the generated controllers: opcount's own sources and C
    templates (and its version), so a cached library is never one an older generator wrote."""
    from importlib import resources

    from ..version import __version__

    digest = hashlib.sha256(__version__.encode())
    package = Path(__file__).resolve().parents[1]
    for path in sorted(package.rglob("*.py")):
        digest.update(path.read_bytes())
    for item in sorted(resources.files("opcount.templates").iterdir(), key=lambda x: x.name):
        if item.name.endswith(".j2"):
            digest.update(item.read_bytes())
    return digest.hexdigest()


@lru_cache(maxsize=16)
def _compiled(dof: int, form: str, part: str = "all"):
    """The generated controllers of (N, form), compiled once per process (parameters and gains
    are run-time arguments of the generated functions, so one library serves every arm); `part`
    (``opcount.codegen.build.PARTS``) limits the build to what a controller calls.

    The library is also kept in the plant's cache folder, keyed by the generator's sources, N,
    form, part and compiler, so a later run loads it instead of generating and compiling again
    (the default simulation spent most of its time there). The cache is best effort: a folder
    that cannot be used means a fresh build, never an error."""
    from ..codegen.build import CompiledArm, find_compiler, load_generated
    from ..codegen.perjoint import generate
    from .plant import cache_dir, keep_in_cache

    try:
        folder = cache_dir()
        key = hashlib.sha256(" ".join([_generator_fingerprint(), str(dof), form, part, *find_compiler()])
                             .encode()).hexdigest()[:16]
        library = folder / f"controllers-{form}-{part}-{dof}-{key}.so"
        declarations = library.with_suffix(".cdef")
        if library.is_file() and declarations.is_file():
            return CompiledArm(library, declarations.read_text())
    except (OpcountError, OSError):
        folder = None

    bar = _BUILD_PROGRESS.get()

    def shown(label: str):
        return None if bar is None else (lambda it, total: bar(it, total, label))

    code = generate(dof, form, progress=shown(f"generating the C ({form}, N = {dof})"))
    what = "joint controllers" if part == "joints" else "central controller" if part == "central" else "C"
    compiled = load_generated(code, part=part, progress=shown(f"compiling the {what} (N = {dof})"))
    if folder is not None:
        keep_in_cache(compiled.path, compiled.declarations, library, declarations)
    return compiled


def _c_calls(compiled, params, kp: Sequence[float], kv: Sequence[float], n: int, part: str):
    """cffi calls of a loaded controller library (a planar arm's or a chain's) and its parameter
    struct `params`: ``(joint, joints, central, keep)``; the gains and the input and torque
    buffers are allocated once (`keep` holds them alive). ``joint``/``joints`` raise with
    ``part="central"``, ``central`` with ``part="joints"``."""
    ffi, lib = compiled.ffi, compiled.lib
    gains = ffi.new("opc_gains *", {"kp": [float(v) for v in kp], "kv": [float(v) for v in kv]})
    inputs = ffi.new("opc_inputs *")
    tau = ffi.new("double[]", n)
    functions = compiled.joint_functions if part != "central" else []
    central_fn = lib.opc_central_control if part != "joints" else None
    unpack = ffi.unpack

    def fill(q, qd, q_des, qd_des, qdd_des):
        inputs.q[0:n] = q
        inputs.qd[0:n] = qd
        inputs.q_des[0:n] = q_des
        inputs.qd_des[0:n] = qd_des
        inputs.qdd_des[0:n] = qdd_des

    def joint(i, q, qd, q_des, qd_des, qdd_des):
        if not functions:
            raise InvalidInputError("this law was built with the central controller only (part='central')")
        fill(q, qd, q_des, qd_des, qdd_des)
        return functions[i - 1](params, gains, inputs)

    def joints(q, qd, q_des, qd_des, qdd_des):
        # Every K_i reads the same sampled inputs: fill them once, then call each joint's function.
        fill(q, qd, q_des, qd_des, qdd_des)
        return [f(params, gains, inputs) for f in functions]

    def central(q, qd, q_des, qd_des, qdd_des):
        if central_fn is None:
            raise InvalidInputError("this law was built with the joint controllers only (part='joints')")
        fill(q, qd, q_des, qd_des, qdd_des)
        central_fn(params, gains, inputs, tau)
        return unpack(tau, n)

    return joint, joints, central, (compiled, params, gains, inputs, tau)


def c_law(arm: PlanarArm, form: str, kp: Sequence[float], kv: Sequence[float], part: str = "all") -> ControlLaw:
    """The generated C of `form` (``opcount generate --form cse|paper``), compiled and loaded.

    ``joint(i, ...)`` calls ``opc_joint_<i>_control`` and ``central(...)`` calls
    ``opc_central_control``, through cffi, with the structs of ``opcount_arm.h`` allocated once.
    With ``part="central"`` only central.c is compiled (``joint``/``joints`` then raise), with
    ``part="joints"`` only the joint files (``central`` raises).
    Raises `OpcountError` (`cbuild.CompilerNotFound`, `cbuild.BuildError`) if it cannot be built.
    """
    compiled = _compiled(arm.dof, form, part)
    params = compiled.ffi.new("opc_arm_params *", {"m": list(arm.masses), "l": list(arm.lengths), "g": arm.gravity})
    joint, joints, central, keep = _c_calls(compiled, params, kp, kv, arm.dof, part)
    return ControlLaw(form, "c", joint, central, joints, keep)


def make_law(arm: PlanarArm, form: str, kp, kv, backend: str = "auto", part: str = "all"
             ) -> tuple[ControlLaw, str | None]:
    """`c_law` (of `part`) if it works (unless ``backend="python"``), else `python_law` and the reason."""
    if backend not in ("auto", "c", "python"):
        raise InvalidInputError(f"unknown backend {backend!r}; choose from auto, c, python")
    if backend != "python":
        try:
            return c_law(arm, form, kp, kv, part), None
        except OpcountError as exc:
            if backend == "c":
                raise
            return python_law(arm, form, kp, kv), str(exc)
    return python_law(arm, form, kp, kv), None


# --- controllers -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelBasedController:
    """Eq. 4 as ``distributed`` (N joint calls) or ``central`` (one call)."""

    name: str
    law: ControlLaw
    distributed: bool
    dof: int

    @property
    def backend(self) -> str:
        return self.law.backend

    def initial_memory(self):
        return None

    def __call__(self, memory, dt, q, qd, q_des, qd_des, qdd_des):
        if self.distributed:
            return self.law.joints(q, qd, q_des, qd_des, qdd_des), None
        return self.law.central(q, qd, q_des, qd_des, qdd_des), None


@dataclass(frozen=True)
class PIDController:
    """Independent-joint PID: tau_i = kp_i e_i + kv_i ed_i + ki_i I_i, e = q_des - q,
    ed = qd_des - qd, I_i += dt e_i (rectangle rule, updated before use). Gains in N m/rad,
    N m s/rad, N m/(rad s). Memory: the integrals.

    ``backend="c"``: the simulation runs this law, the event loop and the plant in one compiled
    function (`opcount.simulation.pidloop`, equal to this Python step to rounding); calling the
    object still steps it in Python."""

    kp: tuple[float, ...]
    kv: tuple[float, ...]
    ki: tuple[float, ...]
    name: str = "pid"
    backend: str = "python"

    @property
    def dof(self) -> int:
        return len(self.kp)

    def initial_memory(self):
        return [0.0] * self.dof

    def __call__(self, memory, dt, q, qd, q_des, qd_des, qdd_des):
        tau, integral = [], []
        for i in range(len(q)):
            e = q_des[i] - q[i]
            acc = memory[i] + dt * e
            integral.append(acc)
            tau.append(self.kp[i] * e + self.kv[i] * (qd_des[i] - qd[i]) + self.ki[i] * acc)
        return tau, integral


def default_pid_gains(arm: PlanarArm, q_ref, kp) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """PID gains that put each joint's poles at -w three times, w = sqrt(kp_i), for a joint
    seen as an isolated inertia J_i = M_ii(q_ref) (what one tunes from the model at a nominal
    pose, then leaves fixed): kp = 3 J w^2, kv = 3 J w, ki = J w^3."""
    if isinstance(arm, Chain):
        from .chain import chain_mass_matrix

        M = chain_mass_matrix(arm, q_ref)
    else:
        M = mass_matrix(arm, q_ref)
    out_p, out_v, out_i = [], [], []
    for i, k in enumerate(kp):
        if not (math.isfinite(k) and k >= 0):
            raise InvalidInputError(f"kp must be finite and >= 0, got {k:g}")
        w, J = math.sqrt(k), float(M[i, i])
        gains = (3 * J * w * w, 3 * J * w, J * w * w * w)  # w * w * w: inf on overflow, where ** raises
        if not all(map(math.isfinite, gains)):
            raise InvalidInputError(f"the default PID gains for kp = {k:g} overflow: give --pid-kp, --pid-kv "
                                    f"and --pid-ki, or a smaller kp")
        out_p.append(gains[0])
        out_v.append(gains[1])
        out_i.append(gains[2])
    return tuple(out_p), tuple(out_v), tuple(out_i)


def recursive_law(arm, kp: Sequence[float], kv: Sequence[float], backend: str = "auto"):
    """Eq. 4 under the recursive split as a `ControlLaw`.

    ``backend="auto"`` compiles the generated C (once per N and process) and falls back to
    `opcount.counting.recursive.run_recursive_control` in Python if that fails; returns
    ``(law, reason or None)``.
    """
    from ..codegen.recursive import cached_recursive_library  # the C compiler only when asked

    n = arm.dof
    kp, kv = [float(x) for x in kp], [float(x) for x in kv]
    reason = None
    if backend != "python":
        try:
            lib = cached_recursive_library(n)
            p, k = lib.params(arm, kp, kv)

            def joints(q, qd, q_des, qd_des, qdd_des):
                return lib.control(p, k, q, qd, q_des, qd_des, qdd_des)

            return ControlLaw("recursive", "c", lambda i, *x: joints(*x)[i - 1], joints, joints, (lib, p, k)), None
        except OpcountError as exc:
            if backend == "c":
                raise
            reason = str(exc)

    def py_joints(q, qd, q_des, qd_des, qdd_des):
        return run_recursive_control(arm, q, qd, q_des, qd_des, qdd_des, kp, kv).tolist()

    return ControlLaw("recursive", "python", lambda i, *x: py_joints(*x)[i - 1], py_joints, py_joints), reason


def make_controller(name: str, arm: PlanarArm, kp, kv, pid_gains=None, backend: str = "auto",
                    progress: Callable[[Any, int, str], Any] | None = None):
    """Build controller `name`; returns (controller, note or None about a Python fallback).

    Only what the controller calls is compiled: ``central`` central.c, ``distributed`` and
    ``paper`` the joint files. `progress` (``progress(iterable, total, description)``) shows the
    compiler runs."""
    token = _BUILD_PROGRESS.set(progress)
    try:
        return _make_controller(name, arm, kp, kv, pid_gains, backend)
    finally:
        _BUILD_PROGRESS.reset(token)


def _make_controller(name: str, arm: PlanarArm, kp, kv, pid_gains, backend: str):
    if isinstance(arm, Chain):
        return _chain_controller(name, arm, kp, kv, pid_gains, backend)
    if name == "pid":
        if pid_gains is None:
            raise InvalidInputError("pid needs gains (see default_pid_gains)")
        pid = PIDController(*map(tuple, pid_gains))
        if backend == "python":
            return pid, None
        from .pidloop import load_pid_loop  # the whole closed loop in C (`opcount.simulation.pidloop`)

        try:
            load_pid_loop(arm.dof)
        except OpcountError as exc:
            if backend == "c":
                raise
            return pid, str(exc)
        return replace(pid, backend="c"), None
    if name == "recursive":
        law, reason = recursive_law(arm, kp, kv, backend)
        return ModelBasedController(name, law, True, arm.dof), reason
    if name not in CONTROLLERS:
        raise InvalidInputError(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}")
    part = "central" if name == "central" else "joints"
    law, reason = make_law(arm, "paper" if name == "paper" else "cse", kp, kv, backend, part)
    return ModelBasedController(name, law, name != "central", arm.dof), reason


def _chain_controller(name: str, chain: Chain, kp, kv, pid_gains, backend: str):
    """A chain's controller: its generated ``opc_central_control`` or ``opc_joint_<i>_control``
    (compiled only as needed), ``opc_recursive_control`` of its recursive split, or PID (its whole
    loop in C with the plant: `pidloop`)."""
    from .chain import CHAIN_CONTROLLERS, chain_library, chain_recursive_library, check_chain_backend

    check_chain_backend(backend)
    if name not in CHAIN_CONTROLLERS:
        raise InvalidInputError(f"controller {name!r} is not available for a chain (the planar arm's only); "
                                f"choose from {', '.join(CHAIN_CONTROLLERS)}")
    if name == "pid":
        if pid_gains is None:
            raise InvalidInputError("pid needs gains (see default_pid_gains)")
        chain_library(chain, "central")  # its C loop is in the plant's library (built here if not yet)
        return PIDController(*map(tuple, pid_gains), backend="c"), None
    if name == "recursive":
        lib, p = chain_recursive_library(chain)
        k = lib.ffi.new("opc_gains *", {"kp": [float(v) for v in kp], "kv": [float(v) for v in kv]})

        def sweeps(q, qd, q_des, qd_des, qdd_des):
            return lib.control(p, k, q, qd, q_des, qd_des, qdd_des)

        law = ControlLaw("recursive", "c", lambda i, *x: sweeps(*x)[i - 1], sweeps, sweeps, (lib, p, k))
        return ModelBasedController(name, law, True, chain.dof), None
    part = "central" if name == "central" else "joints"
    compiled, params = chain_library(chain, part)
    joint, joints, central, keep = _c_calls(compiled, params, kp, kv, chain.dof, part)
    if name == "central":
        law = ControlLaw("cse", "c", lambda i, *x: central(*x)[i - 1], central, central, keep)
    else:
        law = ControlLaw("cse", "c", joint, joints, joints, keep)
    return ModelBasedController(name, law, name != "central", chain.dof), None
