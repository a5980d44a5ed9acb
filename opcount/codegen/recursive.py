"""Generated C for the ``recursive`` form: a forward and a backward step per joint, and their messages.

`generate_recursive` returns an `opcount.codegen.GeneratedCode` (so `codegen.write_generated`
writes it) with the files::

    opcount_arm.h   OPC_DOF; opc_arm_params, opc_gains, opc_joint_state (one joint's sample);
                    the message structs opc_fwd_<i> (K_i -> K_{i+1}) and opc_bwd_<i> (K_{i+1} -> K_i),
                    opc_k<i>_mem (what K_i keeps between its steps); every prototype
    joint_<i>.c     opc_k<i>_forward and opc_k<i>_backward: controller K_i's two steps
    chain.c         opc_recursive_control: the chain of calls in one process (forward 1..N,
                    backward N..1), for tests, simulation and as the reference schedule
    Makefile, CMakeLists.txt, README.md

Each step is one ``const double name = expr;`` per quantity of `opcount.recursive`'s
split, printed by `opcount.cprinter.ArmCPrinter`; a step reads only its own joint's
sample, the parameters and gains, its memory and the message it receives. The
counts in each file's header are the steps' counts (``opcount analyze --form
recursive --control-law`` sums them per joint). Parameters are run-time arguments.

The same function and templates generate a serial `Chain` (``generate_recursive(chain)``, or
``generate_chain(chain, form="recursive")``): the scheme is `recursive_scheme_of` the chain's
control-law program (`opcount.dynamics.spatial.derive_chain`), opc_arm_params holds the chain's
symbolic parameters (`opcount.codegen.printer.parameter_fields`; ``numeric_inertia`` bakes the
file's values in) and the messages carry the spatial quantities that cross each joint, one scalar
per component (w2x, dw2z, f3y, ...). A joint with Coulomb friction evaluates sign(qd_i) from its
own sample.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType

import sympy as sp

from ..analysis.analyze import check_cost_weights
from ..arguments import naming, optional_callable
from ..arguments import text as text_argument
from ..counting.ops import OpCount, dag_count
from ..counting.recursive import RecursiveScheme, Step, recursive_scheme, recursive_scheme_of
from ..dynamics.newton_euler import ArmSymbols
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError
from ..model.arm import check_dof
from ..model.chain import Chain
from ..version import __version__
from .build import RecursiveLibrary
from .modelnotes import chain_header_lines
from .perjoint import (
    CMAKE_FILE,
    MARKER,
    PLANAR_PARAM_FIELDS,
    RECURSIVE_TEMPLATES,
    FunctionCount,
    GeneratedCode,
    cmake_lists,
    joint_file,
)
from .printer import ArmCPrinter, chain_parameter_names, parameter_fields
from .templating import template_environment
from .trig import trig_lines

__all__ = ["generate_recursive", "load_recursive", "cached_recursive_library"]

_STEM_FIELD = {"q": "q", "qd": "qd", "q_des": "q_des", "qd_des": "qd_des", "qdd_des": "qdd_des"}


class _StepPrinter(ArmCPrinter):
    """ArmCPrinter with one step's own names: its sample (own->), message (in->), memory (mem->)."""

    def __init__(self, dof: int, names: dict[sp.Symbol, str], parameters: dict[sp.Symbol, str] | None) -> None:
        super().__init__(dof, "struct", parameters=parameters)
        self._step_names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self._step_names.get(expr) or super()._print_Symbol(expr)


@lru_cache(maxsize=8)
def _vectors(dof: int) -> tuple[tuple[sp.Symbol, ...], ...]:
    """q, s, c, sgn and the sample's vectors (_STEM_FIELD order), built once per N: each ArmSymbols
    property makes a fresh tuple, and rebuilding them per step made generation cubic in N."""
    S = ArmSymbols(dof)
    signs = tuple(sp.Symbol(f"sgn_{k}", real=True) for k in range(1, dof + 1))
    return (S.q, S.s, S.c, signs, *(getattr(S, stem) for stem in _STEM_FIELD))


def _own_fields(i: int, dof: int) -> dict[sp.Symbol, str]:
    sample = _vectors(dof)[4:]
    return {vec[i - 1]: f"own->{field}" for vec, field in zip(sample, _STEM_FIELD.values())}


