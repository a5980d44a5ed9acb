"""Customized iterative Newton-Euler of a serial chain as a program of named quantities.

In the style of SYMORO: the geometry is numeric, every number within `snap` of
0 or +-1 is made an exact sympy Integer, so products with exact zeros vanish and
+-1 factors are free when sympy builds each small expression; an axis along
x, y or z needs no rotation arithmetic beyond c_i, s_i. Inertial parameters are
symbols (per link ``m_i, mx_i, my_i, mz_i, XX_i, XY_i, XZ_i, YY_i, YZ_i, ZZ_i``:
mass, first moments and inertia about the joint-frame origin) unless
``numeric_inertia=True`` bakes the chain's values in.

Frame i is the joint frame of link i (`opcount.model.chain`): R_i = R_fixed_i J_i(q_i)
turns frame-i vectors into frame i-1, J_i the rotation about the joint axis z_i
(identity for a prismatic joint), p_i the origin of frame i in frame i-1.

Outward, i = 1..N (omega_0 = dw_0 = 0, a_0 = -g: gravity as a base acceleration)::

    w_i  = R_i^T w_{i-1} + z_i qd_i                         ('R')
    dw_i = R_i^T dw_{i-1} + z_i qdd_i + w_i x z_i qd_i        ('R')
    U_i  = [dw_i]x + [w_i]x [w_i]x
    a_i  = R_i^T (a_{i-1} + U_{i-1} p_i)  (+ 2 w_i x z_i qd_i + z_i qdd_i for 'P')

Inward, i = N..1, with h_i the first moments and I_i the inertia about the origin::

    F_i = m_i a_i + U_i h_i
    N_i = I_i dw_i + w_i x (I_i w_i) + h_i x a_i
    f_i = F_i + R_{i+1} f_{i+1}
    n_i = N_i + R_{i+1} n_{i+1} + p_{i+1} x (R_{i+1} f_{i+1})
    tau_i = z_i . n_i ('R') or z_i . f_i ('P')  + Ia_i qdd_i + fv_i qd_i + fc_i sgn_i

Every non-trivial vector component is one named `Quantity` (a bare symbol,
number or negated symbol is passed through, an exact zero never named), and
what no torque uses is pruned. Friction and armature appear only for joints of
the chain that model them; ``sgn_i`` is an input standing for sign(qd_i), listed
in `ChainDerivation.sign_inputs`.

Gravity is numeric from the chain (folded like the geometry); with
``symbolic_geometry=True`` the non-zero translation components become symbols
``px_i, py_i, pz_i`` (the placement of joint i) and the non-zero gravity
components ``g_x, g_y, g_z``; rotations stay numeric.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from ..arguments import finite_result, flag, instance
from ..errors import InvalidInputError
from ..model.arm import check_vector
from ..model.chain import INERTIAL_NAMES, Chain
from .newton_euler import ArmSymbols
from .numeric import evaluate_program
from .program import Program, Quantity

__all__ = [
    "ChainDerivation",
    "derive_chain",
    "derive_chain_program",
    "check_snap",
    "chain_inverse_dynamics",
    "inertial_symbols",
]

_AXES = "xyz"


def inertial_symbols(i: int) -> tuple[sp.Symbol, ...]:
    """The 10 inertial parameter symbols of link `i` (1-based), in `INERTIAL_NAMES` order."""
    return tuple(sp.Symbol(f"{n}_{i}", real=True) for n in INERTIAL_NAMES)


@dataclass(frozen=True)
class ChainDerivation:
    """A derived program plus what it takes to evaluate it for its chain.

    Attributes
    ----------
    program : Program
    max_snap : float
        Largest deviation of a geometric/numeric value snapped to 0 or +-1.
    sign_inputs : frozenset of Symbol
        The ``sgn_i`` inputs (sign of qd_i) of joints with Coulomb friction.
    parameters : tuple of (Symbol, float)
        The chain's value of every symbolic parameter input (inertia, friction, geometry, gravity).
    """

    program: Program
    max_snap: float
    sign_inputs: frozenset
    parameters: tuple[tuple[sp.Symbol, float], ...]


class _Snapper:
    """Numbers as sympy: exact 0/+-1 within `tol`, Float otherwise; remembers the worst snap."""

    def __init__(self, tol: float) -> None:
        self.tol = tol
        self.worst = 0.0

    def __call__(self, x: float) -> sp.Expr:
        x = float(x)
        r = round(x)
        if r in (-1, 0, 1) and abs(x - r) <= self.tol:
            self.worst = max(self.worst, abs(x - r))
            return sp.Integer(r)
        return sp.Float(x)

    def vec(self, v) -> list[sp.Expr]:
        return [self(x) for x in v]

    def mat(self, m) -> list[list[sp.Expr]]:
        return [[self(x) for x in row] for row in m]


class _Builder:
    """Accumulates quantities; bare symbols, numbers and negated symbols pass through unnamed."""

    def __init__(self) -> None:
        self.quantities: list[Quantity] = []

    def add(self, name: str, expr: sp.Expr, link: int, description: str) -> sp.Expr:
        if expr.is_Symbol or expr.is_Number or (expr.is_Mul and len(expr.args) == 2
                                                  and expr.args[0] == -1 and expr.args[1].is_Symbol):
            return expr
        sym = sp.Symbol(name, real=True)
        self.quantities.append(Quantity(sym, expr, link, description))
        return sym

    def vec(self, stem: str, exprs: Sequence[sp.Expr], link: int, what: str) -> list[sp.Expr]:
        return [self.add(f"{stem}{_AXES[k]}", e, link, f"{what}, {_AXES[k]}") for k, e in enumerate(exprs)]


def _cross(a, b) -> list[sp.Expr]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _matvec(m, v) -> list[sp.Expr]:
    return [sum((m[r][k] * v[k] for k in range(3)), sp.Integer(0)) for r in range(3)]


def _transpose(m):
    return [[m[k][r] for k in range(3)] for r in range(3)]


class _JointRotation:
    """J(q) for one joint, applied to vectors with as little arithmetic as its axis allows."""

    def __init__(self, b: _Builder, kind: str, axis: list[sp.Expr], s, c, i: int) -> None:
        self.identity = kind == "P"
        self.aligned = None
        if self.identity:
            return
        nonzero = [k for k in range(3) if axis[k] != 0]
        if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1:
            k = nonzero[0]
            self.aligned = (k, int(axis[k]))
            self.s, self.c = s, c
            return
        # Rodrigues: J = c E + s [k]x + (1 - c) k k^T, entries named once.
        vers = b.add(f"vers_{i}", 1 - c, i, f"1 - cos q{i}")
        kx = [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
        self.m = [
            [b.add(f"J{i}_{_AXES[r]}{_AXES[col]}",
                   (c if r == col else 0) + s * kx[r][col] + vers * axis[r] * axis[col], i,
                   f"rotation of joint {i}, entry {_AXES[r]}{_AXES[col]}") for col in range(3)]
            for r in range(3)
        ]

    def apply(self, v, transpose: bool) -> list[sp.Expr]:
        if self.identity:
            return list(v)
        if self.aligned is None:
            return _matvec(_transpose(self.m) if transpose else self.m, v)
        k, sign = self.aligned
        i, j = (k + 1) % 3, (k + 2) % 3
        s = self.s * sign * (-1 if transpose else 1)
        out = [None] * 3
        out[i] = self.c * v[i] - s * v[j]
        out[j] = s * v[i] + self.c * v[j]
        out[k] = v[k]
        return out


def derive_chain(
    chain: Chain,
    *,
    control_law: bool = False,
    numeric_inertia: bool = False,
    symbolic_geometry: bool = False,
    snap: float = 1e-9,
) -> ChainDerivation:
    """Newton-Euler program of `chain` plus its parameter values (see the module docstring).

    Parameters
    ----------
    chain : Chain
    control_law : bool
        Replace each qdd_i by the commanded acceleration of Eq. 4,
        u_i = qdd_des_i + kv_i (qd_des_i - qd_i) + kp_i (q_des_i - q_i).
    numeric_inertia : bool
        Bake the chain's inertial, friction and armature values in (snapped).
    symbolic_geometry : bool
        Translations and gravity as symbols (rotations stay numeric).
    snap : float
        Tolerance for making a number exactly 0 or +-1.

    Returns
    -------
    ChainDerivation
    """
    if not isinstance(chain, Chain):
        raise InvalidInputError(f"derive_chain needs a Chain, got {type(chain).__name__}")
    # checked before the cache sees them: control_law="no" would be a true, and a new entry
    return _derived_chain(chain, flag("control_law", control_law), flag("numeric_inertia", numeric_inertia),
                          flag("symbolic_geometry", symbolic_geometry), check_snap(snap))


def check_snap(snap: float) -> float:
    """The snapping tolerance as a float in [0, 0.5), else `InvalidInputError`."""
    if isinstance(snap, bool) or not (isinstance(snap, (int, float)) and 0 <= snap < 0.5 and math.isfinite(snap)):
        raise InvalidInputError(f"snap must be a number in [0, 0.5), got {snap!r}")
    return float(snap)


@lru_cache(maxsize=64)
def _derived_chain(chain: Chain, control_law: bool, numeric_inertia: bool, symbolic_geometry: bool,
                   snap: float) -> ChainDerivation:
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

    joints = chain.joints
    kinds = [j.kind for j in joints]
    q, qd = S.q, S.qd
    if control_law:
        qdd = [
            b.add(f"u_{i}", S.qdd_des[k] + S.kv[k] * (S.qd_des[k] - qd[k]) + S.kp[k] * (S.q_des[k] - q[k]), i,
                  f"commanded acceleration of joint {i} (Eq. 4)")
            for k, i in enumerate(range(1, n + 1))
        ]
    else:
        qdd = list(S.qdd)

    # Geometry, per joint: fixed rotation, axis, origin p_i (symbolic in q_i for 'P').
    r_fixed, axes, origins, rotations = [], [], [], []
    for k, j in enumerate(joints):
        i = k + 1
        r_fixed.append(num.mat(j.rotation))
        axes.append(num.vec(j.axis))
        p = [param(f"p{_AXES[d]}_{i}", x, True) if symbolic_geometry and num(x) != 0 else num(x)
             for d, x in enumerate(j.translation)]
        if j.kind == "P":
            # The joint slides frame i along R_fixed z_i by q_i.
            slide = _matvec(r_fixed[k], axes[k])
            p = b.vec(f"p{i}", [p[d] + slide[d] * q[k] for d in range(3)], i,
                      f"origin of frame {i} in frame {chain.parents[k]}")
        origins.append(p)
        rotations.append(_JointRotation(b, j.kind, axes[k], S.s[k], S.c[k], i))

    def to_child(k: int, v) -> list[sp.Expr]:
        """R_i^T v: a vector of the parent's frame in frame i (k = i - 1)."""
        return rotations[k].apply(_matvec(_transpose(r_fixed[k]), v), transpose=True)

    def to_parent(k: int, v, stem: str, what: str) -> list[sp.Expr]:
        """R_i v: a frame i vector in its parent's frame, J applied first (named), then the numeric
        R_fixed; the quantities belong to the parent's link (k = i - 1)."""
        link = chain.parents[k]
        inner = b.vec(f"{stem}J", rotations[k].apply(v, transpose=False), link, f"{what}, joint-rotated")
        return b.vec(stem, _matvec(r_fixed[k], inner), link, what)

    g = []
    for d, x in enumerate(chain.gravity):
        g.append(param(f"g_{_AXES[d]}", x, True) if symbolic_geometry and num(x) != 0 else num(x))

    # ---- outward (parents before children: a joint's parent is the base or an earlier joint)
    zero = [sp.Integer(0)] * 3
    base_state = (zero, zero, [-x for x in g], None)
    W, DW, A, U = [], [], [], []
    for k, j in enumerate(joints):
        i = k + 1
        parent = chain.parents[k]
        w_prev, dw_prev, a_prev, U_prev = base_state if parent == 0 else (
            W[parent - 1], DW[parent - 1], A[parent - 1], U[parent - 1])
        zq = [x * qd[k] for x in axes[k]]
        w_in = to_child(k, w_prev)
        dw_in = to_child(k, dw_prev)
        if j.kind == "R":
            w = b.vec(f"w{i}", [w_in[d] + zq[d] for d in range(3)], i, f"angular velocity of link {i}")
            wz = _cross(w, zq)
            dw = b.vec(f"dw{i}", [dw_in[d] + axes[k][d] * qdd[k] + wz[d] for d in range(3)], i,
                       f"angular acceleration of link {i}")
        else:
            w = b.vec(f"w{i}", w_in, i, f"angular velocity of link {i}")
            dw = b.vec(f"dw{i}", dw_in, i, f"angular acceleration of link {i}")
        if U_prev is None:
            t = a_prev
        else:
            up = _matvec(U_prev, origins[k])
            t = b.vec(f"t{i}", [a_prev[d] + up[d] for d in range(3)], i,
                      f"acceleration of origin {i}, frame {parent}")
        a = to_child(k, t)
        if j.kind == "P":
            cor = _cross(w, zq)
            a = [a[d] + 2 * cor[d] + axes[k][d] * qdd[k] for d in range(3)]
        a = b.vec(f"a{i}", a, i, f"linear acceleration of origin {i}")
        W.append(w)
        DW.append(dw)
        A.append(a)
        U.append(_u_matrix(b, i, w, dw))

    # ---- inward (children before parents): f_i, n_i sum what every child transmits
    taus = []
    force: dict[int, tuple[list, list]] = {}  # joint (1-based) -> its f_i, n_i
    for k in reversed(range(n)):
        i = k + 1
        j = joints[k]
        values = j.inertial_parameters()
        m, hx, hy, hz, XX, XY, XZ, YY, YZ, ZZ = (
            param(sym.name, v, not numeric_inertia) for sym, v in zip(inertial_symbols(i), values)
        )
        h = [hx, hy, hz]
        inertia = [[XX, XY, XZ], [XY, YY, YZ], [XZ, YZ, ZZ]]
        uh = _matvec(U[k], h)
        F = b.vec(f"F{i}", [m * A[k][d] + uh[d] for d in range(3)], i, f"inertial force of link {i}")
        Iw = b.vec(f"Iw{i}", _matvec(inertia, W[k]), i, f"angular momentum of link {i} about origin {i}")
        gyro = _cross(W[k], Iw)
        Idw = _matvec(inertia, DW[k])
        ha = _cross(h, A[k])
        N = b.vec(f"N{i}", [Idw[d] + gyro[d] + ha[d] for d in range(3)], i, f"inertial moment of link {i}")
        children = chain.children(i)
        if not children:
            f, nn = F, N
        else:
            f, nn = list(F), list(N)
            for c in children:
                # A serial chain's names (rf2, rn2: what link 3 transmits to link 2) stay as they were.
                tag = f"{i}" if len(children) == 1 else f"{i}c{c}"
                f_c, n_c = force.pop(c)
                rf = to_parent(c - 1, f_c, f"rf{tag}", f"force of link {c} on link {i}, frame {i}")
                rn = to_parent(c - 1, n_c, f"rn{tag}", f"moment of link {c} on link {i}, frame {i}")
                lever = _cross(origins[c - 1], rf)
                f = [f[d] + rf[d] for d in range(3)]
                nn = [nn[d] + rn[d] + lever[d] for d in range(3)]
            f = b.vec(f"f{i}", f, i, f"force at joint {i}")
            nn = b.vec(f"n{i}", nn, i, f"moment at joint {i}")
        load = nn if j.kind == "R" else f
        tau = sum((axes[k][d] * load[d] for d in range(3)), sp.Integer(0))
        if j.armature:
            tau += param(f"Ia_{i}", j.armature, not numeric_inertia) * qdd[k]
        if j.viscous:
            tau += param(f"fv_{i}", j.viscous, not numeric_inertia) * qd[k]
        if j.coulomb:
            tau += param(f"fc_{i}", j.coulomb, not numeric_inertia) * _sgn(i)
        taus.append(_output(b, i, tau))
        force[i] = (f, nn)
    taus.reverse()

    quantities = tuple(b.quantities)
    keep = {qty.symbol for qty in Program(n, "correct", (), quantities, tuple(taus)).ancestors(taus)}
    quantities = tuple(qty for qty in quantities if qty.symbol in keep)
    revolute = [k for k in range(n) if kinds[k] == "R"]
    trig = [S.s[k] for k in revolute] + [S.c[k] for k in revolute]
    signs = [_sgn(k + 1) for k, jt in enumerate(joints) if jt.coulomb]
    state = [*q, *qd]
    state += [*S.q_des, *S.qd_des, *S.qdd_des, *S.kp, *S.kv] if control_law else list(S.qdd)
    program = Program(
        dof=n,
        variant="correct",
        inputs=tuple(state + trig + signs + [p for p, _ in params]),
        quantities=quantities,
        outputs=tuple(taus),
        trig_inputs=frozenset(trig),
        parents=chain.parents,
    )
    return ChainDerivation(program, num.worst, frozenset(signs), tuple(params))


