"""Base (minimal) inertial parameters of a chain, symbolically and numerically.

**Symbolically** (the regrouping rules of Khalil & Kleinfinger, Gautier), tip to base. A body
rigidly attached to link j whose inertia is invariant under joint j's motion moves exactly as if
it were attached to link j-1, so its parameters can be added to link j-1's, transformed by the
fixed placement (R, p) of joint j::

    revolute j, axis e_k (u, v the other axes in cyclic order):  m_j, the first moment along
        the axis h_k,j and the isotropic-about-the-axis inertia I_vv,j (E - e_k e_k^T) move;
        I_uu,j becomes I_uu,j - I_vv,j (Khalil's XXR_j = XX_j - YY_j for a z axis)
    prismatic j:  the rotational inertia I_j (all six entries) moves, as R I_j R^T; and when links
        1..j-1 rotate about one direction d only (Khalil's links between r1 and r2), the first
        moment along d moves too (every first moment when the axis is along d): the q_j-dependent
        part of its inertia about O_{j-1} and the relative acceleration qdd_j a reach no joint

    m' = m,  h' = R h + m p,  I' = R I R^T + 2 (p . R h) E - R h p^T - p (R h)^T + m (|p|^2 E - p p^T)

Parameters moved into the base (link 0) have no effect. Then, near the base, what the
customized regressor shows exactly: a remaining column that is exactly zero (snapped geometry:
e.g. XX_1 .. YZ_1, mx_1, my_1 for a first axis along gravity) has no effect, and a column equal
to a constant times another (ZZ_1 and Ia_1 both qdd_1) is merged into it; Ia_j joins ZZ_j by
Khalil's rule when links 1..j-1 rotate about one axis perpendicular to joint j's. Each base parameter
is a named linear combination of the standard ones (``XXR_2 = XX_2 - YY_2``), with a suffix R
when it differs from the standard parameter of its slot.

**Numerically** (the SymPyBotics way): the regressor stacked over random states, QR with
column pivoting; the rank is the number of base parameters, the pivot columns a base, and
beta = pi_b + R11^-1 R12 pi_d.

The two agree when the symbolic base columns span the numeric column space (`BaseParameters.
agrees`); `tests/test_base_parameters.py` checks it on the UR5, Panda, iiwa, PUMA 560, SCARA-
and Stanford-type chains. A revolute axis that is not along x, y or z of its frame (after
snapping) is refused by the symbolic rules.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.linalg
import sympy as sp

from ..errors import InvalidInputError
from ..model.chain import INERTIAL_NAMES, Chain
from .chain_functions import specialize
from .program import Program
from .regressor import RegressorDerivation, derive_regressor, regressor_columns, regressor_matrix, require_serial
from .spatial import ChainDerivation, _Snapper, derive_chain

__all__ = [
    "BaseParameter",
    "BaseParameters",
    "NumericBase",
    "base_parameters",
    "numeric_base",
    "base_regressor",
    "base_inverse_dynamics",
]

_SLOTS = {"XX": (0, 0), "XY": (0, 1), "XZ": (0, 2), "YY": (1, 1), "YZ": (1, 2), "ZZ": (2, 2)}
_FIRST = ("mx", "my", "mz")


@dataclass(frozen=True)
class BaseParameter:
    """One base parameter: ``symbol = combination`` of standard parameters, in column `column`'s slot."""

    symbol: sp.Symbol
    combination: sp.Expr
    column: sp.Symbol  # the standard parameter whose regressor column multiplies it

    @property
    def name(self) -> str:
        return self.symbol.name


@dataclass(frozen=True)
class NumericBase:
    """The numeric answer: rank, pivot columns and beta = pi_b + K pi_d."""

    columns: tuple[sp.Symbol, ...]  # all standard columns
    rank: int
    independent: tuple[int, ...]  # column indices of a base (QR pivots)
    dependent: tuple[int, ...]
    K: np.ndarray  # rank x (P - rank)
    singular_values: np.ndarray
    W: np.ndarray  # the stacked regressor (rows: states x joints)


