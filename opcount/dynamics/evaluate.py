"""Numeric evaluation of a derived program, compiled once to a Python function.

The function is generated from the program's own quantities (one assignment
per quantity, printed by SymPy's Python printer), so the numbers tested against
Pinocchio come from exactly the expressions that are counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np
from sympy.printing.pycode import PythonCodePrinter

from ..arguments import finite_result, instance, real
from ..errors import InvalidInputError, shown
from ..model.arm import PlanarArm, check_vector
from ..model.chain import Chain
from .newton_euler import ArmSymbols
from .program import Program
from .programs import form_program
from .spatial import chain_inverse_dynamics

__all__ = ["compile_program", "inverse_dynamics", "control_torques", "mass_matrix", "bias_torques"]


class _Printer(PythonCodePrinter):
    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        if exp == 2:  # x*x is both faster and what the count assumes
            b = self._print(base)
            return f"({b})*({b})" if not base.is_Atom else f"{b}*{b}"
        return super()._print_Pow(expr, rational)


@lru_cache(maxsize=256)
def compile_program(program: Program) -> Callable:
    """Python function of the program.

    Without control law: ``f(q, qd, qdd, m, l, g) -> tuple of tau``.
    With control law: ``f(q, qd, q_des, qd_des, qdd_des, kp, kv, m, l, g)``.
    """
    S = ArmSymbols(program.dof)
    control = any(qty.name.startswith("u_") for qty in program.quantities)
    vectors = ["q", "qd", "q_des", "qd_des", "qdd_des", "kp", "kv"] if control else ["q", "qd", "qdd"]
    vectors += ["m", "l"]
    lines = [f"def _f({', '.join(vectors)}, g):"]
    for name in vectors:
        syms = getattr(S, name)
        lines.append(f"    {', '.join(s.name for s in syms)}, = {name}")
    for k, (s, c) in enumerate(zip(S.s, S.c), start=1):
        lines.append(f"    {s.name} = _sin(q{k}); {c.name} = _cos(q{k})")
    printer = _Printer()
    for qty in program.quantities:
        lines.append(f"    {qty.name} = {printer.doprint(qty.expr)}")
    lines.append(f"    return ({', '.join(o.name for o in program.outputs)},)")
    namespace: dict = {"_sin": math.sin, "_cos": math.cos}
    exec(compile("\n".join(lines), f"<opcount program N={program.dof} {program.variant}>", "exec"), namespace)
    return namespace["_f"]


def _vec(name: str, x, dof: int) -> list[float]:
    return check_vector(name, x, dof)


def inverse_dynamics(arm, q, qd, qdd, form: str = "tree", gravity: float | None = None) -> np.ndarray:
    """Joint torques tau = M(q) qdd + C(q, qd) + G(q) of `arm` from the derived program.

    `form` picks the program: every form computes the correct Newton-Euler torques except
    ``"paper"`` and ``"paper-terms"``, which evaluate the paper's incomplete moment balance
    (wrong for N >= 3). `gravity` overrides the arm's.

    `arm` may also be a general serial `Chain`: its customized spatial program is evaluated
    (`opcount.dynamics.spatial.chain_inverse_dynamics`; `form` and `gravity` do not apply).
    """
    instance("arm", arm, (PlanarArm, Chain))
    if isinstance(arm, Chain):
        if gravity is not None or not isinstance(form, str) or form not in ("tree", "cse", "central", "recursive"):
            raise InvalidInputError("for a Chain, inverse_dynamics takes no gravity override and no paper form, "
                                    f"got form={shown(form)}, gravity={shown(gravity)}")
        return chain_inverse_dynamics(arm, q, qd, qdd)
    n = arm.dof
    f = compile_program(form_program(n, form))
    g = arm.gravity if gravity is None else real("gravity", gravity)
    tau = np.array(
        f(_vec("q", q, n), _vec("qd", qd, n), _vec("qdd", qdd, n), list(arm.masses), list(arm.lengths), g)
    )
    return finite_result("the torques", tau, "masses, lengths, gravity, qd or qdd")


def control_torques(arm, q, qd, q_des, qd_des, qdd_des, kp, kv, form: str = "tree") -> np.ndarray:
    """The model-based control law of Eq. 4 for every joint, from the program of `form`."""
    n = instance("arm", arm, PlanarArm).dof
    f = compile_program(form_program(n, form, control_law=True))
    args = [_vec(k, v, n) for k, v in
            dict(q=q, qd=qd, q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, kp=kp, kv=kv).items()]
    tau = np.array(f(*args, list(arm.masses), list(arm.lengths), arm.gravity))
    return finite_result("the torques", tau, "the arm's masses and lengths, qd, the desired motion or the gains")


def mass_matrix(arm, q) -> np.ndarray:
    """M(q), column j = inverse dynamics with unit acceleration j, no velocity, no gravity."""
    n = instance("arm", arm, PlanarArm).dof
    zeros = np.zeros(n)
    return np.column_stack([inverse_dynamics(arm, q, zeros, np.eye(n)[j], gravity=0.0) for j in range(n)])


def bias_torques(arm, q, qd) -> np.ndarray:
    """C(q, qd) + G(q): inverse dynamics with zero acceleration."""
    instance("arm", arm, PlanarArm)
    return inverse_dynamics(arm, q, qd, np.zeros(arm.dof))
