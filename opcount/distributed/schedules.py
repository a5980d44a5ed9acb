"""Every scheme side by side: latency and period of each form and of the load-balanced
schedules, at one timing model or over a range of hop latencies."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real

import pandas as pd

from ..analysis.analyze import ModelInfo
from ..arguments import flag, items, naming, optional_callable, real
from ..dynamics.programs import PAPER_FORMS
from ..errors import InvalidInputError
from ..model.chain import Chain
from .communication import check_topology
from .loadbalance import balance as run_balance
from .timing import TimingModel, TimingResult, time_form, timing_model
from .workload import Workload, workload

__all__ = ["TimingComparison", "compare_timing", "timing_sweep"]


@dataclass(frozen=True)
class TimingComparison:
    """Latency and period of every scheme for one arm, topology and timing model.

    `arm` is the chain analyzed (its `ModelInfo`), None for the planar arm.
    """

    dof: int
    topology: str
    control_law: bool
    model: TimingModel
    results: tuple[TimingResult, ...]
    notes: tuple[str, ...] = ()
    extra: dict = field(default_factory=dict)  # JSON-ready details (load balancing)
    arm: ModelInfo | None = None

    def is_correct(self, form: str) -> bool:
        """Whether `form` computes the right torques (the paper's balance is exact up to N = 2)."""
        return form not in PAPER_FORMS or self.dof <= 2

    def correct(self) -> tuple[TimingResult, ...]:
        return tuple(r for r in self.results if self.is_correct(r.form))

    def _best(self, metric: str) -> str:
        """The correct scheme(s) with the smallest `metric`, comma-separated when tied
        ('paper-terms' is never eligible: its precomputed terms are not charged)."""
        ok = [r for r in self.correct() if r.form != "paper-terms"]
        low = min(getattr(r, metric) for r in ok)
        return ", ".join(r.form for r in ok if getattr(r, metric) == low)

    @property
    def best_latency(self) -> str:
        return self._best("latency")

    @property
    def best_period(self) -> str:
        return self._best("period")

    def to_pandas(self) -> pd.DataFrame:
        """One row per scheme."""
        rows = [{"form": r.form, **r.summary(), "correct": self.is_correct(r.form)} for r in self.results]
        return pd.DataFrame(rows).astype(object)

    def summary(self) -> dict:
        return {"best_latency": self.best_latency, "best_period": self.best_period}

    def to_dict(self) -> dict:
        m = self.model
        return {
            "dof": self.dof,
            **({"model": self.arm.to_dict()} if self.arm is not None else {}),
            "topology": self.topology,
            "control_law": self.control_law,
            "time_per_unit": m.time_per_unit,
            "hop_latency": m.hop_latency,
            "per_scalar": m.per_scalar,
            "add_cost": m.add_cost,
            "mul_cost": m.mul_cost,
            "forms": [r.to_dict() for r in self.results],
            **self.summary(),
            **self.extra,
            "notes": list(self.notes),
        }


def compare_timing(arm: int | Workload | Chain, model: TimingModel | None = None, topology: str = "chain",
                   forms: Sequence[str] | None = None, control_law: bool = False, balance: bool = True,
                   exact: bool | None = None, time_limit: float = 60.0, progress=None,
                   **chain_options) -> TimingComparison:
    """Time every form in `forms`, plus (if `balance`) the load-balanced schedules for
    period and for latency (`opcount.loadbalance`).

    `arm` is the planar arm's N, a `Chain` (derived with `chain_options`, those of
    `opcount.dynamics.spatial.derive_chain`) or a `Workload`. `forms` defaults to every form
    that applies (the chain forms for a chain). `exact` runs the MILP bound of the load balancer
    (default: for N <= 4), allowed `time_limit` seconds; a bound stopped early is still a valid
    bound. `progress`, if given, wraps the list of schemes to time (a progress bar).
    """
    work = workload(arm, control_law, **chain_options)
    model = timing_model(model)
    check_topology(topology)
    balance, progress = flag("balance", balance), optional_callable("progress", progress)
    exact = None if exact is None else flag("exact", exact)
    time_limit = real("time_limit", time_limit, positive=True)
    forms = work.forms if forms is None else items("forms", forms)
    if not forms:
        raise InvalidInputError("no forms to compare")
    for f in forms:
        work.check_form(f)
    steps = [("form", f) for f in forms] + ([("balance", o) for o in ("period", "latency")] if balance else [])
    results, extra = [], {}
    for kind, name in (progress(steps) if progress else steps):
        if kind == "form":
            results.append(time_form(work, name, model, topology))
            continue
        b = run_balance(work, model, topology, objective=name, exact=exact, time_limit=time_limit)
        results.append(b.timing)
        extra[f"balanced_{name}"] = b.to_dict(include_timing=False)
    notes = list(work.notes)
    if work.dof >= 3 and any(f in PAPER_FORMS for f in forms):
        notes.append("forms 'paper' and 'paper-terms' compute wrong torques for N >= 3; they are timed "
                     "but never named best")
    if "paper-terms" in forms:
        notes.append("'paper-terms' is not charged for its precomputed terms, so its compute times are too low")
    return TimingComparison(work.dof, topology, work.control_law, model, tuple(results), tuple(notes), extra,
                            work.model)


def timing_sweep(arm: int | Workload | Chain, hop_latencies: Sequence[Real], model: TimingModel | None = None,
                 topology: str = "chain", forms: Sequence[str] | None = None, control_law: bool = False,
                 balance: bool = True, progress=None, **chain_options) -> pd.DataFrame:
    """Latency and period of every scheme at each hop latency (long format).

    `arm` as for `compare_timing`. Columns: hop_latency, form, latency, period. `progress`, if
    given, wraps the iterable of hop latencies (a progress bar).
    """
    work = workload(arm, control_law, **chain_options)
    model = timing_model(model)
    check_topology(topology)
    optional_callable("progress", progress)
    values = list(items("hop_latencies", hop_latencies))
    with naming("hop_latencies"):
        for h in values:  # every value checked before the first run
            model.replace(hop_latency=h)
    rows = []
    for h in (progress(values) if progress else values):
        c = compare_timing(work, model.replace(hop_latency=h), topology, forms, balance=balance, exact=False)
        rows += [{"hop_latency": c.model.hop_latency, "form": r.form, "latency": r.latency, "period": r.period}
                 for r in c.results]
    return pd.DataFrame(rows, columns=["hop_latency", "form", "latency", "period"])
