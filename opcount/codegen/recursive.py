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
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import jinja2
import sympy as sp

from ..analysis.analyze import check_cost_weights
from ..counting.ops import OpCount, dag_count
from ..counting.recursive import Step, recursive_scheme
from ..dynamics.newton_euler import ArmSymbols
from ..model.arm import check_dof
from ..version import __version__
from .build import RecursiveLibrary
from .perjoint import CMAKE_FILE, MARKER, RECURSIVE_TEMPLATES, FunctionCount, GeneratedCode, cmake_lists, joint_file
from .printer import ArmCPrinter
from .trig import trig_lines

__all__ = ["generate_recursive", "load_recursive", "cached_recursive_library"]

_STEM_FIELD = {"q": "q", "qd": "qd", "q_des": "q_des", "qd_des": "qd_des", "qdd_des": "qdd_des"}


class _StepPrinter(ArmCPrinter):
    """ArmCPrinter with one step's own names: its sample (own->), message (in->), memory (mem->)."""

    def __init__(self, dof: int, names: dict[sp.Symbol, str]) -> None:
        super().__init__(dof, "struct")
        self._step_names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self._step_names.get(expr) or super()._print_Symbol(expr)


def _environment() -> jinja2.Environment:
    folder = resources.files("opcount.templates")

    def load(name: str) -> str | None:
        path = folder / name
        return path.read_text(encoding="utf-8") if path.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)


@lru_cache(maxsize=8)
def _vectors(dof: int) -> tuple[tuple[sp.Symbol, ...], ...]:
    """q, s, c and the sample's vectors (_STEM_FIELD order), built once per N: each ArmSymbols
    property makes a fresh tuple, and rebuilding them per step made generation cubic in N."""
    S = ArmSymbols(dof)
    return (S.q, S.s, S.c, *(getattr(S, stem) for stem in _STEM_FIELD))


def _own_fields(i: int, dof: int) -> dict[sp.Symbol, str]:
    sample = _vectors(dof)[3:]
    return {vec[i - 1]: f"own->{field}" for vec, field in zip(sample, _STEM_FIELD.values())}


def _step_body(step: Step, dof: int, received: dict[sp.Symbol, str], local_memory: dict[sp.Symbol, str]) -> dict:
    """Statements of one step: trig, quantities, and what it writes to memory and its message."""
    angles, sines, cosines = _vectors(dof)[:3]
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
    printer = _StepPrinter(dof, names)
    lines = [{"code": printer.statement(q.name, q.expr), "comment": q.description} for q in step.quantities]
    return {"trig": trig_lines(trig["sin"], trig["cos"]), "ntrig": len(trig["sin"]) + len(trig["cos"]),
            "lines": lines, "names": names, "computed": computed}


def _value(sym: sp.Symbol, body: dict) -> str:
    return sym.name if sym in body["computed"] else body["names"][sym]


@dataclass(frozen=True)
class _Struct:
    name: str
    fields: tuple[str, ...]
    comment: str


def generate_recursive(dof: int, add_cost: float | int = 1, mul_cost: float | int = 4,
                       command: str | None = None, progress=None) -> GeneratedCode:
    """C of the recursive split of Eq. 4 for the planar `dof`-R arm (see the module docstring).

    Parameters
    ----------
    dof : int
    add_cost, mul_cost : number
        Weights of the cost stated in the header comments.
    command : str, optional
        The command line recorded in the headers.
    progress : callable, optional
        ``progress(iterable, total)`` wraps the loop over joints.
    """
    dof = check_dof(dof)
    add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
    scheme = recursive_scheme(dof, control_law=True)
    fwd_structs, bwd_structs, mem_structs, joints, counts = [], [], [], [], []
    for i in range(1, dof):
        fwd_structs.append(_Struct(f"opc_fwd_{i}", tuple(s.name for s in scheme.forward[i - 1].sends),
                                   f"K_{i} -> K_{i + 1}, after K_{i}'s forward step"))
        bwd_structs.append(_Struct(f"opc_bwd_{i}", tuple(s.name for s in scheme.backward[i].sends),
                                   f"K_{i + 1} -> K_{i}, after K_{i + 1}'s backward step"))
    items = range(1, dof + 1)
    for i in progress(items, dof) if progress else items:
        fwd, bwd = scheme.forward[i - 1], scheme.backward[i - 1]
        f_recv = {s: f"in->{s.name}" for s in fwd.receives}
        f_body = _step_body(fwd, dof, f_recv, {})
        # What the backward step reads from the forward step: kept in K_i's memory.
        kept = sorted({s for q in bwd.quantities for s in q.operands
                       if s in f_body["computed"] or s in f_recv}, key=lambda s: s.name)
        b_recv = {s: f"in->{s.name}" for s in bwd.receives}
        b_body = _step_body(bwd, dof, b_recv, {s: f"mem->{s.name}" for s in kept})
        mem_structs.append(_Struct(f"opc_k{i}_mem", tuple(s.name for s in kept) or ("unused",),
                                   f"what K_{i}'s forward step keeps for its backward step"))
        tau = scheme.program.outputs[i - 1]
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
        "version": __version__, "marker": MARKER, "dof": dof, "add_cost": add_cost, "mul_cost": mul_cost,
        "command": command or f"opcount generate --dof {dof} --form recursive",
        "fwd_structs": fwd_structs, "bwd_structs": bwd_structs, "mem_structs": mem_structs, "joints": joints,
        "total": sum((j["total"] for j in joints), OpCount()),
    }
    env = _environment()
    files = {name: env.get_template(template).render(context, file=name) for template, name in RECURSIVE_TEMPLATES}
    joint_template = env.get_template("recursive_joint.c.j2")
    for joint in joints:
        name = joint_file(joint["index"])
        files[name] = joint_template.render(context, joint=joint, file=name)
    files[CMAKE_FILE] = cmake_lists(env, context, files)
    notes = ("form 'recursive': each K_i computes link i only; run forward 1..N, then backward N..1 "
             "(opc_recursive_control in chain.c does it in one process)",)
    return GeneratedCode(dof, "recursive", None, add_cost, mul_cost, MappingProxyType(files), tuple(counts), notes)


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
