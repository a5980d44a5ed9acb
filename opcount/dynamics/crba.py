"""The mass matrix of a chain by the composite rigid body algorithm, as a program of named quantities.

Composite bodies, tip to base, in 3-vector form (the parameters of `opcount.dynamics.spatial`:
mass m, first moments h and inertia I about the joint frame's origin): the composite of links
i..N, expressed in frame i, is link i's own parameters plus the composite of i+1 moved through
joint i+1 (R = R_{i+1}, p = p_{i+1}; the transfer `opcount.dynamics.base_parameters` also uses)::

    M_i = m_i + M_{i+1}
    H_i = h_i + R H_{i+1} + M_{i+1} p
    J_i = I_i + R J_{i+1} R^T + 2 (p . R H_{i+1}) E - R H_{i+1} p^T - p (R H_{i+1})^T
          + M_{i+1} (|p|^2 E - p p^T)

A unit acceleration of joint i moves the composite i rigidly; its wrench about origin i is
(z_i x H_i, J_i z_i) for a revolute joint, (M_i z_i, H_i x z_i) for a prismatic one. Then
M_ii = z_i . n (or z_i . f) + Ia_i, and the wrench carried down the chain as in the inward pass
(f_j = R_{j+1} f, n_j = R_{j+1} n + p_{j+1} x f_j) gives M_ij = M_ji for every joint j < i.
Outputs are ``M_i_j`` (i >= j) in `mass_matrix_outputs` order, each an output quantity; numeric
geometry is snapped and exploited as in the inverse dynamics.
"""

from __future__ import annotations

import math
from functools import lru_cache

import sympy as sp

from ..errors import InvalidInputError
from ..model.chain import Chain
from .chain_functions import mass_matrix_outputs
from .newton_euler import ArmSymbols
from .program import Program, Quantity
from .regressor import require_serial
from .spatial import _Builder, _cross, _Snapper, inertial_symbols, outward_pass

__all__ = ["crba_program"]

_AXES = "xyz"


