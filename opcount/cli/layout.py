"""The one column-fitting rule of every terminal table (result tables and key/value blocks).

A column is never narrower than its longest header word and, for numbers, its widest cell; a
text cell breaks only between words (a word longer than `WORD_CAP` may fold, a number never).
When the table does not fit the width, whole columns are dropped (the command's optional ones
first, then from the right, never the first) and the caller names them in a note; spare width
goes to the columns whose headers or text would otherwise wrap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rich.cells import cell_len

__all__ = ["WORD_CAP", "Fit", "min_width", "natural_width", "boxed_width", "plain_width", "fit_columns",
           "share_width"]

#: A text word (a name, an expression) longer than this may fold inside a cell; numbers never do.
WORD_CAP = 24


@dataclass(frozen=True)
class Fit:
    keep: tuple[int, ...]  # indices of the columns shown, in order
    widths: tuple[int, ...]  # content width of each kept column
    dropped: tuple[int, ...]  # indices left out


def _longest_word(text: str, cap: int | None = None) -> int:
    widths = [cell_len(w) for w in text.split()] or [0]
    return max(widths) if cap is None else min(cap, max(widths))


def min_width(header: str, cells: Sequence[str], numeric: bool) -> int:
    """The narrowest a column may be: a header word, a number or a text word is never cut."""
    head = _longest_word(header)
    body = max((cell_len(c) if numeric else _longest_word(c, WORD_CAP) for c in cells), default=0)
    return max(1, head, body)


def natural_width(header: str, cells: Sequence[str]) -> int:
    """The width at which nothing in the column wraps."""
    return max(1, cell_len(header), *(cell_len(c) for c in cells))


def boxed_width(widths: Sequence[int]) -> int:
    """Line width of a bordered rich table (one space of padding each side, a rule between)."""
    return 1 + sum(w + 3 for w in widths)


def plain_width(widths: Sequence[int]) -> int:
    """Line width of a borderless rich table (box=None): one space of padding each side."""
    return sum(w + 2 for w in widths)


def share_width(mins: Sequence[int], naturals: Sequence[int], spare: int) -> list[int]:
    """`mins` widened by up to `spare` characters in all, one at a time to each column that
    still wraps, left to right, so short headers and text stop wrapping first."""
    widths = list(mins)
    while spare > 0:
        grew = False
        for i, want in enumerate(naturals):
            if spare > 0 and widths[i] < want:
                widths[i] += 1
                spare -= 1
                grew = True
        if not grew:
            break
    return widths


def fit_columns(mins: Sequence[int], naturals: Sequence[int], width: int | None,
                drop_first: Sequence[int] = (), outer=boxed_width) -> Fit:
    """Which columns to show and how wide, within `width` characters (None: no limit).

    Columns are dropped in the order `drop_first` gives, then the others from the right; the
    first column is kept. If even the first alone is too wide it is shown anyway (a line longer
    than the width, never a cut number)."""
    n = len(mins)
    keep = list(range(n))
    if width is None:
        return Fit(tuple(keep), tuple(max(a, b) for a, b in zip(mins, naturals)), ())
    first = [i for i in drop_first if 0 < i < n]
    order = first + [i for i in reversed(range(1, n)) if i not in first]
    dropped: list[int] = []
    while len(keep) > 1 and outer([mins[i] for i in keep]) > width:
        victim = order.pop(0)
        keep.remove(victim)
        dropped.append(victim)
    spare = width - outer([mins[i] for i in keep])
    widths = share_width([mins[i] for i in keep], [max(mins[i], naturals[i]) for i in keep], spare)
    return Fit(tuple(keep), tuple(widths), tuple(sorted(dropped)))
