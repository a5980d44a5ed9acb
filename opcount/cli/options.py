"""Option decorators and parsers shared by the subcommands."""

from __future__ import annotations

import math
import re

import click

from ..analysis.analyze import check_cost_weight
from ..arguments import number_from_text
from ..counting.forms import FORMS
from ..errors import InvalidInputError, shown
from ..export import FORMATS, check_writable
from ..model.arm import MAX_DOF, PlanarArm, default_arm, load_params

__all__ = [
    "dof_option",
    "resolve_dof",
    "DEFAULT_DOF",
    "form_option",
    "cost_options",
    "output_options",
    "columns_option",
    "checked",
    "absent",
    "arm_options",
    "arm_from_options",
    "parse_float_list",
]


def absent(param, value) -> bool:
    """True when an option was not given; a required one is reported missing here, because
    click (8.5) runs an option's callback before its own required check."""
    if value is None and param.required:
        raise click.MissingParameter(param=param)
    return value is None


def _dof(ctx, param, value):
    if absent(param, value):
        return None
    if re.fullmatch(r"\s*-\s*[0-9]+(\.[0-9]*)?\s*", value):
        raise click.BadParameter(f"the number of joints cannot be negative, got {value.strip()} "
                                 f"(give a whole number from 1 to {MAX_DOF})", param=param)
    if re.fullmatch(r"\s*\+?[0-9]*\.[0-9]+\s*|\s*\+?[0-9]+\.\s*|\s*\+?[0-9.]+[eE][-+]?[0-9]+\s*", value):
        raise click.BadParameter(f"the number of joints is a whole number (1 to {MAX_DOF}), got {value.strip()}",
                                 param=param)
    if not re.fullmatch(r"\s*\+?[0-9]+\s*", value):  # int() would also take "1_0" and non-ASCII digits
        raise click.BadParameter(f"{shown(value)} is not a whole number (the number of joints, 1 to {MAX_DOF})",
                                 param=param)
    digits = value.strip().lstrip("+").lstrip("0")
    if len(digits) > 6 or not 1 <= int(digits or "0") <= MAX_DOF:  # int() refuses > 4300 digits
        got = value.strip() if len(value.strip()) <= 12 else f"a {len(digits)}-digit number"
        raise click.BadParameter(f"must be between 1 and {MAX_DOF}, got {got}", param=param)
    n = int(digits)
    return n


#: The one rule for --dof: every command defaults to the paper's case, N = 3 for one arm
#: (or as many links as --masses/--lengths/--params give) and N = 2..6 for sweep and fit.
DEFAULT_DOF = 3


def dof_option(required: bool = False, default=None):
    """--dof N. Not required: None when not given, and `resolve_dof` applies the rule."""
    return click.option(
        "--dof", "-n", type=str, callback=_dof, required=required, default=default,
        help=f"Degrees of freedom N (1..{MAX_DOF}; default {DEFAULT_DOF}, the paper's arm, or as many "
             "links as the arm parameters give).",
    )


def resolve_dof(dof, *arm_values) -> int:
    """`dof` if given, else the arm parameters fix N (the caller checks them), else `DEFAULT_DOF`."""
    if dof is not None or any(v is not None for v in arm_values):
        return dof
    return DEFAULT_DOF


def form_option(default: str = "tree", choices=FORMS, multiple: bool = False):
    return click.option(
        "--form", "form", type=click.Choice(list(choices)), default=(default,) if multiple else default,
        multiple=multiple, show_default=True, help="What each controller evaluates (see README, Forms).",
    )


def _weight(ctx, param, value):
    try:
        name = param.name.replace("_", " ")
        return check_cost_weight(name, number_from_text(name, value))
    except InvalidInputError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def cost_options(f):
    f = click.option("--mul-cost", type=str, default="4", show_default=True, callback=_weight,
                     help="Cost of one multiplication.")(f)
    f = click.option("--add-cost", type=str, default="1", show_default=True, callback=_weight,
                     help="Cost of one addition.")(f)
    return f