@dataclass(frozen=True)
class BaseParameters:
    """The symbolic base parameters of a chain and the numeric check of them."""

    chain: Chain
    parameters: tuple[BaseParameter, ...]
    numeric: NumericBase
    regressor: RegressorDerivation  # the standard regressor
    notes: tuple[str, ...] = ()

    @property
    def count(self) -> int:
        return len(self.parameters)

    @cached_property
    def coefficient_matrix(self) -> np.ndarray:
        """B with beta = B pi (standard columns), numbers from the chain's snapped geometry."""
        index = {c: k for k, c in enumerate(self.regressor.columns)}
        B = np.zeros((self.count, len(index)))
        for r, bp in enumerate(self.parameters):
            for sym, coeff in sp.Poly(bp.combination, *self.regressor.columns).as_dict().items():
                k = sym.index(1)
                B[r, k] = float(coeff)
        return B

    @property
    def base_columns(self) -> tuple[sp.Symbol, ...]:
        return tuple(bp.column for bp in self.parameters)

    @cached_property
    def agrees(self) -> bool:
        """Same count as the numeric rank, and W_b (the stacked regressor's base columns) spans
        the stacked regressor: every column of W is W_b times something (least squares, 1e-8)."""
        if self.count != self.numeric.rank:
            return False
        W = self.numeric.W
        index = {c: k for k, c in enumerate(self.regressor.columns)}
        Wb = W[:, [index[c] for c in self.base_columns]]
        X, *_ = np.linalg.lstsq(Wb, W, rcond=None)
        scale = max(1.0, float(np.abs(W).max()))
        # and the combinations are right: W pi = W_b B pi for every pi, i.e. W = W_b B
        return bool(np.abs(Wb @ X - W).max() <= 1e-8 * scale
                    and np.abs(Wb @ self.coefficient_matrix - W).max() <= 1e-8 * scale)

    def to_rows(self) -> list[dict]:
        return [{"parameter": bp.name, "combination": sp.sstr(bp.combination), "column": bp.column.name}
                for bp in self.parameters]


def _vec_add(a, b):
    return [x + y for x, y in zip(a, b)]


def _transfer(R, p, m, h, inertia):
    """(m, h, I about the origin) of a body in frame j, expressed in frame j-1 (module docstring)."""
    c = [sum(R[r][k] * h[k] for k in range(3)) for r in range(3)]  # R h
    Ir = [[sum(R[r][a] * inertia[a][b] * R[s][b] for a in range(3) for b in range(3)) for s in range(3)]
          for r in range(3)]
    pc = sum(p[k] * c[k] for k in range(3))
    pp = sum(p[k] * p[k] for k in range(3))
    out = [[Ir[r][s] + (2 * pc if r == s else 0) - c[r] * p[s] - p[r] * c[s]
            + m * ((pp if r == s else 0) - p[r] * p[s]) for s in range(3)] for r in range(3)]
    return m, _vec_add(c, [m * x for x in p]), out


def _cross_numbers(a, b) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _aligned_axis(axis) -> int | None:
    nonzero = [k for k in range(3) if axis[k] != 0]
    if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1:
        return nonzero[0]
    return None


