"""`opcount base-parameters`: a chain's base inertial parameters as named combinations, checked numerically."""

from __future__ import annotations

import click

from ..dynamics.base_parameters import base_parameters
from ..table import Table
from .chain_options import chain_from_options, chain_options
from .options import output_options
from .render import emit

__all__ = ["command"]


@click.command("base-parameters")
@chain_options
@output_options
def command(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, fmt, output):
    """Print a chain's base inertial parameters (regrouped, checked against the numeric rank).

    Each base parameter is a named linear combination of the standard ones (Khalil & Kleinfinger's
    regrouping rules); their number must equal the rank of the regressor stacked over random states.
    """
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry,
                                trees="base-parameters")
    if choice is None:
        raise click.UsageError("give a chain: --urdf FILE or --dh FILE.toml")
    if numeric_inertia or symbolic_geometry:
        raise click.UsageError("--numeric-inertia and --symbolic-geometry do not apply to base parameters")
    bp = base_parameters(choice.chain, snap)
    rows = bp.to_rows()
    agree = "agree" if bp.agrees else "DISAGREE"
    notes = (f"{bp.count} base parameters of {len(bp.regressor.columns)} standard; numeric rank of the stacked "
             f"regressor (QR with column pivoting) {bp.numeric.rank}: symbolic and numeric {agree}",
             *bp.notes)
    document = {"model": choice.chain.name, "dof": choice.chain.dof, "standard": len(bp.regressor.columns),
                "count": bp.count, "numeric_rank": bp.numeric.rank, "agrees": bp.agrees, "parameters": rows,
                "notes": list(notes)}
    title = f"opcount base-parameters: {choice.chain.label}"
    emit(Table.from_records(rows, ["parameter", "combination", "column"]), document, fmt, output, None, notes, title)
