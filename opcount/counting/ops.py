"""Operation counting conventions and exact counts over a program.

Conventions (the paper's, made explicit):

* every binary + or - is one addition: an n-term sum costs n-1;
* every binary * is one multiplication: an n-factor product costs n-1, a numeric
  coefficient other than +-1 is one more factor;
* x**k (k a positive integer) costs k-1 multiplications, so a square costs one;
* x**-k costs one division (plus k-1 multiplications);
* unary minus is free;
* sin and cos of joint angles are inputs s_i, c_i, each evaluated once per
  controller that needs it; they are reported in their own column, never in the cost.

Counts are exact Python integers. Inlined trees grow exponentially in N, so tree
counts are propagated over the named quantities (count(x) = own ops + sum over
operand occurrences of count(operand)), never by expanding the tree.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from numbers import Real

import sympy as sp

from ..arguments import instance, text, whole
from ..dynamics.program import Program, Quantity
from ..errors import InvalidInputError, shown

__all__ = [
    "OpCount",
    "ControllerCount",
    "count_ops",
    "own_ops",
    "tree_counts",
    "dag_count",
    "occurrences",
    "weighted_cost",
]


@dataclass(frozen=True)
class OpCount:
    """Additions, multiplications and divisions (trig is tracked by the caller)."""

    adds: int = 0
    mults: int = 0
    divs: int = 0

    def __post_init__(self) -> None:
        # Built in every counting loop: plain ints >= 0 pass at the cost of three type tests.
        if type(self.adds) is int and type(self.mults) is int and type(self.divs) is int \
                and self.adds >= 0 and self.mults >= 0 and self.divs >= 0:
            return
        for name in ("adds", "mults", "divs"):  # numpy integers become ints; anything else is refused
            object.__setattr__(self, name, whole(f"OpCount {name}", getattr(self, name), minimum=0))

    def __add__(self, other: OpCount) -> OpCount:
        if not isinstance(other, OpCount):
            raise InvalidInputError(f"an OpCount adds only to an OpCount, got {type(other).__name__} {shown(other)}")
        return OpCount(self.adds + other.adds, self.mults + other.mults, self.divs + other.divs)

    def __mul__(self, k: int) -> OpCount:
        k = whole("OpCount multiplier k", k, minimum=0)  # counts stay exact ints
        return OpCount(self.adds * k, self.mults * k, self.divs * k)

    __rmul__ = __mul__

    @property
    def arith(self) -> int:
        """N_Arith: every arithmetic operation, unweighted."""
        return self.adds + self.mults + self.divs

    def cost(self, add_cost: Real = 1, mul_cost: Real = 4) -> Real:
        """Weighted cost; a division is priced as a multiplication (weights as `analyze` takes them)."""
        if type(add_cost) not in (int, float) or type(mul_cost) not in (int, float):  # the usual ones pass
            add_cost = _weight("add_cost", add_cost)
            mul_cost = _weight("mul_cost", mul_cost)
        return weighted_cost(self.adds, add_cost) + weighted_cost(self.mults + self.divs, mul_cost)


def weighted_cost(count: int, weight: Real) -> Real:
    """count * weight, exact for integer or rational weights."""
    if isinstance(weight, float) and weight.is_integer():
        return count * int(weight)
    if isinstance(weight, float):
        return float(count * Fraction(weight))
    return count * weight


def _weight(name: str, value) -> Real:
    # Exact weights (int, Fraction) stay exact; anything that is not a real number is refused.
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InvalidInputError(f"{name} must be a number, got {shown(value)}")
    return value


@dataclass(frozen=True)
class ControllerCount:
    """Operations of one controller under a form."""

    label: str  # "1".."N", or "central"
    ops: OpCount
    trig: int  # distinct sin/cos evaluations
    sign: int = 0  # distinct sign(qd_i) inputs (Coulomb friction), free like trig

    def __post_init__(self) -> None:
        text("ControllerCount label", self.label)
        instance("ControllerCount ops", self.ops, OpCount)
        object.__setattr__(self, "trig", whole("ControllerCount trig", self.trig, minimum=0))
        object.__setattr__(self, "sign", whole("ControllerCount sign", self.sign, minimum=0))



ZERO = OpCount()


def count_ops(expr: sp.Expr) -> OpCount:
    """Operations of one expression tree as written (no inlining of its symbols)."""
    if expr.is_Atom:
        return ZERO
    if expr.is_Add:
        total = OpCount(adds=len(expr.args) - 1)
        for arg in expr.args:
            total = total + count_ops(arg)
        return total
    if expr.is_Mul:
        coeff, factors = expr.as_coeff_mul()
        extra = 0 if abs(coeff) == 1 else 1
        total = OpCount(mults=len(factors) - 1 + extra)
        for arg in factors:
            total = total + count_ops(arg)
        return total
    if expr.is_Pow:
        base, exp = expr.args
        if exp.is_Integer and exp > 0:
            return OpCount(mults=int(exp) - 1) + count_ops(base)
        if exp.is_Integer and exp < 0:
            return OpCount(mults=int(-exp) - 1, divs=1) + count_ops(base)
        raise ValueError(f"unsupported power in {expr}")
    if isinstance(expr, (sp.sin, sp.cos)):
        return count_ops(expr.args[0])
    raise ValueError(f"unsupported operation {type(expr).__name__} in {expr}")


def own_ops(qty: Quantity) -> OpCount:
    """Operations of `qty.expr` itself, operands not inlined; cached on the quantity, which is
    immutable, as a cached_property would be (the program stage knows nothing of counting)."""
    cached = qty.__dict__.get("_own_ops")
    if cached is None:
        cached = count_ops(qty.expr)
        qty.__dict__["_own_ops"] = cached
    return cached


def tree_counts(program: Program, free: Iterable[sp.Symbol] = ()) -> dict[sp.Symbol, OpCount]:
    """Inlined-tree count of every quantity; quantities in `free` count as zero
    (the paper's "already available" terms)."""
    free = set(free)
    counts: dict[sp.Symbol, OpCount] = {}
    for qty in program.quantities:
        if qty.symbol in free:
            counts[qty.symbol] = ZERO
            continue
        total = own_ops(qty)
        for sym, times in qty.operands.items():
            if sym in counts:
                total = total + counts[sym] * times
        counts[qty.symbol] = total
    return counts


def dag_count(quantities: Iterable[Quantity]) -> OpCount:
    """Each quantity computed once: the sum of their own operations."""
    adds = mults = divs = 0
    for qty in quantities:
        own = own_ops(qty)
        adds += own.adds
        mults += own.mults
        divs += own.divs
    return OpCount(adds, mults, divs)


def occurrences(program: Program, root: sp.Symbol) -> Mapping[sp.Symbol, int]:
    """How many times each quantity appears in the inlined tree of `root`."""
    times: dict[sp.Symbol, int] = {root: 1}
    for qty in reversed(program.ancestors([root])):
        k = times.get(qty.symbol, 0)
        if not k:
            continue
        for sym, mult in qty.operands.items():
            if sym in program.by_symbol:
                times[sym] = times.get(sym, 0) + k * mult
    return times
