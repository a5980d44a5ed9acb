"""`opcount messages`: what crosses each link in each sweep of one control cycle."""

from __future__ import annotations

import click

from ..counting.forms import FORMS
from ..distributed.messages import SWEEPS, message_list
from .chain_options import chain_from_options, chain_options
from .options import DEFAULT_DOF, dof_option, output_options
from .render import emit

__all__ = ["command"]


@click.command("messages")
@dof_option()
@click.option("--form", type=click.Choice(list(FORMS)), default="recursive", show_default=True,
              help="Which scheme's messages (see README, Forms).")
@click.option("--topology", type=click.Choice(["chain", "bus"]), default="chain", show_default=True,
              help="Controller network: neighbour links along the chain, or one shared bus.")
@click.option("--control-law", is_flag=True, help="Messages of the control law of Eq. 4, not the dynamics alone.")
@chain_options
@output_options
def command(dof, form, topology, control_law, urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry,
            fmt, output):
    """List every message of one control cycle: link, direction, sweep, scalars and what they carry.

    The recursive split (the default) sends, per link, one message towards the tip in the
    forward sweep and one towards the base in the backward sweep; `opcount derive --program`
    says what each carried quantity is.
    """
    from ..distributed.workload import workload

    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, trees="messages")
    if choice is not None and dof is not None:
        raise click.UsageError("--dof does not apply with --urdf/--dh (the file fixes N)")
    if choice is None:
        n = DEFAULT_DOF if dof is None else dof
        work, header = workload(n, control_law), f"{n}R planar arm"
    else:
        work, header = workload(choice.chain, control_law, **choice.analysis_options), choice.chain.label
    if form not in work.forms:
        raise click.BadParameter(f"form {form!r} does not apply to {header}; choose from {', '.join(work.forms)}",
                                 param_hint="'--form'")
    result = message_list(work, form, topology, control_law, header)
    summary = dict(result.summary())
    for name in dict.fromkeys(r["sweep"] for r in result.rows()):
        summary[f"sweep {name}"] = SWEEPS[name]
    title = f"opcount messages: {header}, form '{form}' on a {topology}, one control cycle"
    emit(result.to_table(), result.to_dict(), fmt, output, summary, (), title,
         narrow=["order", "link", "direction", "sweep", "scalars", "carries"])
