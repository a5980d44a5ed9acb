"""Forward dynamics of a chain by the articulated-body algorithm, as a program of named quantities.

qdd = FD(q, qd, tau) in Featherstone's three passes, written with 3-vector blocks in each joint
frame i (spatial motion (w; v) and force (n; f) at origin i; the parameters m, h, I about the
origin of `opcount.dynamics.spatial`). A spatial inertia is the symmetric 6x6 [[A, B], [B^T, C]]
(n = A w + B v, f = B^T w + C v); a rigid body's is A = I, B = [h]x, C = m E::

    pass 1, i = 1..N:  w_i, v_i (velocity of origin i), c_i = (w_i; v_i) x (S_i qd_i),
                       p_i = (w_i; v_i) x* (I_i (w_i; v_i))
    pass 2, i = N..1:  U_i = I^A_i S_i,  D_i = S_i^T U_i (+ Ia_i),  u_i = tau_i - S_i^T p^A_i (- friction)
                       I^a = I^A_i - U_i U_i^T / D_i,  p^a = p^A_i + I^a c_i + U_i u_i / D_i
                       I^A_{i-1} += X_i^T I^a X_i,  p^A_{i-1} += X_i^T p^a
    pass 3, i = 1..N:  a'_i = X_i a_{i-1} + c_i  (a_0 = -gravity),  qdd_i = (u_i - U_i^T a'_i) / D_i,
                       a_i = a'_i + S_i qdd_i

X_i^T I X_i is a rotation of the three blocks by R_i (joint rotation named first) and the
translation A' = A - B P + P B^T - P C P, B' = B + P C (P = [p_i]x). One division per joint
(1 / D_i, named), counted as a division. Outputs ``qdd_<i>``; inputs q, qd, ``tau<i>`` and the
parameters; numeric geometry snapped and exploited.
"""

from __future__ import annotations

import math
from functools import lru_cache

import sympy as sp

from ..errors import InvalidInputError
from ..model.chain import Chain
from .newton_euler import ArmSymbols
from .program import Program, Quantity
from .regressor import require_serial
from .spatial import _Builder, _cross, _matvec, _Snapper, inertial_symbols, outward_pass

__all__ = ["aba_program", "torque_inputs"]

_AXES = "xyz"


def torque_inputs(dof: int) -> tuple[sp.Symbol, ...]:
    """The applied joint torques ``tau1 .. tauN``, inputs of the forward dynamics."""
    return tuple(sp.Symbol(f"tau{i}", real=True) for i in range(1, dof + 1))


def _skew(p):
    zero = sp.Integer(0)
    return [[zero, -p[2], p[1]], [p[2], zero, -p[0]], [-p[1], p[0], zero]]


def _mm(a, b):
    return [[sum((a[r][k] * b[k][c] for k in range(3)), sp.Integer(0)) for c in range(3)] for r in range(3)]


def _tr(a):
    return [[a[c][r] for c in range(3)] for r in range(3)]


