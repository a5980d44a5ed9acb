"""`opcount derive`: the derived torques, inlined (small N) or as the program of named quantities."""

from __future__ import annotations

import click
import pandas as pd
import sympy as sp

from ..analysis.analyze import model_info
from ..counting.forms import FORM_NOTES, form_program
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError
from .chain_options import chain_from_options, chain_options
from .options import DEFAULT_DOF, dof_option, output_options
from .render import emit, note, track

__all__ = ["command", "MAX_INLINE_DOF", "SYMBOL_KEY", "LINE_CHARS", "latex_lines"]

#: Inlined trees grow exponentially; beyond this, print the program instead.
MAX_INLINE_DOF = 6

#: What the symbols in a derived torque stand for.
SYMBOL_KEY = ("s_i, c_i: sin q_i, cos q_i (joint angle q_i in rad); qd_i: joint rate in rad/s; "
              "qdd_i: joint acceleration in rad/s^2 (with --control-law: the commanded u_i of Eq. 4); "
              "m_i: tip mass in kg; l_i: link length in m; g: gravity in m/s^2; tau_i: torque in N m")

#: Inlined chain torques are printed up to this many joints (beyond: --program).
MAX_INLINE_CHAIN = 3

#: What the symbols of a chain's program stand for.
CHAIN_SYMBOL_KEY = ("s_i, c_i: sin q_i, cos q_i; qd_i, qdd_i: joint rate and acceleration; sgn_i: sign of qd_i; "
                    "m_i, mx_i..mz_i, XX_i..ZZ_i: mass, first moments and inertia of link i about its joint "
                    "frame; Ia_i, fv_i, fc_i: armature, viscous and Coulomb friction; px_i..: placement of joint "
                    "i (--symbolic-geometry); w, dw, a, F, N, f, n: angular velocity and acceleration, linear "
                    "acceleration, inertial force and moment, joint force and moment of each link (w2x: the "
                    "x component of link 2's); w<i><a><b> (w1zz): the product w<i><a> w<i><b>; U<i><a><b> "
                    "(U2xy): entry a, b of U_i = [dw_i]x + [w_i]x [w_i]x, which takes a point fixed on link i "
                    "to its acceleration relative to the origin; t<i> (t2y): acceleration of origin i in frame "
                    "i-1, before it is turned into frame i")

#: Characters of LaTeX per line when a torque is broken over lines.
LINE_CHARS = 100


def latex_lines(lhs: str, expr, line_chars: int = LINE_CHARS) -> str:
    """`lhs = expr` in LaTeX; a sum longer than `line_chars` is broken between its terms over
    lines of an ``aligned`` environment (a single long product is not broken)."""
    terms = sp.Add.make_args(expr)  # the derived sum as it stands, not expanded
    whole = sp.latex(expr)
    if len(terms) == 1 or len(whole) <= line_chars:
        return f"{lhs} = {whole}"
    chunks: list[list[str]] = [[]]
    for j, t in enumerate(terms):
        text = _signed(t, first=j == 0)
        if chunks[-1] and sum(map(len, chunks[-1])) + len(text) > line_chars:
            chunks.append([])
        chunks[-1].append(text)
    lines = [("&= " if k == 0 else "&\\quad ") + " ".join(c) for k, c in enumerate(chunks)]
    return "\\begin{aligned}\n" + lhs + " " + " \\\\\n".join(lines) + "\n\\end{aligned}"


def _signed(term, first: bool) -> str:
    text = sp.latex(term)
    if text.startswith("-"):
        return ("- " if not first else "-") + text[1:].lstrip()
    return text if first else "+ " + text


@click.command("derive")
@dof_option()
@click.option("--form", type=click.Choice(["tree", "paper"]), default="tree", show_default=True,
              help="Correct Newton-Euler ('tree') or the paper's balance ('paper').")
@click.option("--latex", is_flag=True, help="Print LaTeX instead of plain text (long torques over several lines).")
@click.option("--program", "show_program", is_flag=True,
              help="Print the named quantities (any N) instead of inlined torques.")
@click.option("--control-law", is_flag=True, help="Commanded accelerations of Eq. 4 in place of qdd.")
@click.option("--key", "show_key", is_flag=True,
              help="Print the key instead: every named quantity (the names `opcount messages` shows) with "
                   "its link and meaning, and what the input symbols stand for.")