def _step_body(step: Step, dof: int, received: dict[sp.Symbol, str], local_memory: dict[sp.Symbol, str],
               parameters: dict[sp.Symbol, str] | None) -> dict:
    """Statements of one step: trig, signs, quantities, and what it writes to memory and its message."""
    angles, sines, cosines, signs = _vectors(dof)[:4]
    i = step.controller
    names = {**_own_fields(i, dof), **received, **local_memory}
    computed = {q.symbol for q in step.quantities}
    leaves = {s for q in step.quantities for s in q.operands if s not in computed}
    trig: dict[str, list[tuple[str, str]]] = {"sin": [], "cos": []}
    for k in range(dof):
        for sym, fn in ((sines[k], "sin"), (cosines[k], "cos")):
            if sym in leaves:
                angle = angles[k]
                source = names.get(angle)
                if source is None:
                    raise AssertionError(f"{step.name} needs {sym} but holds no q{k + 1}")
                trig[fn].append((sym.name, source))
    # sign(qd_i) of a chain's Coulomb friction, from the node's own rate (no arithmetic).
    sign_lines = [{"code": f"const double {sym.name} = own->qd > 0.0 ? 1.0 : (own->qd < 0.0 ? -1.0 : 0.0);",
                   "comment": f"sign of qd{i} (Coulomb friction)"}
                  for sym in (signs[i - 1],) if sym in leaves and sym not in names]
    printer = _StepPrinter(dof, names, parameters)
    lines = [{"code": printer.statement(q.name, q.expr), "comment": q.description} for q in step.quantities]
    locals_ = computed | ({signs[i - 1]} if sign_lines else set())
    return {"trig": trig_lines(trig["sin"], trig["cos"]), "ntrig": len(trig["sin"]) + len(trig["cos"]),
            "lines": sign_lines + lines, "names": names, "computed": locals_}


def _value(sym: sp.Symbol, body: dict) -> str:
    return sym.name if sym in body["computed"] else body["names"][sym]


@dataclass(frozen=True)
class _Struct:
    name: str
    fields: tuple[str, ...]
    comment: str


@dataclass(frozen=True)
class _Model:
    """What differs between the planar arm and a chain: the scheme, the parameter struct, the wording."""

    scheme: RecursiveScheme
    parameters: dict[sp.Symbol, str] | None  # C names of a chain's parameters (None: the planar m, l, g)
    context: dict  # template variables: title, analyze_args, command, param_doc, param_fields, ...


_PLANAR_WORDS = {
    "fwd_what": "omega_i, alpha_i, the tip acceleration a_i (and u_i of Eq. 4)",
    "bwd_what": "F_i, f_i, n_i = tau_i",
    "fwd_md": "ω_i, α_i, a_i and u_i of Eq. 4",
    "bwd_md": "F_i, f_i, n_i = τ_i",
    "param_doc": "Tip mass m[i] (kg) and length l[i] (m) of link i+1; gravitational acceleration g (m/s^2).",
    "param_fields": tuple((decl, None) for decl, _ in PLANAR_PARAM_FIELDS),
    "frame_note": "angles of joint i relative to link i-1, gravity along -y of the base",
    "model_lines": (),
    "baked": False,
}
_CHAIN_WORDS = {
    "fwd_what": "link i's velocities and accelerations w_i, dw_i, a_i (and u_i of Eq. 4)",
    "bwd_what": "link i's forces and moments F_i, N_i, f_i, n_i and tau_i",
    "fwd_md": "link i's velocities and accelerations w_i, dw_i, a_i and u_i of Eq. 4",
    "bwd_md": "link i's inertial force and moment, the joint force f_i and moment n_i, τ_i",
    "param_doc": "The model's run-time parameters; index i is link (joint) i+1.",
    "frame_note": "q_i about (along) joint i's axis in its joint frame, as in the model file; "
                  "gravity as the file's base frame",
}


def _planar_model(dof: int, command: str | None) -> _Model:
    return _Model(recursive_scheme(dof, control_law=True), None, {
        **_PLANAR_WORDS, "title": f"planar {dof}R arm", "analyze_args": f"--dof {dof}",
        "command": command or f"opcount generate --dof {dof} --form recursive"})


