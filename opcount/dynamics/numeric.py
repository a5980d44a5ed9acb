"""Numeric evaluation of any program from a mapping of input values.

The function is generated from the program's own quantities (one assignment per
quantity), so numbers checked against Pinocchio come from exactly the
expressions that are counted. Unlike `opcount.evaluate.compile_program`, it knows
nothing of a particular arm's symbols: the caller gives every input by symbol.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import lru_cache

import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ..errors import InvalidInputError
from .program import Program

__all__ = ["compile_inputs_function", "evaluate_program"]


class _Printer(PythonCodePrinter):
    def _print_Float(self, expr):
        return repr(float(expr))  # every digit of the double, not sympy's 15

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        if exp == 2:  # x*x, as counted
            b = self._print(base)
            return f"({b})*({b})" if not base.is_Atom else f"{b}*{b}"
        return super()._print_Pow(expr, rational)


def _pyname(k: int) -> str:
    return f"_v{k}"


@lru_cache(maxsize=64)
def compile_inputs_function(program: Program) -> Callable:
    """``f(values) -> tuple of outputs``, `values` a sequence in `program.inputs` order."""
    # Symbols are renamed to _v0, _v1, ...: a symbol name need not be a Python identifier.
    names: dict[sp.Symbol, str] = {s: _pyname(k) for k, s in enumerate(program.inputs)}
    offset = len(names)
    for k, qty in enumerate(program.quantities):
        names[qty.symbol] = _pyname(offset + k)
    printer = _Printer()
    lines = ["def _f(_values):"]
    if program.inputs:
        lines.append(f"    {', '.join(names[s] for s in program.inputs)}, = _values")
    for qty in program.quantities:
        unknown = [s for s in qty.operands if s not in names]
        if unknown:
            raise InvalidInputError(f"quantity {qty.name} uses {unknown[0]}, neither an input nor earlier")
        lines.append(f"    {names[qty.symbol]} = {printer.doprint(qty.expr.xreplace(_renamer(qty, names)))}")
    outs = [names.get(o, repr(o)) for o in program.outputs]
    lines.append(f"    return ({', '.join(outs)},)")
    namespace: dict = {}
    exec(compile("\n".join(lines), f"<opcount program N={program.dof}>", "exec"), namespace)
    return namespace["_f"]


def _renamer(qty, names) -> dict:
    return {s: sp.Symbol(names[s]) for s in qty.operands}


def evaluate_program(program: Program, values: Mapping) -> np.ndarray:
    """Outputs of `program` for input values keyed by symbol or symbol name.

    Every input the quantities use must be given; unused inputs default to NaN
    (so a forgotten one that matters shows up as NaN, never as a silent 0).
    """
    by_name = {(k.name if isinstance(k, sp.Symbol) else str(k)): float(v) for k, v in values.items()}
    vector = [by_name.get(s.name, float("nan")) for s in program.inputs]
    return np.array(compile_inputs_function(program)(vector), dtype=float)
