"""C99 printing of the derived quantities, for the generated controllers.

`ArmCPrinter` is SymPy's `C99CodePrinter` with the arm's input symbols mapped to
the C API (as PyDy's printer maps ``q1`` to ``q[0]``)::

    q1, qd1, q_des1, qd_des1, qdd_des1  ->  in->q[0], in->qd[0], ...   (struct inputs)
    q1, qd1, qdd1                       ->  q[0], qd[0], qdd[0]         (array inputs)
    m1, l1, g                           ->  p->m[0], p->l[0], p->g
    kp1, kv1                            ->  k->kp[0], k->kv[0]
    s1, c1                              ->  s1, c1  (locals set once by sin/cos)

A chain's program (`opcount.dynamics.spatial`) adds its parameter symbols: pass
``parameters`` (e.g. `chain_parameter_names`) and ``m_2, XX_2, fv_2, g_y`` print
as ``p->m[1], p->XX[1], p->fv[1], p->g[1]``; ``sgn_i`` stays a local (set from qd).

Named quantities (``a2x``, ``omega_2``) print as themselves: they are the C
locals of the generated function. Printing never changes the operation count:
``x**k`` prints as ``x*x*...*x`` (k - 1 multiplications, never ``pow``), numbers
print as double literals (one factor, as `opcount.counting` charges them), and
a power of a compound base, which would have to repeat the base, is refused.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import lru_cache
from types import MappingProxyType

import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..dynamics.newton_euler import ArmSymbols
from ..errors import InvalidInputError
from ..model.arm import check_dof

__all__ = ["ArmCPrinter", "INPUT_STYLES", "c_double", "chain_parameter_names", "parameter_fields"]

#: How the state reaches the function: an ``opc_inputs *in`` (control) or arrays (inverse dynamics).
INPUT_STYLES = ("struct", "arrays")


def c_double(value: sp.Expr | float) -> str:
    """A finite number as a C double literal that reads back to the same double."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"constant {value!r} is not a number") from None
    if x != x or x in (float("inf"), float("-inf")):
        # Shortened: a baked 1e616 has 617 digits.
        raise InvalidInputError(f"constant {sp.Float(value, 3) if isinstance(value, sp.Rational) else value} "
                                "does not fit a C double")
    text = repr(x)
    return text if any(ch in text for ch in ".en") else text + ".0"


@lru_cache(maxsize=16)
def _input_names(dof: int, inputs: str) -> Mapping[sp.Symbol, str]:
    """The C name of every input symbol; shared, since the recursive form makes a printer per step."""
    S = ArmSymbols(dof)
    # Each ArmSymbols property builds a fresh tuple: take each vector once, not once per joint.
    m, l, kp, kv, q, qd, qdd = S.m, S.l, S.kp, S.kv, S.q, S.qd, S.qdd
    setpoints = [(stem, getattr(S, stem)) for stem in ("q_des", "qd_des", "qdd_des")]
    names: dict[sp.Symbol, str] = {S.g: "p->g"}
    state = "in->" if inputs == "struct" else ""
    for k in range(dof):
        names[m[k]] = f"p->m[{k}]"
        names[l[k]] = f"p->l[{k}]"
        names[kp[k]] = f"k->kp[{k}]"
        names[kv[k]] = f"k->kv[{k}]"
        names[q[k]] = f"{state}q[{k}]"
        names[qd[k]] = f"{state}qd[{k}]"
        names[qdd[k]] = f"qdd[{k}]"
        for stem, vec in setpoints:
            names[vec[k]] = f"in->{stem}[{k}]"
    return MappingProxyType(names)


def chain_parameter_names(symbols) -> dict[sp.Symbol, str]:
    """The struct field of each chain parameter symbol: ``stem_i`` -> ``p->stem[i-1]``, ``g_x`` -> ``p->g[0]``."""
    out = {}
    for sym in symbols:
        stem, _, idx = sym.name.rpartition("_")
        if stem == "g" and idx in ("x", "y", "z"):
            out[sym] = f"p->g[{'xyz'.index(idx)}]"
        elif stem and idx.isdigit() and int(idx) >= 1:
            out[sym] = f"p->{stem}[{int(idx) - 1}]"
        else:
            raise InvalidInputError(f"no C field for parameter {sym}")
    return out


