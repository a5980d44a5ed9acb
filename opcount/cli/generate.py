"""`opcount generate`: per-joint C controllers, a central controller and their messages."""

from __future__ import annotations

import shlex

import click

from ..codegen.perjoint import GENERATED_FORMS, NOT_GENERATED, check_output_folder, generate, write_generated
from .chain_options import chain_from_options, chain_options
from .options import arm_from_options, arm_options, cost_options, dof_option, resolve_dof
from .render import emit, note, track

__all__ = ["command"]

#: The forms this command writes ('recursive': opcount.recursive_codegen).
FORMS = (*GENERATED_FORMS, "recursive")


class _FormChoice(click.Choice):
    """Only the generated forms; an analyzer-only form is refused with the reason, not just "invalid"."""

    def convert(self, value, param, ctx):
        if value in NOT_GENERATED:
            self.fail(NOT_GENERATED[value], param, ctx)
        return super().convert(value, param, ctx)


@click.command("generate")
@dof_option(required=False)
@click.option("--out", "out", type=str, required=True,
              help="Folder to write: new, or empty (with --force: one holding an earlier generation).")
@click.option("--form", "form", type=_FormChoice(FORMS), default="cse", show_default=True,
              help="What each controller evaluates (see README, Generated C).")
@arm_options
@click.option("--bake-params", is_flag=True,
              help="Fold the numbers into the code as constants: the planar arm's masses, lengths and g; "
                   "with --urdf/--dh the file's inertial, friction and armature values (zeros exploited).")
@click.option("--force", is_flag=True,
              help="Fill an existing, non-empty folder: overwrite only files opcount wrote, refuse any other.")
@cost_options
@chain_options
def command(dof, out, form, masses, lengths, gravity, params, bake_params, force, add_cost, mul_cost,
            urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry):
    """Write C99 controllers: joint_<i>.c per joint (Eq. 4), central.c, messages, header, Makefile.

    Forms: 'cse' (correct dynamics, each quantity once), 'paper' (the paper's balance,
    wrong for N >= 3) or 'recursive' (a forward and a backward step per joint, chained by
    chain.c). The header comment of every file states its operation counts.

    With --urdf FILE or --dh FILE.toml: the same files for that serial chain, plus
    opc_mass_matrix and opc_bias in central.c (form 'cse'), or its recursive split
    (form 'recursive': the spatial quantities crossing each joint are the messages).
    """
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry,
                                trees="generate")
    if choice is not None:
        if dof is not None or masses or lengths or params or gravity is not None:
            raise click.UsageError("--dof, --masses, --lengths, --gravity and --params describe the planar arm; "
                                   "drop them with --urdf/--dh")
        _chain(choice, out, form, bake_params, force, add_cost, mul_cost, urdf or dh_file, base, tip,
               "urdf" if urdf else "dh")
        return
    dof = resolve_dof(dof, masses, lengths, params)
    if form == "recursive" and bake_params:
        raise click.BadParameter("form 'recursive' reads its parameters at run time; drop --bake-params",
                                 param_hint="'--bake-params'")
    arm = arm_from_options(dof, masses, lengths, gravity, params)
    check_output_folder(out, force)  # now, not after the generation (tens of seconds at large N)
    if bake_params and not (masses or lengths or params or gravity):
        note(f"baking the default arm: masses {list(arm.masses)}, lengths {list(arm.lengths)}, g {arm.gravity}")
    if form == "recursive":
        _recursive(arm, out, force, add_cost, mul_cost)
        return
    code = generate(
        arm.dof, form=form, arm=arm, bake_params=bake_params, add_cost=add_cost, mul_cost=mul_cost,
        progress=lambda items, total: track(items, total, "generating joint controllers"),
    )
    path = write_generated(code, out, force=force)
    frame = code.to_pandas()[["function", "adds", "mults", "trig", "cost", "control_adds", "control_mults"]]
    title = f"opcount generate: {code.dof}R planar arm, form '{form}', {len(code.files)} files in {path}"
    emit(frame, code.to_dict(), "table", None, notes=code.notes, title=title)


def _recursive(arm, out, force, add_cost, mul_cost):
    """Form 'recursive': a forward and a backward step per joint (`opcount.recursive_codegen`)."""
    from ..codegen.recursive import generate_recursive

    code = generate_recursive(arm.dof, add_cost, mul_cost,
                              progress=lambda items, total: track(items, total, "generating joint controllers"))
    path = write_generated(code, out, force=force)
    frame = code.to_pandas()[["function", "adds", "mults", "trig", "cost", "control_adds", "control_mults"]]
    title = f"opcount generate: {code.dof}R planar arm, form 'recursive', {len(code.files)} files in {path}"
    emit(frame, code.to_dict(), "table", None, notes=code.notes, title=title)


def _chain(choice, out, form, bake_params, force, add_cost, mul_cost, source, base, tip, kind):
    """--urdf / --dh: `opcount.codegen.chain.generate_chain`."""
    from ..codegen.chain import CHAIN_FORMS, generate_chain

    if form not in CHAIN_FORMS:
        raise click.BadParameter(f"form {form!r} is not generated for chains; use {' or '.join(CHAIN_FORMS)}",
                                 param_hint="'--form'")
    check_output_folder(out, force)
    model = f"--{kind} {shlex.quote(str(source))}"
    model += "".join(f" --{k} {shlex.quote(v)}" for k, v in (("base", base), *(("tip", t) for t in tip or ())) if v)
    if choice.snap != 1e-9:
        model += f" --snap {choice.snap:g}"
    if choice.symbolic_geometry:
        model += " --symbolic-geometry"
    baked = bake_params or choice.numeric_inertia
    command = f"opcount generate {model} --form {form}" + (" --bake-params" if baked else "")
    code = generate_chain(choice.chain, form, numeric_inertia=baked, symbolic_geometry=choice.symbolic_geometry,
                          snap=choice.snap, add_cost=add_cost, mul_cost=mul_cost, command=command, source=model,
                          progress=lambda items, total: track(items, total, "generating joint controllers"))
    path = write_generated(code, out, force=force)
    frame = code.to_pandas()[["function", "adds", "mults", "trig", "cost", "control_adds", "control_mults"]]
    title = (f"opcount generate: {choice.chain.label}, form '{form}', "
             f"{len(code.files)} files in {path}")
    emit(frame, code.to_dict(), "table", None, notes=code.notes, title=title)
