"""The identification regressor of a chain, tau = Y(q, qd, qdd) pi, as a program of named quantities.

The Newton-Euler recursion of `opcount.dynamics.spatial` is linear in the inertial
parameters: the inertial wrench of link k is, per parameter, a wrench that does not depend on
any parameter (frame k, U_k = [dw_k]x + [w_k]x^2)::

    m_k            F = a_k          N = 0
    mx, my, mz_k   F = U_k e_d      N = e_d x a_k
    XX .. ZZ_k     F = 0            N = E_rc dw_k + w_k x (E_rc w_k)   (E_rc the unit inertia)

and the inward pass carries each such column wrench to the joints below, as it carries the
whole wrench (f_j = R_{j+1} f_{j+1}, n_j = R_{j+1} n_{j+1} + p_{j+1} x R_{j+1} f_{j+1}), so
Y[j, (k, p)] = z_j . n_j (revolute) or z_j . f_j (prismatic) of that column, zero for k < j.
Nothing is differentiated or expanded: the kinematics is the torque program's own outward pass,
numeric geometry is snapped (exact 0 and +-1 exploited), and every vector component is a named
`Quantity`; the products w_r w_c are the ones U_k names.

Columns, per link i (the order of the generated header's fields): ``m_i, mx_i, my_i, mz_i,
XX_i, XY_i, XZ_i, YY_i, YZ_i, ZZ_i`` (mass, first moments m c, inertia about the joint frame's
origin), then ``fv_i, fc_i, Ia_i`` for the joints that model them (Y entries qd_i, sgn_i, qdd_i).
Pinocchio's `computeJointTorqueRegressor` orders a link's ten as m, mc_x, mc_y, mc_z, Ixx, Ixy,
Iyy, Ixz, Iyz, Izz (`PINOCCHIO_ORDER` maps them).

Every non-zero entry is an output quantity ``Y_<row>_<parameter>`` (a copy when the entry is an
earlier quantity or an input), tagged with the link of its row, so joint i's controller (row i)
counts and generates like a torque.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import sympy as sp

from ..errors import InvalidInputError
from ..model.arm import check_vector
from ..model.chain import INERTIAL_NAMES, Chain
from .newton_euler import ArmSymbols
from .numeric import evaluate_program
from .program import Program, Quantity
from .spatial import _Builder, _cross, _matvec, _Snapper, outward_pass

__all__ = [
    "PINOCCHIO_ORDER",
    "require_serial",
    "RegressorDerivation",
    "derive_regressor",
    "regressor_columns",
    "regressor_matrix",
]

_AXES = "xyz"
#: Pinocchio's column of each of a link's ten parameters in INERTIAL_NAMES order
#: (theirs: m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz).
PINOCCHIO_ORDER = (0, 1, 2, 3, 4, 5, 7, 6, 8, 9)
_INERTIA_ENTRIES = {"XX": (0, 0), "XY": (0, 1), "XZ": (0, 2), "YY": (1, 1), "YZ": (1, 2), "ZZ": (2, 2)}


def require_serial(chain: Chain, what: str) -> None:
    """Refuse a tree: these derivations carry wrenches down a chain whose parents are i-1."""
    if not isinstance(chain, Chain):
        raise InvalidInputError(f"{what} needs a Chain, got {type(chain).__name__}")
    chain.check_serial(what)


def regressor_columns(chain: Chain) -> tuple[sp.Symbol, ...]:
    """The parameter symbol of every regressor column, in column order (module docstring)."""
    out = []
    for i, j in enumerate(chain.joints, start=1):
        out += [sp.Symbol(f"{n}_{i}", real=True) for n in INERTIAL_NAMES]
        out += [sp.Symbol(f"{n}_{i}", real=True) for n, v in (("fv", j.viscous), ("fc", j.coulomb),
                                                                ("Ia", j.armature)) if v]
    return tuple(out)


@dataclass(frozen=True)
class RegressorDerivation:
    """The regressor program and where its outputs sit in Y.

    Attributes
    ----------
    program : Program
        Outputs: the non-zero entries, row by row.
    columns : tuple of Symbol
        The parameter of each column (`regressor_columns`).
    entries : tuple of (int, int, Symbol)
        (row, column, output), 0-based; every other entry of Y is exactly zero.
    max_snap : float
    sign_inputs : frozenset of Symbol
        The ``sgn_i`` inputs of the Coulomb columns.
    parameters : tuple of (Symbol, float)
        Values of the symbolic geometry and gravity (with ``symbolic_geometry``).
    """

    program: Program
    columns: tuple[sp.Symbol, ...]
    entries: tuple[tuple[int, int, sp.Symbol], ...]
    max_snap: float
    sign_inputs: frozenset
    parameters: tuple[tuple[sp.Symbol, float], ...]

    @property
    def shape(self) -> tuple[int, int]:
        return self.program.dof, len(self.columns)

    @cached_property
    def rows(self) -> tuple[tuple[sp.Symbol, ...], ...]:
        """The outputs of each row (joint i's controller computes row i)."""
        out: list[list[sp.Symbol]] = [[] for _ in range(self.program.dof)]
        for r, _, sym in self.entries:
            out[r].append(sym)
        return tuple(tuple(r) for r in out)

    def select(self, columns: Sequence[sp.Symbol]) -> RegressorDerivation:
        """The regressor restricted to `columns` (in that order), its program pruned."""
        where = {c: k for k, c in enumerate(self.columns)}
        missing = [c for c in columns if c not in where]
        if missing:
            raise InvalidInputError(f"no regressor column {missing[0]}")
        new = {where[c]: k for k, c in enumerate(columns)}
        entries = tuple((r, new[c], s) for r, c, s in self.entries if c in new)
        entries = tuple(sorted(entries, key=lambda e: (e[0], e[1])))
        outs = tuple(s for _, _, s in entries)
        p = self.program
        keep = {q.symbol for q in Program(p.dof, p.variant, (), p.quantities, outs).ancestors(outs)}
        program = Program(p.dof, p.variant, p.inputs, tuple(q for q in p.quantities if q.symbol in keep), outs,
                          p.trig_inputs)
        return RegressorDerivation(program, tuple(columns), entries, self.max_snap, self.sign_inputs,
                                   self.parameters)


def _gyroscopic(w, squares, inertia) -> list[sp.Expr]:
    """w x (I w) for a constant I, each product w_r w_c replaced by its named square."""
    dummies = sp.symbols("_w0:3")
    raw = _cross(dummies, _matvec(inertia, dummies))
    out = []
    for comp in raw:
        poly = sp.Poly(comp, *dummies)
        total = sp.Integer(0)
        for powers, coeff in poly.terms():
            if coeff == 0:  # the zero polynomial's one term
                continue
            idx = [d for d in range(3) for _ in range(powers[d])]
            total += coeff * squares[min(idx), max(idx)]
        out.append(total)
    return out


def _column_wrenches(kin, k: int) -> list[tuple[str, list, list]]:
    """(parameter stem, F, N) of each of link k+1's ten parameters, frame k+1 (module docstring)."""
    w, dw, a, U, squares = kin.w[k], kin.dw[k], kin.a[k], kin.u[k], kin.squares[k]
    zero = [sp.Integer(0)] * 3
    unit = [[sp.Integer(1 if r == c else 0) for c in range(3)] for r in range(3)]
    out = [("m", list(a), zero)]
    for d, stem in enumerate(("mx", "my", "mz")):
        out.append((stem, [U[r][d] for r in range(3)], _cross(unit[d], a)))
    for stem, (r, c) in _INERTIA_ENTRIES.items():
        inertia = [[sp.Integer(1 if {x, y} == {r, c} else 0) for y in range(3)] for x in range(3)]
        idw = _matvec(inertia, dw)
        gyro = _gyroscopic(w, squares, inertia)
        out.append((stem, zero, [idw[d] + gyro[d] for d in range(3)]))
    return out


@lru_cache(maxsize=32)
def derive_regressor(chain: Chain, *, symbolic_geometry: bool = False, snap: float = 1e-9) -> RegressorDerivation:
    """The regressor program of `chain` (see the module docstring).

    Parameters
    ----------
    chain : Chain
    symbolic_geometry : bool
        Translations and gravity as symbols, as `derive_chain`.
    snap : float
        Tolerance for making a number exactly 0 or +-1.
    """
    require_serial(chain, "derive_regressor")
    if not (isinstance(snap, (int, float)) and 0 <= snap < 0.5 and math.isfinite(snap)):
        raise InvalidInputError(f"snap must be a number in [0, 0.5), got {snap!r}")
    n = chain.dof
    S = ArmSymbols(n)
    num = _Snapper(snap)
    b = _Builder()
    params: list[tuple[sp.Symbol, float]] = []

    def param(name: str, value: float, symbolic: bool) -> sp.Expr:
        if not symbolic:
            return num(value)
        sym = sp.Symbol(name, real=True)
        params.append((sym, float(value)))
        return sym

    kin = outward_pass(chain, b, num, param, S, False, symbolic_geometry)
    joints = chain.joints
    columns = regressor_columns(chain)
    column_of = {c: k for k, c in enumerate(columns)}
    entries: list[tuple[int, int, sp.Symbol]] = []

    def entry(row: int, column: sp.Symbol, expr: sp.Expr) -> None:
        """Y[row, column] = expr (0-based row), an output quantity unless exactly zero."""
        expr = sp.sympify(expr)
        if expr == 0:
            return
        i = row + 1
        out = sp.Symbol(f"Y_{i}_{column.name}", real=True)
        b.quantities.append(Quantity(out, expr, i, f"regressor, row {i}, column {column.name}"))
        entries.append((row, column_of[column], out))

    def load(k: int, f, nn) -> sp.Expr:
        """z_j . n_j (revolute) or z_j . f_j (prismatic) at joint k+1."""
        vec = nn if joints[k].kind == "R" else f
        return sum((kin.axes[k][d] * vec[d] for d in range(3)), sp.Integer(0))

    for k in range(n):
        i = k + 1
        for stem, F, N in _column_wrenches(kin, k):
            column = sp.Symbol(f"{stem}_{i}", real=True)
            f = b.vec(f"F{i}_{stem}_", F, i, f"force of unit {stem}_{i} on link {i}")
            nn = b.vec(f"N{i}_{stem}_", N, i, f"moment of unit {stem}_{i} on link {i} about origin {i}")
            entry(k, column, load(k, f, nn))
            for jk in reversed(range(k)):  # carried down to joint jk + 1, in its frame
                j = jk + 1
                what = f"of unit {stem}_{i} at joint {j}"
                rf = kin.to_parent(jk + 1, f, f"rf{j}_{stem}_{i}", f"force {what}, frame {j}")
                rn = kin.to_parent(jk + 1, nn, f"rn{j}_{stem}_{i}", f"moment of link {j + 1} {what}")
                lever = _cross(kin.origins[jk + 1], rf)
                f = rf
                nn = b.vec(f"n{j}_{stem}_{i}", [rn[d] + lever[d] for d in range(3)], j, f"moment {what}")
                entry(jk, column, load(jk, f, nn))
        j = joints[k]
        for stem, value, leaf in (("fv", j.viscous, S.qd[k]), ("fc", j.coulomb, _sgn(i)),
                                  ("Ia", j.armature, kin.qdd[k])):
            if value:
                entry(k, sp.Symbol(f"{stem}_{i}", real=True), leaf)

    entries.sort(key=lambda e: (e[0], e[1]))
    outputs = tuple(s for _, _, s in entries)
    quantities = tuple(b.quantities)
    keep = {q.symbol for q in Program(n, "correct", (), quantities, outputs).ancestors(outputs)}
    quantities = tuple(q for q in quantities if q.symbol in keep)
    revolute = [k for k in range(n) if joints[k].kind == "R"]
    trig = [S.s[k] for k in revolute] + [S.c[k] for k in revolute]
    signs = [_sgn(k + 1) for k, jt in enumerate(joints) if jt.coulomb]
    program = Program(
        dof=n,
        variant="correct",
        inputs=tuple([*S.q, *S.qd, *S.qdd, *trig, *signs, *(p for p, _ in params)]),
        quantities=quantities,
        outputs=outputs,
        trig_inputs=frozenset(trig),
    )
    return RegressorDerivation(program, columns, tuple(entries), num.worst, frozenset(signs), tuple(params))


def _sgn(i: int) -> sp.Symbol:
    return sp.Symbol(f"sgn_{i}", real=True)


def state_values(dof: int, q, qd, qdd) -> dict[sp.Symbol, float]:
    """The state inputs of a chain program: q, qd, qdd, s_i, c_i and sgn_i = sign(qd_i)."""
    S = ArmSymbols(dof)
    values: dict[sp.Symbol, float] = {}
    for k in range(dof):
        values[S.q[k]] = q[k]
        values[S.qd[k]] = qd[k]
        values[S.qdd[k]] = qdd[k]
        values[S.s[k]] = math.sin(q[k])
        values[S.c[k]] = math.cos(q[k])
        values[_sgn(k + 1)] = float(np.sign(qd[k]))
    return values


def regressor_matrix(chain: Chain, q, qd, qdd, *, derivation: RegressorDerivation | None = None) -> np.ndarray:
    """Y(q, qd, qdd) of `chain` (N x P, `regressor_columns` order), from the program's own quantities.

    `derivation` (e.g. a `RegressorDerivation.select` of base columns) replaces `derive_regressor(chain)`.
    """
    n = chain.dof
    q, qd, qdd = (np.array(check_vector(name, x, n)) for name, x in (("q", q), ("qd", qd), ("qdd", qdd)))
    d = derivation if derivation is not None else derive_regressor(chain)
    values = dict(d.parameters) | state_values(n, q, qd, qdd)
    flat = evaluate_program(d.program, values)
    Y = np.zeros(d.shape)
    for (r, c, _), v in zip(d.entries, flat):
        Y[r, c] = v
    return Y
