"""Figures of a sweep: operations and cost against N with fitted models (the paper's Fig. 3,
done right), and the distribution effectiveness eta_d against N.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, never through
pyplot, so importing this module changes no global matplotlib state. Files are PNG, SVG or
PDF, chosen by the suffix, and written atomically (`opcount.figures`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..analysis.costfit import FitComparison
from ..analysis.sweep import QUANTITIES, SweepResult, format_dofs
from ..arguments import flag, instance, items
from ..errors import InvalidInputError, shown
from .figure import (
    PLOT_FORMATS,
    check_plot_path,
    coincidence_label,
    legend_outside,
    mark_coincident,
    new_figure,
    save_figure,
)

__all__ = ["PLOT_FORMATS", "check_plot_path", "figure_counts", "figure_eta", "save_figure"]

_AXES = {
    "n_arith": ("N_Arith (operations per control cycle)", "Arithmetic operations, all controllers"),
    "cost": ("C_Tc (cost units)", "Computational cost, all controllers"),
}
_PANEL = {"n_arith": "operations", "cost": "cost", "eta_d": "eta_d"}
_X_LABEL = "N (degrees of freedom)"
_MODEL_STYLE = {"polynomial": "--", "exponential": ":"}


def _colours(forms: Sequence[str]) -> dict[str, str]:
    return {f: f"C{k % 10}" for k, f in enumerate(forms)}


def figure_counts(result: SweepResult, fits: Sequence[FitComparison] = (), log: bool = True,
                  quantities: Sequence[str] = ("n_arith", "cost")) -> Figure:
    """Operations (left) and cost (right) against N, one colour per form, with fitted curves.

    Parameters
    ----------
    result : SweepResult
    fits : sequence of FitComparison
        Each is drawn on the panel of its quantity in its form's colour: dashed for
        the polynomial, dotted for the exponential; held-out N are hollow markers.
        Forms whose counts coincide (as ``central`` and ``recursive`` do) are drawn dashed
        over each other and named "identical to X" in the legend, which sits right of the axes.
    log : bool
        Logarithmic y axes (the default: the forms' counts span decades; non-positive model
        values are not drawn); False for linear axes.
    quantities : sequence of str
        Which panels, from ``"n_arith"`` and ``"cost"``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    instance("result", result, SweepResult, "from opcount.sweep")
    fits = items("fits", fits)
    if not all(isinstance(c, FitComparison) for c in fits):
        raise InvalidInputError(f"fits must be FitComparison objects (from opcount.fit_sweep), got {shown(fits)}")
    log = flag("log", log)
    for q in items("quantities", quantities):
        if not isinstance(q, str) or q not in QUANTITIES:
            raise InvalidInputError(f"unknown quantity {q!r}; choose from {', '.join(QUANTITIES)}")
    fig = new_figure(6.4 * len(quantities) + 2.4, 4.8, layout="constrained")
    colours = _colours(result.forms)
    grid = np.linspace(min(result.dofs), max(result.dofs), 200)
    axes = fig.subplots(1, len(quantities), squeeze=False)[0]
    notes: dict[str, dict[str, str]] = {}
    for ax, quantity in zip(axes, quantities, strict=True):
        ylabel, title = _AXES[quantity]
        for form in result.forms:
            dofs, values = result.values(form, quantity)
            held = {n for c in fits if c.label == form and c.quantity == quantity for n in c.holdout_dofs}
            seen = [(n, float(v)) for n, v in zip(dofs, values, strict=True) if n not in held]
            unseen = [(n, float(v)) for n, v in zip(dofs, values, strict=True) if n in held]
            if seen:
                ax.plot(*zip(*seen, strict=True), "o-", color=colours[form], label=f"{form} (counted)")
            if unseen:
                ax.plot(*zip(*unseen, strict=True), "o", mfc="none", color=colours[form],
                        label=f"{form} (counted, held out)")
        for c in fits:
            if c.quantity != quantity or c.label not in colours:
                continue
            lo, hi = min(c.fit_dofs), max(c.fit_dofs)
            for m in c.models:
                y = m.predict(grid)
                if log:
                    y = np.where(y > 0, y, np.nan)
                ax.plot(grid, y, _MODEL_STYLE.get(m.kind, "-."), color=colours[c.label],
                        label=f"{c.label} {m.name} fit on N={lo}..{hi}")
        form_of = {f"{f} (counted)": f for f in result.forms}  # fitted curves and held-out points do not count
        notes[quantity] = {form_of[f]: form_of[o] for f, o in mark_coincident(ax, labels=form_of).items()}
        if log:
            ax.set_yscale("log")
            counted = [float(v) for f in result.forms for v in result.values(f, quantity)[1] if float(v) > 0]
            if counted:  # a fitted curve that dives below the counts does not stretch the axis
                ax.set_ylim(bottom=max(ax.get_ylim()[0], min(counted) / 3))
        ax.set_xlabel(_X_LABEL)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # N is a whole number: no 2.5 on the axis
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, which="both" if log else "major", alpha=0.3)
    named = {_PANEL[q]: notes[q] for q in quantities}
    legend_outside(fig, _legend_handles(result.forms, colours, fits, named))
    fig.suptitle(f"Operations and cost per control cycle against N "
                 f"(cost = {result.add_cost}*adds + {result.mul_cost}*mults)"
                 + ("" if log else ", linear scale"))
    return fig