@lru_cache(maxsize=32)
def aba_program(chain: Chain, *, numeric_inertia: bool = False, symbolic_geometry: bool = False,
                snap: float = 1e-9) -> Program:
    """qdd of `chain` by the ABA (module docstring); arguments as `derive_chain`."""
    require_serial(chain, "aba_program")
    if not (isinstance(snap, (int, float)) and 0 <= snap < 0.5 and math.isfinite(snap)):
        raise InvalidInputError(f"snap must be a number in [0, 0.5), got {snap!r}")
    n = chain.dof
    S = ArmSymbols(n)
    tau = torque_inputs(n)
    num = _Snapper(snap)
    b = _Builder()
    params: list[sp.Symbol] = []

    def param(name: str, value: float, symbolic: bool) -> sp.Expr:
        if not symbolic:
            return num(value)
        sym = sp.Symbol(name, real=True)
        params.append(sym)
        return sym

    kin = outward_pass(chain, b, num, param, S, False, symbolic_geometry)
    axes, origins, joints = kin.axes, kin.origins, chain.joints
    zero = [sp.Integer(0)] * 3
    # With symbolic geometry outward_pass made the gravity symbols (a name is the symbol).
    g = [sp.Symbol(f"g_{_AXES[d]}", real=True) if symbolic_geometry and num(x) != 0 else num(x)
         for d, x in enumerate(chain.gravity)]

    def sym_matrix(stem, M, link, what):
        out = [[None] * 3 for _ in range(3)]
        for r in range(3):
            for c in range(r, 3):
                out[r][c] = out[c][r] = b.add(f"{stem}{_AXES[r]}{_AXES[c]}", sp.sympify(M[r][c]), link, what)
        return out

    def full_matrix(stem, M, link, what):
        return [[b.add(f"{stem}{_AXES[r]}{_AXES[c]}", sp.sympify(M[r][c]), link, what) for c in range(3)]
                for r in range(3)]

    def rotate_up(k, M, stem, what):
        """R M R^T for R = R_{k+1}: columns, then rows, by to_parent."""
        cols = [kin.to_parent(k, [M[r][c] for r in range(3)], f"{stem}c{_AXES[c]}", what) for c in range(3)]
        # rows[r] = R (row r of R M), i.e. row r of R M R^T
        rows = [kin.to_parent(k, [cols[c][r] for c in range(3)], f"{stem}r{_AXES[r]}", what) for r in range(3)]
        return [[rows[r][c] for c in range(3)] for r in range(3)]

    # ---- pass 1: velocities, bias accelerations, rigid inertias and bias forces
    W, V, Cw, Cv, inertia, bias = [], [], [], [], [], []
    w_prev, v_prev = zero, zero
    for k, j in enumerate(joints):
        i = k + 1
        a = axes[k]
        w_in = kin.to_child(k, w_prev)
        v_in = kin.to_child(k, [v_prev[d] + _cross(w_prev, origins[k])[d] for d in range(3)])
        sq = [x * S.qd[k] for x in a]
        if j.kind == "R":
            w = b.vec(f"vw{i}", [w_in[d] + sq[d] for d in range(3)], i, f"angular velocity of link {i}")
            v = b.vec(f"vv{i}", v_in, i, f"velocity of origin {i}")
            cw, cv = _cross(w, sq), _cross(v, sq)
        else:
            w = b.vec(f"vw{i}", w_in, i, f"angular velocity of link {i}")
            v = b.vec(f"vv{i}", [v_in[d] + sq[d] for d in range(3)], i, f"velocity of origin {i}")
            cw, cv = zero, _cross(w, sq)
        cw = b.vec(f"cw{i}", cw, i, f"bias acceleration of link {i}, angular")
        cv = b.vec(f"cv{i}", cv, i, f"bias acceleration of link {i}, linear")
        m, hx, hy, hz, XX, XY, XZ, YY, YZ, ZZ = (
            param(s.name, x, not numeric_inertia) for s, x in zip(inertial_symbols(i), j.inertial_parameters()))
        h = [hx, hy, hz]
        I = [[XX, XY, XZ], [XY, YY, YZ], [XZ, YZ, ZZ]]
        # momentum (n; f) = (I w + h x v; m v - h x w), bias force (w x n + v x f; w x f)
        nm = b.vec(f"hn{i}", [x + y for x, y in zip(_matvec(I, w), _cross(h, v))], i, f"angular momentum of link {i}")
        fm = b.vec(f"hf{i}", [m * v[d] - _cross(h, w)[d] for d in range(3)], i, f"linear momentum of link {i}")
        pn = [x + y for x, y in zip(_cross(w, nm), _cross(v, fm))]
        pf = _cross(w, fm)
        W.append(w)
        V.append(v)
        Cw.append(cw)
        Cv.append(cv)
        inertia.append([I, _skew(h), [[m if r == c else sp.Integer(0) for c in range(3)] for r in range(3)]])
        bias.append([pn, pf])
        w_prev, v_prev = w, v

    # ---- pass 2: articulated inertias, inward
    Us, invD, us = [None] * n, [None] * n, [None] * n
    for k in reversed(range(n)):
        i = k + 1
        j = joints[k]
        A, B, C = inertia[k]
        A = sym_matrix(f"IA{i}", A, i, f"articulated inertia of link {i}, angular block")
        B = full_matrix(f"IB{i}", B, i, f"articulated inertia of link {i}, coupling block")
        C = sym_matrix(f"IC{i}", C, i, f"articulated inertia of link {i}, linear block")
        pn = b.vec(f"pAn{i}", bias[k][0], i, f"articulated bias force of link {i}, moment")
        pf = b.vec(f"pAf{i}", bias[k][1], i, f"articulated bias force of link {i}, force")
        a = axes[k]
        if j.kind == "R":  # U = I S = (A a; B^T a)
            U = _matvec(A, a) + _matvec(_tr(B), a)
            Sp = sum((a[d] * pn[d] for d in range(3)), sp.Integer(0))
        else:  # (B a; C a)
            U = _matvec(B, a) + _matvec(C, a)
            Sp = sum((a[d] * pf[d] for d in range(3)), sp.Integer(0))
        U = b.vec(f"Uw{i}", U[:3], i, f"U of joint {i}, angular") + b.vec(f"Uv{i}", U[3:], i, f"U of joint {i}, linear")
        D = sum((a[d] * U[d if j.kind == "R" else d + 3] for d in range(3)), sp.Integer(0))
        if j.armature:
            D = D + param(f"Ia_{i}", j.armature, not numeric_inertia)
        D = b.add(f"D{i}", D, i, f"articulated inertia about joint {i}")
        inv = b.add(f"iD{i}", 1 / D, i, f"1 / D{i}")
        u = tau[k] - Sp
        if j.viscous:
            u -= param(f"fv_{i}", j.viscous, not numeric_inertia) * S.qd[k]
        if j.coulomb:
            u -= param(f"fc_{i}", j.coulomb, not numeric_inertia) * sp.Symbol(f"sgn_{i}", real=True)
        u = b.add(f"ua{i}", u, i, f"joint {i} torque less the bias")
        Us[k], invD[k], us[k] = U, inv, u
        if k == 0:
            continue
        Ud = [x * inv for x in U]
        # I^a S = U (1 - S^T U / D) = 0 without armature: for an axis along e_k the k-th angular
        # (revolute) or linear (prismatic) row and column of I^a are exactly zero, and U_k / D = +-1.
        nz = [d for d in range(3) if a[d] != 0]
        exact = None if j.armature or len(nz) != 1 else (nz[0] + (0 if j.kind == "R" else 3), a[nz[0]])
        if exact is not None:
            Ud[exact[0]] = exact[1]
        Ud = b.vec(f"Udw{i}", Ud[:3], i, "U / D, angular") + b.vec(f"Udv{i}", Ud[3:], i, "U / D, linear")

        def passed(r: int, c: int, block, exact=exact, Ud=Ud, U=U) -> sp.Expr:
            """Entry (r, c) of I^a = I^A - U U^T / D (6x6 indices), exact zeros where I^a S = 0."""
            if exact is not None and exact[0] in (r, c):
                return sp.Integer(0)
            return block - Ud[r] * U[c]

        # I^a = I^A - U U^T / D;  p^a = p^A + I^a c + U u / D
        Aa = sym_matrix(f"Ia{i}A", [[passed(r, c, A[r][c]) for c in range(3)] for r in range(3)], i,
                        f"inertia link {i} passes on, angular block")
        Ba = full_matrix(f"Ia{i}B", [[passed(r, 3 + c, B[r][c]) for c in range(3)] for r in range(3)], i,
                         f"inertia link {i} passes on, coupling block")
        Ca = sym_matrix(f"Ia{i}C", [[passed(3 + r, 3 + c, C[r][c]) for c in range(3)] for r in range(3)], i,
                        f"inertia link {i} passes on, linear block")
        c_w, c_v = Cw[k], Cv[k]
        pan = [pn[d] + _matvec(Aa, c_w)[d] + _matvec(Ba, c_v)[d] + Ud[d] * u for d in range(3)]
        paf = [pf[d] + _matvec(_tr(Ba), c_w)[d] + _matvec(Ca, c_v)[d] + Ud[3 + d] * u for d in range(3)]
        pan = b.vec(f"pan{i}", pan, i, f"bias force link {i} passes on, moment")
        paf = b.vec(f"paf{i}", paf, i, f"bias force link {i} passes on, force")
        # to frame i-1: rotate the blocks, then translate by p_i
        RA = rotate_up(k, Aa, f"RA{i}", f"rotated inertia of link {i}")
        RB = rotate_up(k, Ba, f"RB{i}", f"rotated inertia of link {i}")
        RC = rotate_up(k, Ca, f"RC{i}", f"rotated inertia of link {i}")
        P = _skew(origins[k])
        # P B^T = -(B P)^T and C P = -(P C)^T (P^T = -P, C symmetric); P C P is symmetric.
        BP = _mm(RB, P)
        PC = full_matrix(f"PC{i}", _mm(P, RC), i, f"p{i} x rotated linear block")
        PCP = _mm(P, [[-PC[c][r] for c in range(3)] for r in range(3)])
        par_A, par_B, par_C = inertia[k - 1]
        inertia[k - 1] = [
            [[par_A[r][c] + RA[r][c] - BP[r][c] - BP[c][r] - PCP[r][c] for c in range(3)] for r in range(3)],
            [[par_B[r][c] + RB[r][c] + PC[r][c] for c in range(3)] for r in range(3)],
            [[par_C[r][c] + RC[r][c] for c in range(3)] for r in range(3)],
        ]
        rf = kin.to_parent(k, paf, f"rpaf{i}", f"bias force of link {i}, frame {i - 1}")
        rn = kin.to_parent(k, pan, f"rpan{i}", f"bias moment of link {i}, frame {i - 1}")
        lever = _cross(origins[k], rf)
        bias[k - 1] = [[bias[k - 1][0][d] + rn[d] + lever[d] for d in range(3)],
                       [bias[k - 1][1][d] + rf[d] for d in range(3)]]

    # ---- pass 3: accelerations, outward
    aw, av = zero, [-x for x in g]
    outs = []
    for k, j in enumerate(joints):
        i = k + 1
        w_in = kin.to_child(k, aw)
        v_in = kin.to_child(k, [av[d] + _cross(aw, origins[k])[d] for d in range(3)])
        aw1 = b.vec(f"aw{i}", [w_in[d] + Cw[k][d] for d in range(3)], i, f"acceleration of link {i} before joint {i}")
        av1 = b.vec(f"av{i}", [v_in[d] + Cv[k][d] for d in range(3)], i, f"acceleration of origin {i} before joint {i}")
        U = Us[k]
        ua = sum((U[d] * aw1[d] + U[3 + d] * av1[d] for d in range(3)), sp.Integer(0))
        qdd = sp.Symbol(f"qdd_{i}", real=True)
        b.quantities.append(Quantity(qdd, (us[k] - ua) * invD[k], i, f"acceleration of joint {i}"))
        outs.append(qdd)
        s = [x * qdd for x in axes[k]]
        if j.kind == "R":
            aw = b.vec(f"aa{i}w", [aw1[d] + s[d] for d in range(3)], i, f"angular acceleration of link {i}")
            av = av1
        else:
            aw = aw1
            av = b.vec(f"aa{i}v", [av1[d] + s[d] for d in range(3)], i, f"acceleration of origin {i}")

    outputs = tuple(outs)
    quantities = tuple(b.quantities)
    keep = {q.symbol for q in Program(n, "correct", (), quantities, outputs).ancestors(outputs)}
    quantities = tuple(q for q in quantities if q.symbol in keep)
    revolute = [k for k in range(n) if joints[k].kind == "R"]
    trig = [S.s[k] for k in revolute] + [S.c[k] for k in revolute]
    signs = [sp.Symbol(f"sgn_{k + 1}", real=True) for k, jt in enumerate(joints) if jt.coulomb]
    used = {s for q in quantities for s in q.operands}
    extra = [s for s in dict.fromkeys([*params, *g]) if isinstance(s, sp.Symbol) and s in used]
    inputs = tuple([*S.q, *S.qd, *tau, *trig, *signs, *extra])
    return Program(n, "correct", inputs, quantities, outputs, frozenset(trig))