@chain_options
@output_options
def command(dof, form, latex, show_program, control_law, show_key, urdf, dh_file, base, tip, snap,
            numeric_inertia, symbolic_geometry, fmt, output):
    """Print the joint torques tau_i of the planar N-R arm or a serial arm (--urdf, --dh).

    Symbols: s_i, c_i = sin q_i, cos q_i; qd_i, qdd_i = joint rate and acceleration;
    m_i, l_i = tip mass and link length; g = gravity.
    """
    choice = chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry)
    key = SYMBOL_KEY
    if choice is not None:
        if dof is not None:
            raise click.UsageError("--dof does not apply with --urdf/--dh (the file fixes N)")
        if form != "tree":
            raise InvalidInputError(f"form {form!r} is the paper's planar arm only; a chain derives 'tree'")
        dof = choice.chain.dof
        if dof > MAX_INLINE_CHAIN and not (show_program or show_key):
            raise InvalidInputError(f"inlined chain torques are printed up to N = {MAX_INLINE_CHAIN}; this chain "
                                    f"has {dof} joints: use --program")
        d = derive_chain(choice.chain, control_law=control_law, **choice.analysis_options)
        program, key = d.program, CHAIN_SYMBOL_KEY
        header = model_info(choice.chain, choice.numeric_inertia, choice.symbolic_geometry, choice.snap,
                            d.max_snap).header
        notes = list(choice.chain.notes)
    else:
        dof = DEFAULT_DOF if dof is None else dof
        if dof > MAX_INLINE_DOF and not (show_program or show_key):
            raise InvalidInputError(
                f"inlined torques are printed up to N = {MAX_INLINE_DOF} (they grow exponentially); use --program"
            )
        program = form_program(dof, form, control_law)
        header = f"{dof}R"
        notes = [FORM_NOTES[form]] if form in FORM_NOTES else []
        key = SYMBOL_KEY
    if show_key:
        if latex or show_program:
            raise click.UsageError("--key prints the names and meanings only: without --latex or --program")
        rows = [{"name": q.name, "link": q.link, "description": q.description} for q in program.quantities]
        rows += [{"name": f"tau_{i}", "link": i, "description": f"torque at joint {i}, N m"}
                 for i in range(1, len(program.outputs) + 1)]
        document = {"dof": dof, "form": form, "control_law": control_law, "symbols": key, "rows": rows}
        emit(pd.DataFrame(rows, columns=["name", "link", "description"]), document, fmt, output, {"symbols": key},
             notes, f"opcount derive --key: {header}, form '{form}'")
        return
    rows = []
    if show_program:
        for qty in program.quantities:
            rows.append({"name": qty.name, "expression": qty.expr, "link": qty.link, "description": qty.description})
    # Inlining takes seconds at N = 6: a progress bar on a terminal, printed before any output line.
    outputs = program.outputs if show_program else track(program.outputs, len(program.outputs), "inlining torques")
    for i, tau in enumerate(outputs, start=1):
        rows.append({"name": f"tau_{i}", "expression": tau if show_program else program.inline(tau),
                     "link": i, "description": f"torque at joint {i}, N m"})
    if fmt != "table" or output is not None:
        frame = pd.DataFrame([{**r, "expression": (sp.latex if latex else sp.sstr)(r["expression"])} for r in rows])
        document = {"dof": dof, "form": form, "control_law": control_law, "symbols": key,
                    "rows": frame.to_dict("records"), "notes": notes}
        if choice is not None:
            document["model"] = header
        emit(frame, document, fmt, output, {"symbols": key}, notes, f"opcount derive: {header}, form '{form}'",
             latex_columns=("expression",) if latex else ())
        return
    for text in notes:
        note(text)
    for r in rows:
        name, expr = r["name"], r["expression"]
        if latex:
            lhs = f"\\tau_{{{name[4:]}}}" if name.startswith("tau_") else sp.latex(sp.Symbol(name))
            line = latex_lines(lhs, expr)
        else:
            line = f"{name} = {sp.sstr(expr)}"
        if show_program and not name.startswith("tau_"):
            line += f"    # link {r['link']}: {r['description']}"
        click.echo(line)
    if choice is not None:
        click.echo(("% " if latex else "# ") + header)
    click.echo(("% " if latex else "# ") + "key: " + key)
