"""The sines and cosines of a generated function, as one batch of calls into ``opcount_trig.c``.

A generated function used to open with one ``const double s2 = sin(in->q[1]);`` per sine and
cosine; at N = 48 those 96 scalar calls were most of ``opc_inverse_dynamics``'s time. Now each
function gathers its angles and makes at most three calls (templates ``opcount_trig.h.j2`` and
``opcount_trig.c.j2``)::

    double opc_sin[3], opc_cos[3];
    opc_sincos_n(3, &in->q[0], opc_sin, opc_cos);   /* angles needing both */
    const double s1 = opc_sin[0];
    const double c1 = opc_cos[0];
    ...

plus ``opc_sin_n`` / ``opc_cos_n`` for angles whose sine only (cosine only) is used. The locals
keep the names the printer gives the symbols (``s1``, ``c1``), so the statements that follow are
unchanged, and every sine or cosine is still evaluated exactly once: the trig count in the
headers is the number of values the batches compute. Angles that sit at consecutive indices of
one C array are passed in place; any others are first copied into a local array.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

__all__ = ["TRIG_FILES", "trig_lines"]

#: The template/output pairs of the trig unit, shared by every layout.
TRIG_FILES = (("opcount_trig.h.j2", "opcount_trig.h"), ("opcount_trig.c.j2", "opcount_trig.c"))

_INDEXED = re.compile(r"(.+)\[(\d+)\]")


def _source(angles: Sequence[str], gather: str, ctype: str = "double") -> tuple[list[str], str]:
    """(lines, pointer): the angles as one pointer, in place when they are consecutive elements
    of one array (``in->q[1]``, ``in->q[2]``), else copied into the local `gather` (of `ctype`)."""
    found = [_INDEXED.fullmatch(a) for a in angles]
    if all(found) and len({m.group(1) for m in found}) == 1:
        first = int(found[0].group(2))
        if [int(m.group(2)) for m in found] == list(range(first, first + len(angles))):
            return [], f"&{found[0].group(1)}[{first}]"
    values = ", ".join(angles)
    return [f"const {ctype} {gather}[{len(angles)}] = {{{values}}};"], gather


def trig_lines(sines: Sequence[tuple[str, str]], cosines: Sequence[tuple[str, str]], ctype: str = "double",
               width: int = 1) -> list[str]:
    """The C statements that set each sine and cosine local of a function.

    Parameters
    ----------
    sines, cosines : sequence of (local name, C expression of the angle)
        In the order the locals should be declared; an angle may appear in both.
    ctype, width : str, int
        The type of the angles and locals, and how many doubles it holds: a batch kernel's
        vectors (`opcount.codegen.batch`) pass all lanes of its angles to one call.

    Returns
    -------
    list of str
        Declarations and calls (empty if there is no trig).
    """
    # A vector of `width` doubles is `width` consecutive doubles: the batches see plain arrays.
    into, out = ("", "") if width == 1 else ("(const double *)", "(double *)")
    sin_of = {angle: name for name, angle in sines}
    cos_of = {angle: name for name, angle in cosines}
    order = list(dict.fromkeys([a for _, a in sines] + [a for _, a in cosines]))
    both = [a for a in order if a in sin_of and a in cos_of]
    only_sin = [a for a in order if a in sin_of and a not in cos_of]
    only_cos = [a for a in order if a in cos_of and a not in sin_of]
    lines: list[str] = []
    sets: list[str] = []
    if both:
        pre, ptr = _source(both, "opc_sincos_x", ctype)
        lines += [*pre, f"{ctype} opc_sin[{len(both)}], opc_cos[{len(both)}];",
                  f"opc_sincos_n({len(both) * width}, {into}{ptr}, {out}opc_sin, {out}opc_cos);"]
        for k, a in enumerate(both):
            sets += [f"const {ctype} {sin_of[a]} = opc_sin[{k}];", f"const {ctype} {cos_of[a]} = opc_cos[{k}];"]
    for angles, fn, of, local in ((only_sin, "opc_sin_n", sin_of, "opc_sin_only"),
                                  (only_cos, "opc_cos_n", cos_of, "opc_cos_only")):
        if angles:
            pre, ptr = _source(angles, f"{local}_x", ctype)
            lines += [*pre, f"{ctype} {local}[{len(angles)}];",
                      f"{fn}({len(angles) * width}, {into}{ptr}, {out}{local});"]
            sets += [f"const {ctype} {of[a]} = {local}[{k}];" for k, a in enumerate(angles)]
    return lines + sets
