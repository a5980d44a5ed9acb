"""What the controllers of one arm compute each cycle: the distributed stage's only view of the arm.

A `Workload` holds the correct program (every torque, each quantity once), where its inputs
live (`opcount.dynamics.signals`), its recursive split, and the counts and program of every
form. The planar N-R arm and any serial `Chain` produce one::

    planar dof ──planar_workload──┐
                                  ├──▶ Workload ──▶ plans, timing, load balancing
    Chain ─derive_chain─chain_workload┘

so `opcount.distributed` has one code path for both. The planar arm keeps its own sources
(`Signals(dof)`, `recursive_scheme(dof)`, `controller_counts(dof, ...)`, the paper's forms); a
chain's are read off its program (`signals_of`, `recursive_scheme_of`, `program_counts`), and
only the chain forms (tree, cse, central, recursive) apply to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..analysis.analyze import ModelInfo, model_info
from ..arguments import flag, instance, naming
from ..counting.forms import (
    CHAIN_FORMS,
    FORMS,
    ControllerCount,
    check_chain_form,
    controller_counts,
    form_program,
    program_counts,
)
from ..counting.recursive import RecursiveScheme, recursive_scheme, recursive_scheme_of
from ..dynamics.newton_euler import derive_program
from ..dynamics.program import Program
from ..dynamics.programs import PAPER_FORMS, check_form
from ..dynamics.signals import Signals, signals_of
from ..dynamics.spatial import check_snap, derive_chain
from ..errors import InvalidInputError, shown
from ..model.arm import check_dof
from ..model.chain import Chain, chain_label

__all__ = ["Workload", "planar_workload", "chain_workload", "workload"]


@dataclass(frozen=True, eq=False)  # hashed by identity: plans are cached per workload object
class Workload:
    """The program an arm's controllers share, and everything the distributed stage reads of it.

    Attributes
    ----------
    dof : int
        Joints, one controller K_i each.
    control_law : bool
        Whether the program is the control law of Eq. 4 or the inverse dynamics alone.
    signals : Signals
        Which node samples each input, which scalar carries each value, what is constant.
    model : ModelInfo or None
        The chain and what of it is symbolic; None for the planar arm.
    notes : tuple of str
        The chain's model line and its own notes (empty for the planar arm).
    sign_inputs : frozenset
        The chain's sgn_i inputs (Coulomb friction), counted apart from the cost.
    chain_program : Program or None
        A chain's program; None for the planar arm, whose program (`program`) comes from the
        bounded cache of `derive_program`, so a workload never keeps an earlier N's alive.
    """

    dof: int
    control_law: bool
    signals: Signals
    model: ModelInfo | None = None
    notes: tuple[str, ...] = ()
    sign_inputs: frozenset = field(default=frozenset())
    chain_program: Program | None = None

    @property
    def program(self) -> Program:
        """The correct program: all N torques, every quantity once."""
        if self.chain_program is not None:
            return self.chain_program
        return derive_program(self.dof, "correct", self.control_law)

    @property
    def is_planar(self) -> bool:
        return self.model is None

    @property
    def forms(self) -> tuple[str, ...]:
        """The forms that apply: all of them for the planar arm, `CHAIN_FORMS` for a chain."""
        return FORMS if self.is_planar else CHAIN_FORMS

    @property
    def label(self) -> str:
        """The arm in a title: "3R arm", or the chain's header."""
        return f"{self.dof}R arm" if self.is_planar else self.model.header

    @property
    def name(self) -> str:
        """The arm in a few words (a figure's title): "3R arm", "ur5 (6 joints)"."""
        return f"{self.dof}R arm" if self.is_planar else chain_label(self.model.name, self.dof)

    @property
    def scheme(self) -> RecursiveScheme:
        """The recursive split of `program` (the planar arm's forward steps end at its tip accelerations)."""
        if self.is_planar:
            return recursive_scheme(self.dof, self.control_law)
        cached = self.__dict__.get("_scheme")
        if cached is None:
            cached = self.__dict__["_scheme"] = recursive_scheme_of(self.program, self.control_law)
        return cached

    def check_form(self, form: str) -> str:
        check_form(form)
        if form not in self.forms:
            check_chain_form(form)  # the one message for a planar-only form asked of a chain
        return form

    def form_program(self, form: str) -> Program:
        """The program the controllers of `form` evaluate (the paper's forms: its incomplete balance)."""
        self.check_form(form)
        if self.is_planar and form in PAPER_FORMS:
            return form_program(self.dof, form, self.control_law)
        return self.program

    def controller_counts(self, form: str) -> list[ControllerCount]:
        """Counts of every controller of `form` (one "central" count for the central form)."""
        self.check_form(form)
        if self.is_planar:
            return controller_counts(self.dof, form, self.control_law)
        return program_counts(self.program, form, self.sign_inputs)


def planar_workload(dof: int, control_law: bool = False) -> Workload:
    """The planar `dof`-R arm's workload (its correct Newton-Euler program)."""
    with naming("dof"):
        dof = check_dof(dof)
    return _planar_workload(dof, flag("control_law", control_law))


@lru_cache(maxsize=16)
def _planar_workload(dof: int, control_law: bool) -> Workload:
    return Workload(dof, control_law, Signals(dof))


def chain_workload(chain: Chain, control_law: bool = False, *, numeric_inertia: bool = False,
                   symbolic_geometry: bool = False, snap: float = 1e-9) -> Workload:
    """A serial chain's workload: its customized spatial Newton-Euler program
    (`opcount.dynamics.spatial.derive_chain`, same keywords)."""
    instance("chain", chain, Chain)
    return _chain_workload(chain, flag("control_law", control_law), flag("numeric_inertia", numeric_inertia),
                           flag("symbolic_geometry", symbolic_geometry), check_snap(snap))


@lru_cache(maxsize=16)
def _chain_workload(chain: Chain, control_law: bool, numeric_inertia: bool, symbolic_geometry: bool,
                    snap: float) -> Workload:
    d = derive_chain(chain, control_law=control_law, numeric_inertia=numeric_inertia,
                     symbolic_geometry=symbolic_geometry, snap=snap)
    info = model_info(chain, numeric_inertia, symbolic_geometry, snap, d.max_snap)
    return Workload(chain.dof, bool(control_law), signals_of(d.program), info,
                    (f"model: {info.header}", *chain.notes), d.sign_inputs, d.program)


def workload(arm, control_law: bool = False, **chain_options) -> Workload:
    """`arm` as a `Workload`: an int is the planar arm's N, a `Chain` is derived with
    `chain_options` (see `chain_workload`), a `Workload` is returned as it is (it fixes its
    control law: asking for the control law of an inverse-dynamics workload is an error)."""
    control_law = flag("control_law", control_law)
    if isinstance(arm, Workload):
        if chain_options:
            raise InvalidInputError("derivation options apply to a Chain, not to a derived workload")
        if control_law and not arm.control_law:
            raise InvalidInputError("this workload is the inverse dynamics; derive it with control_law=True")
        return arm
    if isinstance(arm, Chain):
        return chain_workload(arm, control_law, **chain_options)
    if chain_options:
        raise InvalidInputError("numeric_inertia, symbolic_geometry and snap apply to a Chain, not the planar arm")
    if isinstance(arm, (bool, np.bool_)) or not isinstance(arm, (int, np.integer)):
        raise InvalidInputError(f"arm must be the planar arm's N (a whole number), a Chain or a Workload, "
                                f"got {shown(arm)}")
    with naming("arm"):
        return planar_workload(check_dof(arm), control_law)
