"""Where each program input lives, and which scalar carries a value on the wire.

A distributed controller chain has one node per joint. Node j samples its own
joint's state (q_j, qd_j and qdd_j, or with the control law q_j, qd_j and the
desired q_des_j, qd_des_j, qdd_des_j) at the start of every cycle. The arm's
parameters (m_i, l_i, g) and the gains (kp_i, kv_i) are constants configured into
every node once: they are never sent. sin q_j and cos q_j are not sent either:
the angle q_j is, and the receiving node evaluates them (they appear in its
``trig`` column, never in its cost). Every named quantity is sent as itself.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from .newton_euler import ArmSymbols
from .program import Program

__all__ = ["Signals", "ProgramSignals", "STATE_STEMS", "signals_of"]

# Per-joint sampled values, in the order a state message lists them.
STATE_STEMS = ("q", "qd", "qdd", "q_des", "qd_des", "qdd_des")
# A chain's programs add sgn_i (the sign of qd_i, sampled with it, for Coulomb friction).
_ORDER = (*STATE_STEMS, "sgn_")
_CONSTANT_STEMS = ("m", "l", "kp", "kv")


@dataclass(frozen=True)
class Signals:
    """Input bookkeeping for a `dof`-joint chain (node j holds joint j's state)."""

    dof: int

    @cached_property
    def _symbols(self) -> ArmSymbols:
        return ArmSymbols(self.dof)

    @cached_property
    def home(self) -> dict[sp.Symbol, int]:
        """The node (joint index, 1-based) where each sampled input originates."""
        out: dict[sp.Symbol, int] = {}
        for stem in STATE_STEMS:
            for j, sym in enumerate(getattr(self._symbols, stem), start=1):
                out[sym] = j
        return out

    @cached_property
    def constants(self) -> frozenset:
        """Parameters and gains known everywhere: never sent."""
        syms = [self._symbols.g]
        for stem in _CONSTANT_STEMS:
            syms.extend(getattr(self._symbols, stem))
        return frozenset(syms)

    @cached_property
    def _trig_angle(self) -> dict[sp.Symbol, sp.Symbol]:
        S = self._symbols
        out = {}
        for q, s, c in zip(S.q, S.s, S.c):
            out[s] = q
            out[c] = q
        return out

    def wire(self, sym: sp.Symbol) -> sp.Symbol | None:
        """The scalar that carries `sym` between nodes, or None if it is a constant.

        sin/cos of an angle travel as the angle; everything else as itself.
        """
        if sym in self.constants:
            return None
        return self._trig_angle.get(sym, sym)

    def state_order(self, sym: sp.Symbol) -> tuple:
        """A sort key listing wire scalars joint by joint, state before quantities."""
        j = self.home.get(sym)
        if j is None:
            return (1, 0, 0, sym.name)
        stem = sym.name.rstrip("0123456789")
        return (0, j, _ORDER.index(stem), sym.name)


_STATE_NAME = re.compile(r"^(q|qd|qdd|q_des|qd_des|qdd_des|sgn_)([1-9][0-9]*)$")


class ProgramSignals(Signals):
    """`Signals` read off any program's inputs by name: states are q_i, qd_i, qdd_i, q_des_i,
    qd_des_i, qdd_des_i and sgn_i (node i samples them); trig inputs s_i, c_i travel as q_i;
    every other input (inertial parameters, gains, geometry, gravity) is a constant."""

    def __init__(self, program: Program) -> None:
        object.__setattr__(self, "dof", program.dof)
        object.__setattr__(self, "_program", program)

    def __hash__(self) -> int:
        return id(self._program)

    @cached_property
    def home(self) -> dict[sp.Symbol, int]:
        out: dict[sp.Symbol, int] = {}
        for sym in self._program.inputs:
            m = _STATE_NAME.match(sym.name)
            if m and sym not in self._program.trig_inputs:
                out[sym] = int(m.group(2))
        return out

    @cached_property
    def constants(self) -> frozenset:
        p = self._program
        return frozenset(s for s in p.inputs if s not in p.trig_inputs and s not in self.home)

    @cached_property
    def _trig_angle(self) -> dict[sp.Symbol, sp.Symbol]:
        out = {}
        for sym in self._program.trig_inputs:
            out[sym] = sp.Symbol("q" + sym.name[1:], real=True)  # s3, c3 -> q3
        return out


def signals_of(program: Program) -> Signals:
    """The input bookkeeping of `program` (see `ProgramSignals`)."""
    return ProgramSignals(program)