def _regrouped(chain: Chain, snap: float) -> tuple[list[dict[str, sp.Expr]], list[str]]:
    """Per link, each of its ten slots as a linear combination of standard parameters, after the
    regrouping rules (a moved slot is 0); friction and armature slots are their own symbols."""
    num = _Snapper(snap)
    n = chain.dof
    links: list[dict[str, sp.Expr]] = []
    for i in range(1, n + 1):
        links.append({name: sp.Symbol(f"{name}_{i}", real=True) for name in INERTIAL_NAMES})
    notes: list[str] = []
    directions = _single_rotation_axes(chain, num)
    for k in reversed(range(n)):
        j = chain.joints[k]
        L = links[k]
        inertia = [[L[_name(r, c)] for c in range(3)] for r in range(3)]
        R = num.mat(j.rotation)
        p = num.vec(j.translation)
        if j.kind == "R":
            axis = _aligned_axis(num.vec(j.axis))
            if axis is None:
                raise InvalidInputError(f"joint {j.name}: the symbolic regrouping needs a revolute axis along x, y "
                                        "or z of its frame")
            u, v = (axis + 1) % 3, (axis + 2) % 3
            K = inertia[v][v]
            h = [L[_FIRST[d]] if d == axis else sp.Integer(0) for d in range(3)]
            moved_I = [[(K if (r == s and r != axis) else sp.Integer(0)) for s in range(3)] for r in range(3)]
            moved = _transfer(R, p, L["m"], h, moved_I)
            L[_name(u, u)] = inertia[u][u] - K
            L[_name(v, v)] = sp.Integer(0)
            L["m"] = sp.Integer(0)
            L[_FIRST[axis]] = sp.Integer(0)
        else:
            moved_h = [sp.Integer(0)] * 3
            along = directions[k]  # the one direction links 1..j-1 rotate about, in frame j
            if k > 0 and along is not None:
                # Links j-1 and j rotate only about d = `along`, so only d^T I d of their inertia has an
                # effect. A first moment h of link j moves with the transfer at q_j = 0 when what the
                # sliding adds has none: d^T (q (2 (a.h) E - h a^T - a h^T)) d = 0 (the inertia about
                # O_{j-1} varies with q_j, and so does its rate) and d . (h x a) = 0 (the relative
                # acceleration qdd_j a at O_j): every h when a is along d, else h along d.
                a = num.vec(j.axis)
                h = [L[name] for name in _FIRST]
                if all(num(float(x)) == 0 for x in _cross_numbers(a, along)):
                    moved_h, kept = h, [sp.Integer(0)] * 3
                else:  # h = mu d + rest, mu = h_k / d_k for the largest d_k: slot k empties
                    kk = max(range(3), key=lambda x: abs(float(along[x])))
                    mu = h[kk] / along[kk]
                    moved_h = [mu * along[x] for x in range(3)]
                    kept = [sp.expand(h[x] - moved_h[x]) if x != kk else sp.Integer(0) for x in range(3)]
                for x, name in enumerate(_FIRST):
                    L[name] = kept[x]
            moved = _transfer(R, p, sp.Integer(0), moved_h, inertia)
            for name in _SLOTS:
                L[name] = sp.Integer(0)
        if k == 0:
            continue  # into the base: no effect
        P = links[k - 1]
        m, h, I_o = moved
        P["m"] = P["m"] + m
        for d in range(3):
            P[_FIRST[d]] = P[_FIRST[d]] + h[d]
        for name, (r, c) in _SLOTS.items():
            P[name] = P[name] + I_o[r][c]
    for i, L in enumerate(links, start=1):
        j = chain.joints[i - 1]
        for stem, value in (("fv", j.viscous), ("fc", j.coulomb), ("Ia", j.armature)):
            if value:
                L[stem] = sp.Symbol(f"{stem}_{i}", real=True)
        axis = _aligned_axis(num.vec(j.axis))
        along = directions[i - 1]
        perpendicular = along is not None and num(float(sum(x * y for x, y in zip(along, num.vec(j.axis))))) == 0
        if j.armature and j.kind == "R" and axis is not None and perpendicular:
            # Khalil's r2 perpendicular to r1: the inertia about axis j reaches no earlier joint, so
            # its column is qdd_j e_j, the armature's (the recursion cancels it only through
            # s^2 + c^2 = 1, which the customized regressor's exact zeros do not show).
            slot = _name(axis, axis)
            L[slot] = L[slot] + L.pop("Ia")
    for L in links:
        for key in L:
            L[key] = sp.expand(L[key])
    return links, notes


def _single_rotation_axes(chain: Chain, num: _Snapper) -> list:
    """Per joint j, the direction (in frame j, snapped) about which links 1..j-1 all rotate, when
    their revolute joints (at least one) are all parallel; else None (Khalil's links between r1
    and r2). It is constant in frame j: every rotation so far is about it."""
    R0 = np.eye(3)
    direction = None  # base frame
    single = True
    out: list[int | None] = []
    for j in chain.joints:
        R0 = R0 @ np.array([[float(x) for x in row] for row in num.mat(j.rotation)])
        here = None
        if single and direction is not None:
            here = [num(x) for x in R0.T @ direction]
        out.append(here)
        if j.kind == "R":
            axis = R0 @ np.array(j.axis)
            if direction is None:
                direction = axis
            elif np.linalg.norm(np.cross(direction, axis)) > 1e-9:
                single = False
    return out


def _name(r: int, c: int) -> str:
    r, c = min(r, c), max(r, c)
    return next(name for name, rc in _SLOTS.items() if rc == (r, c))


def _column_signature(d: RegressorDerivation, column: int) -> list[tuple[int, sp.Expr]]:
    by = d.program.by_symbol
    return [(r, by[s].expr) for r, c, s in d.entries if c == column]


def _proportional(a: list, b: list) -> sp.Expr | None:
    """k with column a = k column b (entries compared as expressions), or None."""
    if len(a) != len(b) or [r for r, _ in a] != [r for r, _ in b]:
        return None
    ratio = None
    for (_, x), (_, y) in zip(a, b):
        k = sp.cancel(x / y)
        if not k.is_Number or (ratio is not None and k != ratio):
            return None
        ratio = k
    return ratio