def _sgn(i: int) -> sp.Symbol:
    return sp.Symbol(f"sgn_{i}", real=True)


def _output(b: _Builder, i: int, tau: sp.Expr) -> sp.Symbol:
    sym = b.add(f"tau_{i}", tau, i, f"torque of joint {i}")
    if sym.is_Symbol and any(qty.symbol == sym for qty in reversed(b.quantities)):
        return sym  # tau_i itself, or a moment component that is already a quantity
    # A bare input, a negated symbol or a number: an output is always a quantity of its own.
    out = sp.Symbol(f"tau_{i}", real=True)
    b.quantities.append(Quantity(out, sp.sympify(tau), i, f"torque of joint {i}"))
    return out


def _u_matrix(b: _Builder, i: int, w, dw) -> list[list[sp.Expr]]:
    """U = [dw]x + [w]x[w]x, each entry named on first use (pruning drops the unused)."""
    sq = {}
    for r in range(3):
        for c in range(r, 3):
            sq[r, c] = b.add(f"w{i}{_AXES[r]}{_AXES[c]}", w[r] * w[c], i,
                             f"product w{i}{_AXES[r]} * w{i}{_AXES[c]} (for U{i})")
    U = [[None] * 3 for _ in range(3)]
    for r in range(3):
        o1, o2 = (r + 1) % 3, (r + 2) % 3
        U[r][r] = b.add(f"U{i}{_AXES[r]}{_AXES[r]}", -(sq[o1, o1] + sq[o2, o2]), i,
                        f"U{i} = [dw]x + [w]x[w]x of link {i}, diagonal")
    skew = [[0, -dw[2], dw[1]], [dw[2], 0, -dw[0]], [-dw[1], dw[0], 0]]
    for r in range(3):
        for c in range(3):
            if r != c:
                U[r][c] = b.add(f"U{i}{_AXES[r]}{_AXES[c]}", sq[min(r, c), max(r, c)] + skew[r][c], i,
                                f"U{i} = [dw]x + [w]x[w]x of link {i}, entry {_AXES[r]}{_AXES[c]}")
    return U


