"""Batched evaluation: the central functions over many states, several states per vector.

``batch.c`` (template ``batch.c.j2``) gives each of ``opc_inverse_dynamics`` and
``opc_central_control`` a batch form::

    void opc_inverse_dynamics_batch(const opc_arm_params *p, int n, const double *q,
                                    const double *qd, const double *qdd, double *tau);
    void opc_central_control_batch(const opc_arm_params *p, const opc_gains *k, int n,
                                   const opc_inputs *in, double *tau);

Layout: state-major (an array of structures), each state exactly the single call's arguments,
one state after another: ``q[s*OPC_DOF + j]`` is joint j+1 of state s (a C-contiguous numpy
array of shape (n, OPC_DOF)), ``in[s]`` one ``opc_inputs``, ``tau[s*OPC_DOF + j]`` the result.
Chosen because it is what a caller of the single function already holds (a loop of single calls
becomes one call, with no reshuffling by the caller); the structure-of-arrays form the vector
lanes need is made inside, 4 states at a time, by a transposition of 3 N (inverse dynamics) or
5 N (control) doubles per state, which is small next to the function's hundreds of operations.

The kernel evaluates `WIDTH` states at once: the same statements, in the same order, as the
single function, each state in one lane of a GCC vector of 4 doubles (``opc_vd``, compiled for
AVX2); a quantity that depends on the state is an ``opc_vd``, one that depends on the parameters
alone stays a ``double`` (the same for every lane). Its operation count per state is the single
function's: one vector operation is one operation on each of 4 states. The sines and cosines of
the 4 states go to the trig batch in one call (``opc_sincos_n(4 * angles, ...)``). Coulomb
friction's sign(qd) is a comparison and a bit mask per lane, no arithmetic. The path is picked
when the library is loaded (GCC on x86-64 and a processor with AVX2); elsewhere, or with
``OPC_BATCH_SCALAR`` defined, the batch functions loop over the single ones.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .trig import trig_lines

__all__ = ["WIDTH", "VECTOR", "batch_kernel"]

#: States per kernel call: one per lane of a 256-bit AVX2 vector of doubles.
WIDTH = 4
#: The C vector type of a state-dependent quantity (typedef in batch.c.j2).
VECTOR = "opc_vd"


def batch_kernel(emitter, body: dict, outputs: Sequence[sp.Symbol]) -> dict:
    """What ``batch.c.j2`` prints for one kernel: the statements of `body` (an `_Emitter.body` of
    `outputs`) with a vector or double type each, the vector trig and sign lines, the results.

    Returns
    -------
    dict
        ``trig``, ``lines`` (each ``{"type", "name", "value"}``), ``rets`` (C expressions of
        type ``opc_vd``, one per output), ``unused`` (arguments never read).
    """
    # The state arguments (q, qd, qdd or in) vary across lanes; p and the gains k do not.
    varying = set().union(*(syms for name, syms in emitter._args.items() if name not in ("p", "k")))
    lines = []
    state = emitter._state
    for sym, k in emitter._signs:
        if sym in body["leaves"]:
            lines.append({"type": VECTOR, "name": sym.name, "value": f"opc_sign({state}qd[{k}])"})
    for qty in body["quantities"]:
        line = emitter.line(qty)
        vector = any(sym in varying for sym in qty.operands)
        if vector:
            varying.add(qty.symbol)
        lines.append({"type": VECTOR if vector else "double", "name": line["name"], "value": line["value"]})
    rets = []
    for out in outputs:
        ret = _return_value(emitter, out)
        shared = out not in varying and not (sp.sympify(out).free_symbols & varying)
        # A result the same in every lane is spread by an initializer (no arithmetic).
        rets.append(f"(opc_vd){{{', '.join([ret] * WIDTH)}}}" if shared else ret)
    used = [(sym, fn, k) for sym, fn, k in emitter._trig if sym in body["leaves"]]
    used.sort(key=lambda t: t[2])
    sines = [(sym.name, f"{state}q[{k}]") for sym, fn, k in used if fn == "sin"]
    cosines = [(sym.name, f"{state}q[{k}]") for sym, fn, k in used if fn == "cos"]
    return {"trig": trig_lines(sines, cosines, VECTOR, WIDTH), "lines": lines, "rets": rets,
            "unused": body["unused"]}


def _return_value(emitter, out: sp.Symbol) -> str:
    if out in emitter.program.by_symbol:
        return out.name
    return emitter.printer.doprint(out)
