"""What the header of a chain's generated C says about its model, so a driver can be written
from the header alone: the joints in order, the frame and reference point of the parameters,
gravity, the friction and armature terms, the units of prismatic joints, the loader's notes."""

from __future__ import annotations

import textwrap

from ..model.chain import Chain

__all__ = ["chain_header_lines"]


def _numbers(values) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


def chain_header_lines(chain: Chain, fields: tuple[tuple[str, str], ...]) -> tuple[str, ...]:
    """Lines (no comment markers) for opcount_arm.h; `fields` as `parameter_fields` gives them."""
    declared = {decl.split()[1].split("[")[0] for decl, _ in fields}
    joints = ", ".join(f"{k} {j.name} ({j.kind})" for k, j in enumerate(chain.joints, start=1))
    lines = [
        f"Joints, base to tip (array index i is joint i+1): {joints}.",
        "Joint frame i: the frame joint i moves, in which its axis is given (URDF: the joint's child "
        "link frame; modified DH: frame i; standard DH: frame i-1 after RotZ(theta_i + q_i) TransZ(d_i), "
        "before TransX(a_i) RotX(alpha_i)). Link i's parameters are in joint frame i: mass, first "
        "moments m*c, and the inertia tensor about the frame's origin (not the centre of mass).",
    ]
    if "g" in declared:
        lines.append("Gravity: p->g, the gravitational acceleration in the base frame (m/s^2).")
    else:
        lines.append(f"Gravity: {_numbers(chain.gravity)} m/s^2 in the base frame, compiled in.")
    viscous = [str(k) for k, j in enumerate(chain.joints, start=1) if j.viscous]
    coulomb = [str(k) for k, j in enumerate(chain.joints, start=1) if j.coulomb]
    armature = [str(k) for k, j in enumerate(chain.joints, start=1) if j.armature]
    if viscous or coulomb:
        lines.append("tau_i includes the friction fv_i qd_i + fc_i sign(qd_i) at the measured rate "
                     f"(modelled at joints {', '.join(sorted(set(viscous + coulomb), key=int))}).")
    if armature or "Ia" in declared:
        lines.append("The armature Ia_i adds Ia_i qdd_i to tau_i (Ia_i u_i in the control law): "
                     "it is on M's diagonal.")
    sliding = [str(k) for k, j in enumerate(chain.joints, start=1) if j.kind == "P"]
    if sliding:
        lines.append(f"Prismatic joint{'s' if len(sliding) > 1 else ''} {', '.join(sliding)}: q in m, "
                     "qd in m/s, tau a force in N, fv in N s/m, fc in N, Ia in kg.")
    lines += [f"Model: {note}." for note in chain.notes]
    return tuple(out for line in lines for out in textwrap.wrap(line, 96, subsequent_indent="  "))
