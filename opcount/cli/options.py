"""Option decorators and parsers shared by the subcommands."""

from __future__ import annotations

import math

import click

from ..analysis import check_cost_weight
from ..arm import MAX_DOF, PlanarArm, default_arm, load_params
from ..errors import InvalidInputError
from ..export import FORMATS, check_writable
from ..forms import FORMS

__all__ = [
    "dof_option",
    "form_option",
    "cost_options",
    "output_options",
    "checked",
    "arm_options",
    "arm_from_options",
    "parse_float_list",
]


def _dof(ctx, param, value):
    if value is None:
        return None
    try:
        n = int(value)
        if str(n) != value.strip().lstrip("+"):
            raise ValueError
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a whole number", param=param) from None
    if not 1 <= n <= MAX_DOF:
        raise click.BadParameter(f"must be between 1 and {MAX_DOF}, got {n}", param=param)
    return n


def dof_option(required: bool = True, default=None):
    return click.option(
        "--dof", "-n", type=str, callback=_dof, required=required and default is None, default=default,
        help=f"Degrees of freedom N (1..{MAX_DOF}).",
    )


def form_option(default: str = "tree", choices=FORMS, multiple: bool = False):
    return click.option(
        "--form", "form", type=click.Choice(list(choices)), default=(default,) if multiple else default,
        multiple=multiple, show_default=True, help="What each controller evaluates (see README, Forms).",
    )


def _weight(ctx, param, value):
    try:
        return check_cost_weight(param.name.replace("_", " "), value)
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
        if value is None:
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
                     help="table (rich, for a terminal), markdown, csv or json.")(f)
    return f


def parse_float_list(text: str, what: str) -> list[float]:
    values = []
    for part in text.split(","):
        try:
            x = float(part)
        except ValueError:
            raise InvalidInputError(f"{what}: {part.strip()!r} is not a number") from None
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
            arm = PlanarArm(arm.masses, arm.lengths, parse_float_list(gravity, "--gravity")[0])
    else:
        given = masses or lengths
        base = default_arm(dof or (len(given.split(",")) if given else 3))
        m = parse_float_list(masses, "--masses") if masses else list(base.masses)
        ln = parse_float_list(lengths, "--lengths") if lengths else list(base.lengths)
        g = parse_float_list(gravity, "--gravity") if gravity is not None else [base.gravity]
        if len(g) != 1:
            raise InvalidInputError("--gravity takes one number")
        arm = PlanarArm(m, ln, g[0])
    if dof is not None and arm.dof != dof:
        raise InvalidInputError(f"--dof is {dof} but the parameters describe {arm.dof} links")
    return arm