@lru_cache(maxsize=32)
def crba_program(chain: Chain, *, numeric_inertia: bool = False, symbolic_geometry: bool = False,
                 snap: float = 1e-9) -> Program:
    """M(q) of `chain` by the CRBA (module docstring); arguments as `derive_chain`."""
    require_serial(chain, "crba_program")
    if not (isinstance(snap, (int, float)) and 0 <= snap < 0.5 and math.isfinite(snap)):
        raise InvalidInputError(f"snap must be a number in [0, 0.5), got {snap!r}")
    n = chain.dof
    S = ArmSymbols(n)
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
    axes, origins = kin.axes, kin.origins
    joints = chain.joints

    def rotate_up(k: int, J, stem: str, what: str):
        """R J R^T for R = R_{k+1} (k 0-based child index): columns, then rows, each by to_parent."""
        cols = [kin.to_parent(k, [J[r][c] for r in range(3)], f"{stem}c{_AXES[c]}", f"{what}, R J column")
                for c in range(3)]
        # (R J)^T = J R^T; R (J R^T) = R J R^T, column by column again.
        rows = [kin.to_parent(k, [cols[c][r] for c in range(3)], f"{stem}r{_AXES[r]}", f"{what}, R J R^T")
                for r in range(3)]
        return [[rows[c][r] for c in range(3)] for r in range(3)]

    composite = [None] * n
    for k in reversed(range(n)):
        i = k + 1
        j = joints[k]
        m, hx, hy, hz, XX, XY, XZ, YY, YZ, ZZ = (
            param(sym.name, v, not numeric_inertia) for sym, v in zip(inertial_symbols(i), j.inertial_parameters()))
        M, H, J = m, [hx, hy, hz], [[XX, XY, XZ], [XY, YY, YZ], [XZ, YZ, ZZ]]
        if k + 1 < n:
            Mc, Hc, Jc = composite[k + 1]
            p = origins[k + 1]
            c = kin.to_parent(k + 1, Hc, f"RH{i}", f"first moment of composite {i + 1}, frame {i}")
            RJ = rotate_up(k + 1, Jc, f"RJ{i}", f"inertia of composite {i + 1}")
            pc = b.add(f"pH{i}", sum((p[d] * c[d] for d in range(3)), sp.Integer(0)), i, f"p{i + 1} . R H{i + 1}")
            pp = sum((p[d] * p[d] for d in range(3)), sp.Integer(0))
            mp = [Mc * p[d] for d in range(3)]
            M = b.add(f"Mc{i}", m + Mc, i, f"mass of composite {i}")
            H = b.vec(f"Hc{i}", [H[d] + c[d] + mp[d] for d in range(3)], i, f"first moment of composite {i}")
            J = [[None] * 3 for _ in range(3)]
            for r in range(3):
                for s in range(r, 3):
                    e = ((2 * pc + Mc * pp) if r == s else 0) - c[r] * p[s] - p[r] * c[s] - mp[r] * p[s]
                    J[r][s] = J[s][r] = b.add(f"Jc{i}{_AXES[r]}{_AXES[s]}", [[XX, XY, XZ], [XY, YY, YZ],
                                                                          [XZ, YZ, ZZ]][r][s] + RJ[r][s] + e,
                                              i, f"inertia of composite {i} about origin {i}, {_AXES[r]}{_AXES[s]}")
        composite[k] = (M, H, J)

    outputs: dict[tuple[int, int], sp.Symbol] = {}

    def output(row: int, col: int, expr, link: int) -> None:
        sym = sp.Symbol(f"M_{row}_{col}", real=True)
        b.quantities.append(Quantity(sym, sp.sympify(expr), link, f"mass matrix, entry ({row}, {col})"))
        outputs[row, col] = sym

    def along(k: int, f, nn):
        vec = nn if joints[k].kind == "R" else f
        return sum((axes[k][d] * vec[d] for d in range(3)), sp.Integer(0))

    for k in range(n):
        i = k + 1
        M, H, J = composite[k]
        a = axes[k]
        if joints[k].kind == "R":
            F, N = _cross(a, H), [sum((J[r][d] * a[d] for d in range(3)), sp.Integer(0)) for r in range(3)]
        else:
            F, N = [M * a[d] for d in range(3)], _cross(H, a)
        f = b.vec(f"Fu{i}", F, i, f"force of unit qdd{i} on composite {i}")
        nn = b.vec(f"Nu{i}", N, i, f"moment of unit qdd{i} on composite {i}")
        diag = along(k, f, nn)
        if joints[k].armature:
            diag = diag + param(f"Ia_{i}", joints[k].armature, not numeric_inertia)
        output(i, i, diag, i)
        for jk in reversed(range(k)):
            jj = jk + 1
            rf = kin.to_parent(jk + 1, f, f"fu{jj}_{i}", f"force of unit qdd{i} at joint {jj}")
            rn = kin.to_parent(jk + 1, nn, f"ru{jj}_{i}", f"moment of unit qdd{i} at joint {jj}, rotated")
            lever = _cross(origins[jk + 1], rf)
            f = rf
            nn = b.vec(f"nu{jj}_{i}", [rn[d] + lever[d] for d in range(3)], jj, f"moment of unit qdd{i} at joint {jj}")
            output(i, jj, along(jk, f, nn), jj)

    outs = tuple(outputs[i, j] for i, j in mass_matrix_outputs(n))
    quantities = tuple(b.quantities)
    keep = {q.symbol for q in Program(n, "correct", (), quantities, outs).ancestors(outs)}
    quantities = tuple(q for q in quantities if q.symbol in keep)
    revolute = [k for k in range(n) if joints[k].kind == "R"]
    trig = [S.s[k] for k in revolute] + [S.c[k] for k in revolute]
    used = {s for q in quantities for s in q.operands}
    inputs = tuple([*S.q, *trig, *(p for p in params if p in used)])
    return Program(n, "correct", inputs, quantities, outs, frozenset(trig))
