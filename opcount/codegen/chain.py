"""Generated C for a serial chain (URDF / DH): the planar arm's layout, templates and printer.

`generate_chain` writes the same files as `opcount.codegen.perjoint.generate` (joint_<i>.c
with the Eq. 4 law, central.c, messages, header, Makefile, CMakeLists.txt, README) from the
chain's spatial Newton-Euler program (`opcount.dynamics.spatial.derive_chain`), plus in
central.c::

    void opc_mass_matrix(const opc_arm_params *p, const double q[OPC_DOF], double M[OPC_DOF * OPC_DOF]);
    void opc_bias(const opc_arm_params *p, const double q[OPC_DOF], const double qd[OPC_DOF],
                  double h[OPC_DOF]);

M is row-major and symmetric (the lower triangle is computed, `mass_matrix_program`); h is
C(q, qd) qd + G(q) plus the modelled friction (`bias_program`), so
tau = M qdd + h = opc_inverse_dynamics. opc_arm_params holds what is symbolic: per link
``m, mx, my, mz`` (mass, first moments) and ``XX .. ZZ`` (inertia about the joint frame's
origin), ``fv, fc, Ia`` where any joint models them, ``g[3]`` and ``px, py, pz`` with
symbolic geometry. ``bake_params`` (numeric_inertia) folds the chain's values in and
exploits their zeros. Each header states `dag_count` of what the function evaluates.

``form="recursive"`` writes the planar recursive layout instead (the same function and templates,
`opcount.codegen.recursive.generate_recursive`): opc_k<i>_forward / opc_k<i>_backward per joint,
the spatial quantities that cross each joint as message structs, opc_recursive_control in chain.c.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ..analysis.analyze import check_cost_weights
from ..arguments import optional_callable, text
from ..counting.ops import OpCount, dag_count
from ..dynamics.chain_functions import bias_program, mass_matrix_outputs, mass_matrix_program
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError, shown
from ..model.chain import Chain
from ..version import __version__
from .modelnotes import chain_header_lines
from .perjoint import (
    MARKER,
    FunctionCount,
    GeneratedCode,
    _Emitter,
    _messages,
    _return_value,
    joint_file,
    render_files,
)
from .printer import chain_parameter_names, parameter_fields
from .recursive import generate_recursive

__all__ = ["CHAIN_FORMS", "generate_chain", "parameter_fields"]

CHAIN_FORMS = ("cse", "recursive")

def generate_chain(
    chain: Chain,
    form: str = "cse",
    *,
    numeric_inertia: bool = False,
    symbolic_geometry: bool = False,
    snap: float = 1e-9,
    add_cost: float | int = 1,
    mul_cost: float | int = 4,
    command: str | None = None,
    source: str | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> GeneratedCode:
    """Generate the C controllers, inverse dynamics, M(q) and bias of `chain`.

    Parameters
    ----------
    chain : Chain
    form : {"cse", "recursive"}
        ``cse``: each quantity once (the correct Newton-Euler program), the files above.
        ``recursive``: the program split along the chain, a forward and a backward step per joint
        (`opcount.codegen.recursive.generate_recursive`: joint_<i>.c, chain.c, opcount_arm.h, ...).
    numeric_inertia : bool
        Bake the chain's inertial, friction and armature values in (``--bake-params``).
    symbolic_geometry, snap
        As `derive_chain`.
    add_cost, mul_cost : number
        Weights of the cost stated in the header comments.
    command : str, optional
        The command line recorded in the headers.
    source : str, optional
        How `opcount analyze` names the model (``--urdf ur5.urdf --tip tool0``), for the headers.
    progress : callable, optional
        ``progress(iterable, total)`` wraps the loop over joints.
    """
    if not isinstance(chain, Chain):
        raise InvalidInputError(f"generate_chain needs a Chain, got {type(chain).__name__}")
    if not isinstance(form, str) or form not in CHAIN_FORMS:
        raise InvalidInputError(f"form {shown(form)} is not generated for chains; choose from {', '.join(CHAIN_FORMS)}")
    text("command", command, optional=True)
    text("source", source, optional=True)
    optional_callable("progress", progress)
    if form == "recursive":
        return generate_recursive(chain, add_cost, mul_cost, command, progress, numeric_inertia=numeric_inertia,
                                  symbolic_geometry=symbolic_geometry, snap=snap, source=source)
    add_cost, mul_cost = check_cost_weights(add_cost, mul_cost)
    n = chain.dof
    opts = dict(numeric_inertia=numeric_inertia, symbolic_geometry=symbolic_geometry, snap=snap)
    ctl = derive_chain(chain, control_law=True, **opts)
    inv = derive_chain(chain, control_law=False, **opts)
    mm = mass_matrix_program(chain, **opts)
    bias = bias_program(inv.program)
    symbols = {s for s, _ in (*ctl.parameters, *inv.parameters)}
    names = chain_parameter_names(symbols)
    cost = lambda ops: ops.cost(add_cost, mul_cost)  # noqa: E731
    refs = _symbolic_counts(chain, symbolic_geometry, snap) if numeric_inertia else None

    emit = _Emitter(ctl.program, "struct", parameters=names)
    joints, counts = [], []
    taus = enumerate(ctl.program.outputs, start=1)
    for i, tau in progress(taus, n) if progress else taus:
        body = emit.body([tau])
        ref = FunctionCount(joint_file(i), f"opc_joint_{i}_control", str(i), body["ops"], body["control"],
                            body["ntrig"], cost(body["ops"]), None if refs is None else refs[str(i)])
        counts.append(ref)
        joints.append({"index": i, "body": body, "count": ref, "ret": _return_value(emit, tau),
                       "ref": ref if refs is None else _ref(refs[str(i)]),
                       "ref_cost": cost(refs[str(i)]) if refs else ref.cost})

    def function(emitter: _Emitter, roots, fn: str, label: str) -> tuple[dict, FunctionCount]:
        body = emitter.body(roots)
        fc = FunctionCount("central.c", fn, label, body["ops"], body["control"], body["ntrig"], cost(body["ops"]),
                           None if refs is None else refs[label])
        return body, fc

    c_emit = _Emitter(ctl.program, "struct", parameters=names)
    c_body, c_count = function(c_emit, ctl.program.outputs, "opc_central_control", "central")
    i_emit = _Emitter(inv.program, "arrays", parameters=names)
    i_body, i_count = function(i_emit, inv.program.outputs, "opc_inverse_dynamics", "inverse_dynamics")
    m_emit = _Emitter(mm, "arrays", parameters=names, args=("p", "q"))
    m_body, m_count = function(m_emit, mm.outputs, "opc_mass_matrix", "mass_matrix")
    b_emit = _Emitter(bias, "arrays", parameters=names, args=("p", "q", "qd"))
    b_body, b_count = function(b_emit, bias.outputs, "opc_bias", "bias")
    m_assigns = []
    for (i, j), out in zip(mass_matrix_outputs(n), mm.outputs):
        ret = _return_value(m_emit, out)
        m_assigns.append((f"M[{(i - 1) * n + j - 1}]", ret))
        if i != j:
            m_assigns.append((f"M[{(j - 1) * n + i - 1}]", ret))
    central = {
        "control": {"body": c_body, "rets": [_return_value(c_emit, t) for t in ctl.program.outputs],
                    "count": c_count},
        "inverse": {"body": i_body, "rets": [_return_value(i_emit, t) for t in inv.program.outputs],
                    "count": i_count},
        "extra": [
            {"doc": "M(q), row-major (M[i*OPC_DOF + j]), symmetric; tau = M qdd + h (opc_bias).",
             "signature": "void opc_mass_matrix(const opc_arm_params *p, const double q[OPC_DOF], "
                          "double M[OPC_DOF * OPC_DOF])",
             "body": m_body, "assigns": m_assigns, "count": m_count},
            {"doc": "h = C(q, qd) qd + G(q) + friction where modelled: the inverse dynamics at qdd = 0.",
             "signature": "void opc_bias(const opc_arm_params *p, const double q[OPC_DOF], "
                          "const double qd[OPC_DOF], double h[OPC_DOF])",
             "body": b_body, "assigns": [(f"h[{k}]", _return_value(b_emit, t)) for k, t in enumerate(bias.outputs)],
             "count": b_count},
        ],
    }
    counts += [c_count, i_count, m_count, b_count]
    kinds = "".join(j.kind for j in chain.joints)
    title = f"the {n}-joint chain {chain.name} ({kinds})"
    notes = [f"model: {note}" for note in chain.notes]
    if numeric_inertia:
        notes.append("inertial parameters are baked in (numeric_inertia): opc_arm_params holds only what is left")
    source = source or f"<chain {chain.name}>"
    context = {
        "version": __version__,
        "marker": MARKER,
        "dof": n,
        "form": form,
        "baked": numeric_inertia,
        "baked_text": "the model file's inertial values",
        "command": command or f"generate_chain({chain.name!r}, numeric_inertia={numeric_inertia})",
        "add_cost": add_cost,
        "mul_cost": mul_cost,
        "joints": joints,
        "central": central,
        "messages": _messages(n),
        "notes": notes,
        "form_note": None,
        "counts": counts,
        "title": title,
        "analyze_args": source,
        "param_fields": parameter_fields(symbols),
        "model_lines": chain_header_lines(chain, parameter_fields(symbols)),
        "friction_terms": any(j.viscous or j.coulomb for j in chain.joints),
        "frame_note": "q_i about (along) joint i's axis in its joint frame, as in the model file; "
                      "gravity as the file's base frame",
    }
    return GeneratedCode(n, form, None, add_cost, mul_cost, render_files(context, joints), tuple(counts),
                         tuple(notes), baked=numeric_inertia)


class _ref:
    """What joint.c.j2 reads of a reference count (``ref.ops``)."""

    def __init__(self, ops: OpCount) -> None:
        self.ops = ops


def _symbolic_counts(chain: Chain, symbolic_geometry: bool, snap: float) -> dict[str, OpCount]:
    """The counts with symbolic inertia: what a baked file is compared against."""
    opts = dict(symbolic_geometry=symbolic_geometry, snap=snap)
    ctl = derive_chain(chain, control_law=True, **opts).program
    inv = derive_chain(chain, **opts).program
    out = {str(i): dag_count(ctl.ancestors([t])) for i, t in enumerate(ctl.outputs, start=1)}
    out["central"] = dag_count(ctl.quantities)
    out["inverse_dynamics"] = dag_count(inv.quantities)
    out["mass_matrix"] = dag_count(mass_matrix_program(chain, **opts).quantities)
    out["bias"] = dag_count(bias_program(inv).quantities)
    return out