_FIELD_NOTES = {
    "m": "mass of link i+1 (kg)",
    "mx": "first moment m*c_x of link i+1 in its joint frame (kg m)",
    "my": "first moment m*c_y (kg m)",
    "mz": "first moment m*c_z (kg m)",
    "XX": "inertia of link i+1 about its joint frame's origin, xx (kg m^2)",
    "XY": "inertia tensor entry I_xy = -sum m x y about the origin, as URDF ixy (kg m^2)",
    "XZ": "inertia tensor entry I_xz about the origin (kg m^2)",
    "YY": "inertia about the origin, yy (kg m^2)",
    "YZ": "inertia tensor entry I_yz about the origin (kg m^2)",
    "ZZ": "inertia about the origin, zz (kg m^2)",
    "fv": "viscous friction of joint i+1 (N m s/rad; N s/m if prismatic); unused for joints without",
    "fc": "Coulomb friction of joint i+1 (N m; N if prismatic); unused for joints without",
    "Ia": "armature (rotor inertia) of joint i+1 (kg m^2; kg if prismatic); unused for joints without",
    "px": "placement of joint i+1 in frame i, x (m)",
    "py": "placement of joint i+1 in frame i, y (m)",
    "pz": "placement of joint i+1 in frame i, z (m)",
    "g": "gravity vector in the base frame (m/s^2)",
}
_ORDER = list(_FIELD_NOTES)


def parameter_fields(symbols: Iterable[sp.Symbol]) -> tuple[tuple[str, str], ...]:
    """The opc_arm_params fields (C declaration, comment) holding `symbols`."""
    stems = {s.name.rpartition("_")[0] for s in symbols}
    fields = tuple((f"double {stem}[3];" if stem == "g" else f"double {stem}[OPC_DOF];", _FIELD_NOTES[stem])
                   for stem in _ORDER if stem in stems)
    # C forbids an empty struct: a baked model keeps one unused member for a stable API.
    return fields or (("char unused;", "every parameter is baked in"),)


class ArmCPrinter(C99CodePrinter):
    """C99 printer for the arm program of `dof` joints.

    Parameters
    ----------
    dof : int
        Number of joints; fixes which symbols are inputs.
    inputs : {"struct", "arrays"}
        ``"struct"`` reads q, qd and the set-points from ``in->``; ``"arrays"``
        reads ``q[k]``, ``qd[k]``, ``qdd[k]`` (the inverse-dynamics signature).
    parameters : mapping of Symbol to str, optional
        More symbols and their C names (a chain's parameters, `chain_parameter_names`).
    """

    def __init__(self, dof: int, inputs: str = "struct", settings: Mapping | None = None,
                 parameters: Mapping[sp.Symbol, str] | None = None) -> None:
        super().__init__(dict(settings or {}))
        if not isinstance(inputs, str) or inputs not in INPUT_STYLES:
            raise InvalidInputError(f"inputs must be one of {INPUT_STYLES}, got {inputs!r}")
        self._names = _input_names(check_dof(dof), inputs)
        if parameters:
            self._names = {**self._names, **parameters}

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self._names.get(expr, expr.name)

    def _as_ordered_terms(self, expr, order=None):
        # Readability only: "p1x - cent_1" rather than "-cent_1 + p1x" (same count).
        terms = super()._as_ordered_terms(expr, order=order)
        return sorted(terms, key=lambda term: term.could_extract_minus_sign())

    def _print_Pow(self, expr: sp.Pow) -> str:
        base, exp = expr.args
        if exp == -1 and base.is_Symbol:  # 1 / D_i of the forward dynamics: one division, as counted
            return f"1.0 / {self._print(base)}"
        if not (exp.is_Integer and exp > 0):
            raise InvalidInputError(f"cannot print {expr}: only positive integer powers and 1/x are emitted")
        if not base.is_Symbol:
            # (a + b)*(a + b) would evaluate the base twice and break the count.
            raise InvalidInputError(f"cannot print {expr}: power of a compound base")
        return "*".join([self._print(base)] * int(exp))

    def doprint(self, expr, assign_to=None):
        # Non-integer rationals (baked parameters) print as plain double factors, "9.81*c1".
        expr = sp.sympify(expr)
        numbers = {r: sp.Float(float(r)) for r in expr.atoms(sp.Rational) if not r.is_Integer}
        return super().doprint(expr.xreplace(numbers) if numbers else expr, assign_to)

    def _print_Float(self, expr: sp.Float) -> str:
        return c_double(expr)

    def _print_Rational(self, expr: sp.Rational) -> str:
        # 1.0/3.0 would be a division the count does not charge: fold to one literal.
        return c_double(expr)

    def _print_Integer(self, expr: sp.Integer) -> str:
        return c_double(expr)

    def statement(self, name: str, expr: sp.Expr) -> str:
        """``const double name = expr;``"""
        return f"const double {name} = {self.doprint(expr)};"