@lru_cache(maxsize=16)
def numeric_base(chain: Chain, states: int | None = None, seed: int = 0, tol: float = 1e-9) -> NumericBase:
    """Rank and QR with column pivoting of the regressor stacked over random states.

    Columns are scaled to unit norm before the QR (so metres and kilograms do not decide the
    rank), a column whose norm is below `tol` times the largest being zero; a diagonal entry of
    R below `tol` times the largest ends the base.
    """
    d = derive_regressor(chain)
    n, P = d.shape
    states = states or max(20, 3 * P // n)
    rng = np.random.default_rng(seed)
    blocks = []
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, n)
        qd, qdd = rng.normal(size=(2, n)) * 2
        blocks.append(regressor_matrix(chain, q, qd, qdd, derivation=d))
    W = np.vstack(blocks)
    norms = np.linalg.norm(W, axis=0)
    # A column at rounding level (sin^2 + cos^2 - 1 that the program does not fold) is zero, not
    # a unit column after scaling.
    live = norms > tol * max(float(norms.max(initial=0.0)), 1e-300)
    scaled = np.where(live, W / np.where(live, norms, 1.0), 0.0)
    _, R, perm = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tol * diag[0])) if diag.size and diag[0] > 0 else 0
    ind, dep = perm[:rank], perm[rank:]
    K, *_ = np.linalg.lstsq(W[:, ind], W[:, dep], rcond=None)
    sv = np.linalg.svd(scaled, compute_uv=False)
    return NumericBase(d.columns, rank, tuple(int(x) for x in ind), tuple(int(x) for x in dep), K, sv, W)


@lru_cache(maxsize=16)
def base_parameters(chain: Chain, snap: float = 1e-9) -> BaseParameters:
    """The base parameters of `chain` by the regrouping rules, checked against `numeric_base`."""
    require_serial(chain, "base_parameters")
    links, notes = _regrouped(chain, snap)
    d = derive_regressor(chain, snap=snap)
    columns = d.columns
    slot = {}
    for i, L in enumerate(links, start=1):
        for stem, comb in L.items():
            slot[sp.Symbol(f"{stem}_{i}", real=True)] = comb
    combos = [slot.get(c, sp.Integer(0)) for c in columns]  # a merged armature has no slot
    # No effect: a kept column that is exactly zero in the customized regressor.
    present = {c for _, c, _ in d.entries}
    for k in range(len(columns)):
        if combos[k] != 0 and k not in present:
            combos[k] = sp.Integer(0)
    # A column equal to a constant times an earlier kept one: its parameter joins that one's.
    kept = [k for k in range(len(columns)) if combos[k] != 0]
    signature = {k: _column_signature(d, k) for k in kept}
    for pos, k in enumerate(kept):
        if combos[k] == 0:
            continue
        for k2 in kept[pos + 1:]:
            if combos[k2] == 0:
                continue
            ratio = _proportional(signature[k2], signature[k])
            if ratio is not None:
                combos[k] = sp.expand(combos[k] + ratio * combos[k2])
                combos[k2] = sp.Integer(0)
    params = []
    for k, c in enumerate(columns):
        if combos[k] == 0:
            continue
        name = c.name if combos[k] == c else f"{c.name.rpartition('_')[0]}R_{c.name.rpartition('_')[2]}"
        params.append(BaseParameter(sp.Symbol(name, real=True), combos[k], c))
    numeric = numeric_base(chain)
    return BaseParameters(chain, tuple(params), numeric, d, tuple(notes))


def base_regressor(chain: Chain, snap: float = 1e-9) -> RegressorDerivation:
    """The regressor in base parameters: the standard regressor's base columns (tau = Y_b beta)."""
    return derive_regressor(chain, snap=snap).select(base_parameters(chain, snap).base_columns)


@lru_cache(maxsize=16)
def base_inverse_dynamics(chain: Chain, control_law: bool = False, snap: float = 1e-9) -> ChainDerivation:
    """The customized Newton-Euler program with the base parameters as the inertial inputs: each
    slot of a link is its base parameter or exactly 0, so the recursion drops what multiplies 0.

    The parameters of the returned derivation are the base parameters' values for the chain.
    """
    full = derive_chain(chain, control_law=control_law, snap=snap)
    bp = base_parameters(chain, snap)
    values: dict[sp.Symbol, sp.Expr] = {}
    by_column = {b.column: b.symbol for b in bp.parameters}
    for c in regressor_columns(chain):
        values[c] = by_column.get(c, sp.Integer(0))
    changed = {c: v for c, v in values.items() if v != c}
    program = specialize(full.program, changed)
    standard = dict(full.parameters)
    numbers = [(b.symbol, float(b.combination.xreplace(standard))) for b in bp.parameters]
    inputs = tuple(s for s in program.inputs if s not in values) + tuple(b.symbol for b in bp.parameters)
    program = Program(program.dof, program.variant, inputs, program.quantities, program.outputs,
                      program.trig_inputs)
    others = [(s, v) for s, v in full.parameters if s not in values]
    return ChainDerivation(program, full.max_snap, full.sign_inputs, tuple(others + numbers))

