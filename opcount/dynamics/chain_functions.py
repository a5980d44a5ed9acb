"""The programs behind a chain's M(q) and C(q, qd) qd + G(q), specialised from its inverse dynamics.

`specialize` substitutes numbers for some inputs of a `Program` and folds what becomes a
number into its users (exact: sympy's own zero/one folding), so a specialised program
evaluates only what is left. From the inverse-dynamics program of a chain::

    bias_program         qdd = 0: tau = C(q, qd) qd + G(q) (+ the modelled friction)
    mass_matrix_program  gravity 0, qd = 0, sgn = 0, qdd = e_j, per column j: M_ij = tau_i for
                         i >= j only (the lower triangle; M is symmetric), so column j runs
                         the outward pass from link j and the inward pass down to joint j

Quantities that a substitution leaves unchanged (rotation entries, products of sines) keep
their name and are shared by all columns; changed ones get the column's suffix ``_c<j>``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import sympy as sp

from ..model.chain import Chain
from .newton_euler import ArmSymbols
from .program import Program, Quantity
from .spatial import derive_chain

__all__ = ["specialize", "bias_program", "mass_matrix_program", "mass_matrix_outputs"]


def specialize(program: Program, values: Mapping[sp.Symbol, sp.Expr], suffix: str = "",
               outputs: Mapping[sp.Symbol, str] | None = None) -> Program:
    """`program` with `values` substituted and constants folded.

    A quantity that becomes a number or a bare symbol is substituted into its users and
    dropped, unless it is an output. A quantity whose expression changed (directly or
    through an operand) is renamed with `suffix`; `outputs` renames (and selects) outputs.
    """
    subs: dict[sp.Symbol, sp.Expr] = dict(values)
    wanted = dict(outputs) if outputs is not None else {o: o.name for o in program.outputs}
    kept: list[Quantity] = []
    for qty in program.quantities:
        expr = qty.expr.xreplace(subs) if subs else qty.expr
        if qty.symbol in wanted:
            sym = sp.Symbol(wanted[qty.symbol], real=True)
        elif expr.is_Number or expr.is_Symbol:
            subs[qty.symbol] = expr
            continue
        elif expr != qty.expr:
            sym = sp.Symbol(qty.name + suffix, real=True)
        else:
            kept.append(qty)
            continue
        if sym != qty.symbol:
            subs[qty.symbol] = sym
        kept.append(Quantity(sym, expr, qty.link, qty.description))
    outs = tuple(sp.Symbol(wanted[o], real=True) for o in program.outputs if o in wanted)
    pruned = Program(program.dof, program.variant, (), tuple(kept), outs)
    keep = {q.symbol for q in pruned.ancestors(outs)}
    quantities = tuple(q for q in kept if q.symbol in keep)
    inputs = tuple(s for s in program.inputs if s not in values)
    return Program(program.dof, program.variant, inputs, quantities, outs, program.trig_inputs, program.parents)


def bias_program(program: Program) -> Program:
    """C(q, qd) qd + G(q) (+ friction where modelled): the inverse dynamics with qdd = 0."""
    S = ArmSymbols(program.dof)
    return specialize(program, {x: sp.Integer(0) for x in S.qdd})


def mass_matrix_outputs(dof: int) -> list[tuple[int, int]]:
    """The (row, column) of each mass-matrix output, 1-based, column by column, rows i >= j."""
    return [(i, j) for j in range(1, dof + 1) for i in range(j, dof + 1)]


def mass_matrix_program(chain: Chain, *, numeric_inertia: bool = False, symbolic_geometry: bool = False,
                        snap: float = 1e-9) -> Program:
    """M(q), lower triangle, outputs ``M_i_j`` (i >= j) in `mass_matrix_outputs` order."""
    still = dataclasses.replace(chain, gravity=(0.0, 0.0, 0.0))
    base = derive_chain(still, numeric_inertia=numeric_inertia, symbolic_geometry=symbolic_geometry,
                        snap=snap).program
    n = chain.dof
    S = ArmSymbols(n)
    zero = sp.Integer(0)
    rest = {x: zero for x in S.qd}
    rest.update({sp.Symbol(f"sgn_{i}", real=True): zero for i in range(1, n + 1)})
    seen: set[sp.Symbol] = set()
    quantities: list[Quantity] = []
    outputs: list[sp.Symbol] = []
    for j in range(1, n + 1):
        values = dict(rest)
        values.update({S.qdd[k]: sp.Integer(1 if k == j - 1 else 0) for k in range(n)})
        names = {base.outputs[i - 1]: f"M_{i}_{j}" for i in range(j, n + 1)}
        col = specialize(base, values, suffix=f"_c{j}", outputs=names)
        for qty in col.quantities:
            if qty.symbol not in seen:
                seen.add(qty.symbol)
                quantities.append(qty)
        outputs += col.outputs
    inputs = tuple(s for s in base.inputs if s not in rest and s not in S.qdd)
    return Program(n, base.variant, inputs, tuple(quantities), tuple(outputs), base.trig_inputs, base.parents)