def _chain_model(chain: Chain, numeric_inertia: bool, symbolic_geometry: bool, snap: float,
                 command: str | None, source: str | None) -> _Model:
    d = derive_chain(chain, control_law=True, numeric_inertia=numeric_inertia,
                     symbolic_geometry=symbolic_geometry, snap=snap)
    symbols = {s for s, _ in d.parameters}
    kinds = "".join(j.kind for j in chain.joints)
    source = source or f"<chain {chain.name}>"
    flags = "".join(f" {flag}" for flag, on in (("--numeric-inertia", numeric_inertia),
                                                ("--symbolic-geometry", symbolic_geometry))
                    if on and flag not in source)
    return _Model(recursive_scheme_of(d.program, control_law=True), chain_parameter_names(symbols), {
        **_CHAIN_WORDS, "title": f"{chain.dof}-joint chain {chain.name} ({kinds})",
        "analyze_args": source + flags, "param_fields": parameter_fields(symbols), "baked": numeric_inertia,
        "model_lines": chain_header_lines(chain, parameter_fields(symbols)),
        "command": command or f"generate_chain({chain.name!r}, 'recursive', numeric_inertia={numeric_inertia})"})


def generate_recursive(dof: int | Chain, add_cost: float | int = 1, mul_cost: float | int = 4,
                       command: str | None = None, progress=None, *, numeric_inertia: bool = False,
                       symbolic_geometry: bool = False, snap: float = 1e-9,
                       source: str | None = None) -> GeneratedCode:
    """C of the recursive split of Eq. 4 for the planar `dof`-R arm, or for a serial `Chain`
    (see the module docstring).

    Parameters
    ----------
    dof : int or Chain
        Degrees of freedom of the planar arm, or a chain (as for `opcount.analysis.analyze.analyze`):
        its spatial Newton-Euler program (`opcount.dynamics.spatial.derive_chain`), split by
        `recursive_scheme_of`.
    add_cost, mul_cost : number
        Weights of the cost stated in the header comments.
    command : str, optional
        The command line recorded in the headers.
    progress : callable, optional
        ``progress(iterable, total)`` wraps the loop over joints.
    numeric_inertia, symbolic_geometry, snap
        A chain only: as `derive_chain` (``numeric_inertia`` is ``--bake-params``).
    source : str, optional
        A chain only: how `opcount analyze` names the model (``--urdf ur5.urdf --tip tool0``).
    """
    text_argument("command", command, optional=True)
    text_argument("source", source, optional=True)
    optional_callable("progress", progress)
    model_notes = tuple(f"model: {note}" for note in dof.notes) if isinstance(dof, Chain) else ()
    if isinstance(dof, Chain):
        add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
        spec = _chain_model(dof, numeric_inertia, symbolic_geometry, snap, command, source)
    else:
        if numeric_inertia or symbolic_geometry or source is not None:
            raise InvalidInputError("numeric_inertia, symbolic_geometry and source apply to a Chain, "
                                    "not the planar arm")
        with naming("dof"):
            dof = check_dof(dof)
        add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
        spec = _planar_model(dof, command)
    scheme, parameters = spec.scheme, spec.parameters
    dof = scheme.dof
    fwd_structs, bwd_structs, mem_structs, joints, counts = [], [], [], [], []
    for i in range(1, dof):
        # C has no empty struct: a message with nothing to carry keeps one unused member.
        fwd_structs.append(_Struct(f"opc_fwd_{i}", tuple(s.name for s in scheme.forward[i - 1].sends) or ("unused",),
                                   f"K_{i} -> K_{i + 1}, after K_{i}'s forward step"))
        bwd_structs.append(_Struct(f"opc_bwd_{i}", tuple(s.name for s in scheme.backward[i].sends) or ("unused",),
                                   f"K_{i + 1} -> K_{i}, after K_{i + 1}'s backward step"))
    items = range(1, dof + 1)
    for i in progress(items, dof) if progress else items:
        fwd, bwd = scheme.forward[i - 1], scheme.backward[i - 1]
        tau = scheme.program.outputs[i - 1]
        f_recv = {s: f"in->{s.name}" for s in fwd.receives}
        f_body = _step_body(fwd, dof, f_recv, {}, parameters)
        # What the backward step reads, sends or returns of the forward step's: kept in K_i's memory.
        wanted = {s for q in bwd.quantities for s in q.operands} | set(bwd.sends) | {tau}
        kept = sorted({s for s in wanted if s in f_body["computed"] or s in f_recv}, key=lambda s: s.name)
        b_recv = {s: f"in->{s.name}" for s in bwd.receives}
        b_body = _step_body(bwd, dof, b_recv, {s: f"mem->{s.name}" for s in kept}, parameters)
        mem_structs.append(_Struct(f"opc_k{i}_mem", tuple(s.name for s in kept) or ("unused",),
                                   f"what K_{i}'s forward step keeps for its backward step"))
        f_ops, b_ops = fwd.ops, bwd.ops
        control = lambda st: dag_count(q for q in st.quantities if q.name.startswith("u_"))  # noqa: E731
        fc_f = FunctionCount(joint_file(i), f"opc_k{i}_forward", f"{i}.forward", f_ops, control(fwd),
                             f_body["ntrig"], f_ops.cost(add_cost, mul_cost))
        fc_b = FunctionCount(joint_file(i), f"opc_k{i}_backward", f"{i}.backward", b_ops, control(bwd),
                             b_body["ntrig"], b_ops.cost(add_cost, mul_cost))
        counts += [fc_f, fc_b]
        joints.append({
            "index": i,
            "forward": {**f_body, "count": fc_f,
                        "mem": [(s.name, _value(s, f_body)) for s in kept],
                        "out": [(s.name, _value(s, f_body)) for s in fwd.sends]},
            "backward": {**b_body, "count": fc_b,
                         "out": [(s.name, _value(s, b_body)) for s in bwd.sends],
                         "ret": _value(tau, b_body) if tau not in b_body["names"] else b_body["names"][tau]},
            "total": f_ops + b_ops,
            "total_cost": (f_ops + b_ops).cost(add_cost, mul_cost),
        })
    context = {
        **spec.context,
        "version": __version__, "marker": MARKER, "dof": dof, "add_cost": add_cost, "mul_cost": mul_cost,
        "fwd_structs": fwd_structs, "bwd_structs": bwd_structs, "mem_structs": mem_structs, "joints": joints,
        "total": sum((j["total"] for j in joints), OpCount()),
    }
    env = template_environment()
    files = {name: env.get_template(template).render(context, file=name) for template, name in RECURSIVE_TEMPLATES}
    joint_template = env.get_template("recursive_joint.c.j2")
    for joint in joints:
        name = joint_file(joint["index"])
        files[name] = joint_template.render(context, joint=joint, file=name)
    files[CMAKE_FILE] = cmake_lists(env, context, files)
    notes = ["form 'recursive': each K_i computes link i only; run forward 1..N, then backward N..1 "
             "(opc_recursive_control in chain.c does it in one process)"]
    if spec.context["baked"]:
        notes.append("inertial parameters are baked in (numeric_inertia): opc_arm_params holds only what is left")
    notes += model_notes
    return GeneratedCode(dof, "recursive", None, add_cost, mul_cost, MappingProxyType(files), tuple(counts),
                         tuple(notes), baked=spec.context["baked"] if spec.parameters is not None else None)


# --- compiling and calling (tests, simulation) ------------------------------------------------------


def load_recursive(code: GeneratedCode) -> RecursiveLibrary:
    """Write `code` (from `generate_recursive`) to a private folder, compile it and load it.

    Raises `opcount.cbuild.CompilerNotFound` or `BuildError` (both `OpcountError`).
    """
    work = tempfile.TemporaryDirectory(prefix="opcount-recursive-")
    try:
        src = Path(work.name) / "src"
        src.mkdir()
        for name, text in code.files.items():
            (src / name).write_text(text, encoding="utf-8")
    except BaseException:
        work.cleanup()
        raise
    return RecursiveLibrary(src, work)


_LIBRARIES: dict[int, RecursiveLibrary] = {}


def cached_recursive_library(dof: int) -> RecursiveLibrary:
    """The generated recursive chain of a `dof`-R arm, compiled once per N and process."""
    return _LIBRARIES.get(dof) or _LIBRARIES.setdefault(dof, load_recursive(generate_recursive(dof)))