def checked(check):
    """A click callback that applies a core validator to a given value (None passes):
    its `InvalidInputError` becomes the option's one-line usage error."""

    def callback(ctx, param, value):
        if absent(param, value):
            return None
        try:
            return check(value)
        except InvalidInputError as exc:
            raise click.BadParameter(str(exc), param=param) from None

    return callback


_output = checked(check_writable)


def output_options(f):
    f = click.option("--output", "-o", type=str, callback=_output, default=None,
                     help="Write to FILE (atomically) instead of stdout.")(f)
    f = click.option("--format", "fmt", type=click.Choice(list(FORMATS)), default="table", show_default=True,
                     help="table (rich, for a terminal), markdown, csv, json or latex (booktabs).")(f)
    f = columns_option(f)
    return f


def _columns(ctx, param, value):
    ctx.meta["opcount.columns"] = value
    return value


def columns_option(f):
    """--columns all|auto|a,b,c: the table's columns (read by `render.emit` from the context)."""
    return click.option("--columns", type=str, default="auto", expose_value=False, callback=_columns,
                        show_default=True,
                        help="Table columns: auto (a narrower set on a narrow terminal), all, or names a,b,c "
                             "(CSV/Markdown/LaTeX too; JSON always has every column).")(f)


def parse_float_list(text: str, what: str) -> list[float]:
    if not text.strip():
        raise InvalidInputError(f"{what}: no value given")
    values = []
    for part in text.split(","):
        try:
            if "_" in part:  # float() takes "1_0"; the cost options refuse it too
                raise ValueError
            x = float(part)
        except ValueError:
            raise InvalidInputError(f"{what}: {shown(part.strip())} is not a number") from None
        if not math.isfinite(x):
            raise InvalidInputError(f"{what}: {part.strip()!r} is not finite")
        values.append(x)
    return values


def arm_options(f):
    f = click.option("--params", type=str, default=None,
                     help="TOML file with masses, lengths and gravity.")(f)
    f = click.option("--gravity", type=str, default=None, help="g in m/s^2 (default 9.81).")(f)
    f = click.option("--lengths", type=str, default=None, help="Link lengths in m, comma-separated.")(f)
    f = click.option("--masses", type=str, default=None, help="Tip masses in kg, comma-separated.")(f)
    return f


def arm_from_options(dof, masses, lengths, gravity, params) -> PlanarArm:
    """The arm the options describe; the paper's defaults fill what is not given."""
    if params is not None:
        if masses is not None or lengths is not None:
            raise click.UsageError("give --params or --masses/--lengths, not both")
        arm = load_params(params)
        if gravity is not None:
            g = parse_float_list(gravity, "--gravity")
            if len(g) != 1:
                raise InvalidInputError("--gravity takes one number")
            arm = PlanarArm(arm.masses, arm.lengths, g[0])
    else:
        m = parse_float_list(masses, "--masses") if masses is not None else None
        ln = parse_float_list(lengths, "--lengths") if lengths is not None else None
        g = parse_float_list(gravity, "--gravity") if gravity is not None else None
        if g is not None and len(g) != 1:
            raise InvalidInputError("--gravity takes one number")
        if m is not None and ln is not None and len(m) != len(ln):
            raise InvalidInputError(f"--masses has {len(m)} values but --lengths has {len(ln)}")
        given = m if m is not None else ln
        n = dof or (len(given) if given is not None else 3)
        for values, name in ((m, "--masses"), (ln, "--lengths")):
            if values is not None and len(values) != n:
                raise InvalidInputError(f"{name} has {len(values)} values for {n} links")
        base = default_arm(n)
        arm = PlanarArm(m if m is not None else list(base.masses), ln if ln is not None else list(base.lengths),
                        g[0] if g is not None else base.gravity)
    if dof is not None and arm.dof != dof:
        raise InvalidInputError(f"--dof is {dof} but the parameters describe {arm.dof} links")
    return arm