def _form_handle(form: str, colour: str, notes: dict[str, dict[str, str]]) -> Line2D:
    """A form's legend entry; dashed with a hollow marker if it lies on another form's line."""
    label = coincidence_label(form, notes)
    if label == form:
        return Line2D([], [], color=colour, marker="o", label=form)
    return Line2D([], [], color=colour, marker="o", mfc="none", ms=9, mew=1.4, ls=(0, (5, 4)), lw=1.5, label=label)


def _legend_handles(forms, colours, fits, notes) -> list[Line2D]:
    """One entry per form (its colour) and one per marker or line style in use: short even for many forms."""
    handles = [_form_handle(f, colours[f], notes) for f in forms]
    if any(c.holdout_dofs for c in fits):
        handles.append(Line2D([], [], color="black", marker="o", ls="", label="counted, fit set"))
        handles.append(Line2D([], [], color="black", marker="o", mfc="none", ls="", label="counted, held out"))
    named: dict[str, str] = {}
    for c in fits:
        for m in c.models:
            named.setdefault(m.name, m.kind)
    for c in fits[:1]:
        span = f"N={format_dofs(c.fit_dofs)}"
        for name, kind in named.items():
            handles.append(Line2D([], [], color="black", ls=_MODEL_STYLE.get(kind, "-."),
                                  label=f"{name} fitted on {span}"))
    return handles


def figure_eta(result: SweepResult) -> Figure:
    """eta_d = (C_Tc / N) / max_i C_Ti against N, one line per form (1 is an even split)."""
    instance("result", result, SweepResult, "from opcount.sweep")
    fig = new_figure(8.6, 4.8, layout="constrained")
    ax = fig.add_subplot()
    colours = _colours(result.forms)
    for form in result.forms:
        dofs, eta = result.values(form, "eta_d")
        ax.plot(dofs, eta, "o-", color=colours[form], label=form)
    notes = {"eta_d": mark_coincident(ax)}
    ideal = ax.axhline(1.0, color="grey", lw=0.8, ls="--", label="ideal (even split)")
    ax.set_xlabel(_X_LABEL)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("η_d = (C_Tc/N) / max C_Ti (dimensionless)")
    ax.set_ylim(0, 1.05)
    ax.set_title("Distribution effectiveness against N (Eq. 6; Table 2 is 'paper', N=2..6)")
    ax.grid(True, alpha=0.3)
    legend_outside(fig, [_form_handle(f, colours[f], notes) for f in result.forms] + [ideal])
    return fig