def derive_chain_program(
    chain: Chain,
    *,
    control_law: bool = False,
    numeric_inertia: bool = False,
    symbolic_geometry: bool = False,
    snap: float = 1e-9,
) -> Program:
    """The `Program` of `derive_chain` (same arguments)."""
    return derive_chain(chain, control_law=control_law, numeric_inertia=numeric_inertia,
                        symbolic_geometry=symbolic_geometry, snap=snap).program


def chain_inverse_dynamics(chain: Chain, q, qd, qdd, *, numeric_inertia: bool = False) -> np.ndarray:
    """Joint torques of `chain` evaluated from its derived program's own quantities.

    Coulomb friction uses sign(qd_i) (0 at rest).
    """

    n = instance("chain", chain, Chain).dof
    q, qd, qdd = (np.array(check_vector(name, x, n)) for name, x in (("q", q), ("qd", qd), ("qdd", qdd)))
    d = derive_chain(chain, numeric_inertia=numeric_inertia)
    S = ArmSymbols(n)
    values = dict(d.parameters)
    for k in range(n):
        values[S.q[k]] = q[k]
        values[S.qd[k]] = qd[k]
        values[S.qdd[k]] = qdd[k]
        values[S.s[k]] = math.sin(q[k])
        values[S.c[k]] = math.cos(q[k])
        values[_sgn(k + 1)] = float(np.sign(qd[k]))
    return finite_result("the torques", evaluate_program(d.program, values),
                         "the chain's inertial parameters, qd or qdd")
