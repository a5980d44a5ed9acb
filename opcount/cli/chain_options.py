"""Options that pick a general serial chain instead of the planar arm: --urdf / --dh, the chain's
ends, and what is symbolic in its derivation. Shared by analyze, compare, derive, generate and
simulate."""

from __future__ import annotations

import click

from ..errors import InvalidInputError

__all__ = ["chain_options", "chain_from_options", "ModelChoice"]


def _remember(ctx, param, value):
    ctx.meta[f"opcount.{param.name}"] = value
    return value


def chain_options(f):
    """--urdf FILE | --dh FILE.toml, --base/--tip LINK, --snap, --numeric-inertia, --symbolic-geometry."""
    opts = [
        click.option("--urdf", type=click.Path(dir_okay=False), default=None,
                     help="A robot from a URDF file: the whole tree of movable joints below --base, or "
                          "the joints to each --tip (meshes are never loaded)."),
        click.option("--dh", "dh_file", type=click.Path(dir_okay=False), default=None,
                     help="A serial arm from a DH table in TOML (standard or modified convention)."),
        click.option("--base", default=None, help="With --urdf: the fixed base link (default: the root)."),
        click.option("--tip", multiple=True, help="With --urdf: a tip link; one gives the serial chain to "
                                                  "it, several the tree to them (default: every joint)."),
        # Read by chain_from_options from the context, so no command's signature grows.
        click.option("--no-friction", is_flag=True, expose_value=False, callback=_remember,
                     help="With --urdf/--dh: leave out the file's joint friction (viscous and Coulomb)."),
        click.option("--no-armature", is_flag=True, expose_value=False, callback=_remember,
                     help="With --urdf/--dh: leave out the file's rotor inertia (armature)."),
        click.option("--snap", type=float, default=1e-9, show_default=True,
                     help="Geometry within this of 0 or +-1 is made exact (and exploited)."),
        click.option("--numeric-inertia", is_flag=True,
                     help="Bake the file's inertial parameters (and exploit their zeros); default: symbolic."),
        click.option("--symbolic-geometry", is_flag=True,
                     help="Keep lengths and offsets as symbols; default: numeric from the file."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


class ModelChoice:
    """What the user picked: a chain (with its derivation options) or, when None, the planar arm."""

    def __init__(self, chain, numeric_inertia: bool, symbolic_geometry: bool, snap: float) -> None:
        self.chain = chain
        self.numeric_inertia = numeric_inertia
        self.symbolic_geometry = symbolic_geometry
        self.snap = snap

    @property
    def analysis_options(self) -> dict:
        """The keywords `opcount.analyze` and `derive_chain` take for a chain."""
        return {"numeric_inertia": self.numeric_inertia, "symbolic_geometry": self.symbolic_geometry,
                "snap": self.snap}


def chain_from_options(urdf, dh_file, base, tip, snap, numeric_inertia, symbolic_geometry, *,
                       trees: str | None = None):
    """The `ModelChoice` of --urdf/--dh, or None when neither is given (the planar arm).

    `trees`: None when the command takes a kinematic tree, else the command's name for the line
    that refuses one (its split, C and plant follow a chain of controllers today)."""
    if urdf and dh_file:
        raise click.UsageError("give --urdf or --dh, not both")
    tips = tuple(tip or ())
    if not urdf and not dh_file:
        for name, value in (("--base", base), ("--tip", tips or None)):
            if value is not None:
                raise click.UsageError(f"{name} needs --urdf")
        if numeric_inertia or symbolic_geometry:
            raise click.UsageError("--numeric-inertia and --symbolic-geometry need --urdf or --dh")
        ctx = click.get_current_context(silent=True)
        for flag in ("no_friction", "no_armature"):
            if ctx is not None and ctx.meta.get(f"opcount.{flag}"):
                raise click.UsageError(f"--{flag.replace('_', '-')} needs --urdf or --dh (the planar arm has none)")
        return None
    if not (0 <= snap < 1e-2):
        raise click.BadParameter(f"must be between 0 and 0.01, got {snap}", param_hint="'--snap'")
    if dh_file and (base or tips):
        raise click.UsageError("--base and --tip apply to --urdf only")
    try:
        if urdf:
            from ..model.urdf_tree import robot_from_urdf

            chain = robot_from_urdf(urdf, base=base, tips=tips)
        else:
            from ..model.dh import load_dh_toml

            chain = load_dh_toml(dh_file)
    except RecursionError:
        raise InvalidInputError(f"{urdf or dh_file}: nested too deeply") from None
    ctx = click.get_current_context(silent=True)
    if ctx is not None:
        chain = chain.without(friction=ctx.meta.get("opcount.no_friction", False),
                              armature=ctx.meta.get("opcount.no_armature", False))
    if trees is not None and not chain.serial:
        raise InvalidInputError(f"{chain.label} is a kinematic tree (depth {chain.depth}): {trees} takes serial "
                                "chains only for now (analyze and derive take trees); pick one chain with --tip")
    return ModelChoice(chain, numeric_inertia, symbolic_geometry, snap)
