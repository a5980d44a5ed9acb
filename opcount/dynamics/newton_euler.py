"""Iterative Newton-Euler derivation of the planar N-R arm as a program of named quantities.

Frames: frame i turns with joint i about z; link i runs along its x axis to the
tip, where the point mass m_i sits and joint i+1 begins. With c_i, s_i the cosine
and sine of q_i (inputs: evaluated once, counted apart), the recursion is

outward (i = 1..N), gravity folded in as a base acceleration (0, g)::

    omega_i = omega_{i-1} + qd_i            alpha_i = alpha_{i-1} + qdd_i
    p_i     = R_i^T a_{i-1}                 (origin of frame i; a_0 = (0, g))
    a_i     = p_i + (-l_i omega_i^2, l_i alpha_i)       (tip of link i)

inward (i = N..1)::

    F_i = m_i a_i                           r_i = R_{i+1} f_{i+1}   (0 for i = N)
    f_i = r_i + F_i
    n_i = n_{i+1} + l_i r_iy + l_i F_iy     tau_i = n_i

The ``paper`` variant reproduces the paper's published counts: in the moment
balance it uses R_{i+1} F_{i+1} (link i+1's own inertial force) where the
correct balance has R_{i+1} f_{i+1}, so it drops what links beyond i+1 push
through. It is exact for N <= 2 and for the last two joints, wrong elsewhere.

With ``control_law=True`` the commanded acceleration of Eq. 4,
u_j = qdd_des_j + kv_j (qd_des_j - qd_j) + kp_j (q_des_j - q_j), takes the place
of qdd_j, so each torque is the model-based control law.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from ..errors import InvalidInputError, shown
from ..model.arm import check_dof
from .program import Program, Quantity

__all__ = ["ArmSymbols", "VARIANTS", "derive_program", "paper_terms"]

VARIANTS = ("correct", "paper")


@dataclass(frozen=True)
class ArmSymbols:
    """The input symbols of an N-R arm; index k holds joint/link k+1."""

    dof: int

    def _vec(self, stem: str) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{stem}{k}", real=True) for k in range(1, self.dof + 1))

    @property
    def q(self):
        return self._vec("q")

    @property
    def qd(self):
        return self._vec("qd")

    @property
    def qdd(self):
        return self._vec("qdd")

    @property
    def m(self):
        return self._vec("m")

    @property
    def l(self):  # noqa: E743 - the paper's name for link lengths
        return self._vec("l")

    @property
    def s(self):
        return self._vec("s")

    @property
    def c(self):
        return self._vec("c")

    @property
    def g(self) -> sp.Symbol:
        return sp.Symbol("g", real=True)

    @property
    def q_des(self):
        return self._vec("q_des")

    @property
    def qd_des(self):
        return self._vec("qd_des")

    @property
    def qdd_des(self):
        return self._vec("qdd_des")

    @property
    def kp(self):
        return self._vec("kp")

    @property
    def kv(self):
        return self._vec("kv")


class _Builder:
    """Accumulates quantities; a bare symbol is passed through, not named."""

    def __init__(self) -> None:
        self.quantities: list[Quantity] = []

    def add(self, name: str, expr: sp.Expr, link: int, description: str) -> sp.Expr:
        if expr.is_Symbol or expr.is_Number:
            return expr
        sym = sp.Symbol(name, real=True)
        self.quantities.append(Quantity(sym, expr, link, description))
        return sym


def derive_program(dof: int, variant: str = "correct", control_law: bool = False) -> Program:
    """Newton-Euler program of the planar `dof`-R arm (cached: the same arguments give the same object).

    Parameters
    ----------
    dof : int
        Number of revolute joints, 1..MAX_DOF.
    variant : {"correct", "paper"}
        The moment balance to use (see the module docstring).
    control_law : bool
        Replace each qdd_j by the commanded acceleration u_j of Eq. 4.

    Raises
    ------
    InvalidInputError
        For any other argument (checked before the cache sees it).
    """
    dof = check_dof(dof)
    if not isinstance(variant, str) or variant not in VARIANTS:
        raise InvalidInputError(f"unknown variant {shown(variant)}; choose from {', '.join(VARIANTS)}")
    if isinstance(control_law, str) or control_law not in (True, False):
        raise InvalidInputError(f"control_law must be True or False, got {shown(control_law)}")
    return _derived(dof, variant, bool(control_law))


# Small on purpose: a command works on one N at a time (its two variants, with and without the control
# law), and a sweep to N = 200 must not keep every program it derived alive (1.6 GB with 1024 entries).
@lru_cache(maxsize=8)
def _derived(dof: int, variant: str, control_law: bool) -> Program:
    S = ArmSymbols(dof)
    q, qd, m, l, s, c, g = S.q, S.qd, S.m, S.l, S.s, S.c, S.g
    b = _Builder()

    if control_law:
        qdd = [
            b.add(
                f"u_{i}",
                S.qdd_des[k] + S.kv[k] * (S.qd_des[k] - qd[k]) + S.kp[k] * (S.q_des[k] - q[k]),
                i,
                f"commanded acceleration of joint {i} (Eq. 4)",
            )
            for k, i in enumerate(range(1, dof + 1))
        ]
    else:
        qdd = list(S.qdd)

    omega, alpha, ax, ay = [], [], [], []
    for k in range(dof):
        i = k + 1
        if k == 0:
            w, dw = qd[0], qdd[0]
            px = b.add("p1x", s[0] * g, i, "x acceleration of joint 1 (gravity), frame 1")
            py = b.add("p1y", c[0] * g, i, "y acceleration of joint 1 (gravity), frame 1")
        else:
            w = b.add(f"omega_{i}", omega[-1] + qd[k], i, f"angular velocity of link {i}")
            dw = b.add(f"alpha_{i}", alpha[-1] + qdd[k], i, f"angular acceleration of link {i}")
            px = b.add(f"p{i}x", c[k] * ax[-1] + s[k] * ay[-1], i, f"x acceleration of joint {i}, frame {i}")
            py = b.add(f"p{i}y", -s[k] * ax[-1] + c[k] * ay[-1], i, f"y acceleration of joint {i}, frame {i}")
        cent = b.add(f"cent_{i}", l[k] * w**2, i, f"centripetal term l{i} omega{i}^2")
        tang = b.add(f"tang_{i}", l[k] * dw, i, f"tangential term l{i} alpha{i}")
        omega.append(w)
        alpha.append(dw)
        ax.append(b.add(f"a{i}x", px - cent, i, f"x acceleration of tip {i}, frame {i}"))
        ay.append(b.add(f"a{i}y", py + tang, i, f"y acceleration of tip {i}, frame {i}"))

    Fx = [None] * dof
    Fy = [None] * dof
    fx = [None] * dof
    fy = [None] * dof
    n = [None] * dof
    for k in reversed(range(dof)):
        i = k + 1
        Fx[k] = b.add(f"F{i}x", m[k] * ax[k], i, f"inertial force of mass {i}, x")
        Fy[k] = b.add(f"F{i}y", m[k] * ay[k], i, f"inertial force of mass {i}, y")
        if k == dof - 1:
            fx[k], fy[k] = Fx[k], Fy[k]
            n[k] = b.add(f"n_{i}", l[k] * Fy[k], i, f"moment on link {i} at joint {i}")
            continue
        c1, s1 = c[k + 1], s[k + 1]
        rx = b.add(f"r{i}x", c1 * fx[k + 1] - s1 * fy[k + 1], i, f"force from link {i + 1}, frame {i}, x")
        ry = b.add(f"r{i}y", s1 * fx[k + 1] + c1 * fy[k + 1], i, f"force from link {i + 1}, frame {i}, y")
        fx[k] = b.add(f"f{i}x", rx + Fx[k], i, f"force at joint {i}, frame {i}, x")
        fy[k] = b.add(f"f{i}y", ry + Fy[k], i, f"force at joint {i}, frame {i}, y")
        if variant == "paper":
            # The paper's balance: only link i+1's own inertial force is carried over.
            lever = b.add(
                f"rp{i}y", s1 * Fx[k + 1] + c1 * Fy[k + 1], i,
                f"paper: inertial force of mass {i + 1} only, frame {i}, y",
            )
        else:
            lever = ry
        n[k] = b.add(f"n_{i}", n[k + 1] + l[k] * lever + l[k] * Fy[k], i, f"moment on link {i} at joint {i}")

    inputs = [*q, *qd, *m, *l, g, *s, *c]
    if control_law:
        inputs += [*S.q_des, *S.qd_des, *S.qdd_des, *S.kp, *S.kv]
    else:
        inputs += list(S.qdd)
    quantities = tuple(b.quantities)
    # Drop what no torque uses (the base reaction f_1; in the paper's balance, all f_i).
    keep = {qty.symbol for qty in Program(dof, variant, (), quantities, tuple(n)).ancestors(n)}
    quantities = tuple(qty for qty in quantities if qty.symbol in keep)
    return Program(
        dof=dof,
        variant=variant,
        inputs=tuple(inputs),
        quantities=quantities,
        outputs=tuple(n),
        trig_inputs=frozenset((*s, *c)),
    )


def paper_terms(program: Program) -> frozenset:
    """The paper's Table 3 terms as quantity symbols: link 1's tip acceleration
    components and l_i omega_i^2, l_i alpha_i for i >= 2."""
    names = ["a1x", "a1y"]
    for i in range(2, program.dof + 1):
        names += [f"cent_{i}", f"tang_{i}"]
    # A term no torque uses was pruned (a1x for N = 1): nothing to take as free.
    return frozenset(program[name].symbol for name in names if name in program.by_name)
