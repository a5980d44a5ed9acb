"""A straight-line program of named quantities.

Each `Quantity` is one small SymPy expression of inputs and earlier quantities,
tagged with the link it belongs to. Inlining a quantity (substituting every
operand by its own expression, recursively) gives the full expression tree a
paper would print; nothing here needs to build that tree, but `inline` can for
small programs.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import sympy as sp

__all__ = ["Quantity", "Program"]


@dataclass(frozen=True)
class Quantity:
    """One named intermediate value: ``symbol = expr``."""

    symbol: sp.Symbol
    expr: sp.Expr
    link: int
    description: str = ""

    @property
    def name(self) -> str:
        return self.symbol.name

    @cached_property
    def operands(self) -> Counter:
        """How often each symbol occurs as a leaf of `expr` (its tree multiplicity)."""
        counts: Counter = Counter()
        stack = [self.expr]
        while stack:  # plain walk: sympy's generic traversal is the slow part of deriving
            node = stack.pop()
            if node.is_Symbol:
                counts[node] += 1
            elif not node.is_Atom:
                stack.extend(node.args)
        return counts


@dataclass(frozen=True)
class Program:
    """Quantities in evaluation order plus the symbols that are the joint torques.

    Attributes
    ----------
    dof : int
    variant : str
        ``"correct"`` Newton-Euler or the paper's ``"paper"`` moment balance.
    inputs : tuple of Symbol
        Everything a quantity may use that is not itself a quantity.
    quantities : tuple of Quantity
        Topologically ordered: every operand is an input or an earlier quantity.
    outputs : tuple of Symbol
        ``outputs[i-1]`` is tau_i.
    trig_inputs : frozenset of Symbol
        The sines and cosines among the inputs.
    parents : tuple of int, optional
        The link each link hangs from (1-based, 0 the base), as the model's tree: the topology
        a split of the program follows. Default the serial chain ``(0, 1, ..., dof-1)``.
    """

    dof: int
    variant: str
    inputs: tuple[sp.Symbol, ...]
    quantities: tuple[Quantity, ...]
    outputs: tuple[sp.Symbol, ...]
    trig_inputs: frozenset = field(default_factory=frozenset)
    parents: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.parents is None:
            object.__setattr__(self, "parents", tuple(range(self.dof)))

    @cached_property
    def by_symbol(self) -> Mapping[sp.Symbol, Quantity]:
        return {qty.symbol: qty for qty in self.quantities}

    @cached_property
    def by_name(self) -> Mapping[str, Quantity]:
        return {qty.name: qty for qty in self.quantities}

    def __getitem__(self, name: str) -> Quantity:
        return self.by_name[name]

    @cached_property
    def _index(self) -> Mapping[sp.Symbol, int]:
        return {qty.symbol: k for k, qty in enumerate(self.quantities)}

    @cached_property
    def _deps(self) -> tuple[tuple[int, ...], ...]:
        """Per quantity, the indices of the quantities it uses directly."""
        index = self._index
        return tuple(tuple(index[s] for s in qty.operands if s in index) for qty in self.quantities)

    @cached_property
    def _leaves(self) -> tuple[frozenset, ...]:
        """Per quantity, the inputs it uses directly."""
        return tuple(frozenset(s for s in qty.operands if s not in self.by_symbol) for qty in self.quantities)

    @cached_property
    def _ancestor_masks(self) -> tuple[int, ...]:
        """Bit k of entry j is set when quantity k is quantity j or one of its ancestors."""
        masks: list[int] = []
        for k, deps in enumerate(self._deps):
            mask = 1 << k
            for d in deps:
                mask |= masks[d]
            masks.append(mask)
        return tuple(masks)

    def _ancestor_indices(self, roots: Iterable[sp.Symbol]) -> list[int]:
        mask = 0
        for r in roots:
            k = self._index.get(r)
            if k is not None:
                mask |= self._ancestor_masks[k]
        return [k for k, bit in enumerate(reversed(bin(mask)[2:])) if bit == "1"]

    def ancestors(self, roots: Iterable[sp.Symbol]) -> list[Quantity]:
        """The quantities `roots` depend on (roots included), in evaluation order."""
        return [self.quantities[k] for k in self._ancestor_indices(roots)]

    def input_leaves(self, roots: Iterable[sp.Symbol]) -> set[sp.Symbol]:
        """Inputs used by `roots` and their ancestors."""
        roots = list(roots)
        leaves = {r for r in roots if r not in self.by_symbol}
        for k in self._ancestor_indices(roots):
            leaves |= self._leaves[k]
        return leaves

    def inline(self, expr: sp.Expr) -> sp.Expr:
        """Substitute quantities by their expressions until only inputs remain.

        Exponential in N for the torques: meant for small arms (printing, tests).
        """
        expr = sp.sympify(expr)
        memo: dict[sp.Symbol, sp.Expr] = {}
        # Only what `expr` depends on: inlining every quantity would cost the whole torques each time.
        for qty in self.ancestors(s for s in expr.free_symbols if s in self.by_symbol):
            memo[qty.symbol] = qty.expr.xreplace(memo)
        return expr.xreplace(memo)
