"""Rendering of result tables: rich on a terminal, or Markdown, LaTeX, CSV, JSON to stdout or a file."""

from __future__ import annotations

import io
import os
import sys
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table as RichTable
from rich.text import Text

from ..columns import units_for
from ..escaping import terminal_text
from ..export import (
    DisplayColumn,
    display_columns,
    legend,
    summary_items,
    summary_legend,
    table_scales,
    to_csv,
    to_json,
    to_latex,
    to_markdown,
    write_atomic,
)
from ..table import Table, as_table
from .layout import boxed_width, fit_columns, min_width, natural_width, plain_width, share_width

__all__ = ["emit", "note", "track", "choose_columns", "stream_width", "wrap_note"]


def note(text: str) -> None:
    """A remark on stderr (never mixed into exported data), wrapped at words to stderr's width."""
    click.echo(wrap_note(f"note: {terminal_text(text)}", stream_width(sys.stderr)), err=True)


def wrap_note(text: str, width: int | None) -> str:
    """`text` broken between words into lines of at most `width` (None: one line); continuation
    lines are indented. A word longer than the width (a path) is kept whole."""
    if width is None or len(text) <= width:
        return text
    return textwrap.fill(text, width=max(20, width), subsequent_indent="  ", break_long_words=False,
                         break_on_hyphens=False)


def stream_width(stream) -> int | None:
    """The width to fit: ``COLUMNS`` if set (also when piped), else the terminal's, else None
    (piped with no ``COLUMNS``: nothing to fit, a table prints whole)."""
    columns = os.environ.get("COLUMNS", "").strip()
    if columns.isdigit() and int(columns) > 0:
        return int(columns)
    try:
        if stream is not None and stream.isatty():
            return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, ValueError, OSError):
        pass
    return None


def choose_columns(frame: Table, wanted: str | None) -> Table:
    """The columns `--columns` names ("all", "auto"/None: every column; else a comma-separated
    list of column names, checked)."""
    if wanted in (None, "auto", "all"):
        return frame
    names = [x.strip() for x in wanted.split(",") if x.strip()]
    unknown = [x for x in names if x not in frame.columns]
    if unknown or not names:
        raise click.BadParameter(f"no column {unknown[0]!r}; columns: {', '.join(map(str, frame.columns))}"
                                 if unknown else "no column named", param_hint="'--columns'")
    return frame.select(names)


def _shown(text: str) -> str:
    return terminal_text(text)


def _rich_table(cols: Sequence[DisplayColumn], widths: Sequence[int]) -> RichTable:
    table = RichTable(title_justify="left")
    for c, w in zip(cols, widths):
        # Fixed widths from the one fitting rule (opcount.cli.layout): a number is never wrapped
        # or cut, and headers and text break only between words.
        table.add_column(Text(_shown(c.header)), justify="right" if c.numeric else "left", overflow="fold",
                         width=w)
    for row in zip(*(c.cells for c in cols)):  # Text: a cell is never read as rich markup
        table.add_row(*(Text(_shown(x)) for x in row))
    return table


def _measure(cols: Sequence[DisplayColumn]) -> tuple[list[int], list[int]]:
    mins = [min_width(_shown(c.header), [_shown(x) for x in c.cells], c.numeric) for c in cols]
    naturals = [natural_width(_shown(c.header), [_shown(x) for x in c.cells]) for c in cols]
    return mins, naturals


def _print_table(cols: list[DisplayColumn], width: int | None, console: Console, narrow, split: bool) -> list[str]:
    """Print `cols` fitted to `width`; the names of the columns left out. `split`: instead of
    leaving columns out, print them in further tables, each led by the first column."""
    mins, naturals = _measure(cols)
    if split and width is not None:
        rest = list(range(1, len(cols)))
        while True:
            take = [0]
            while rest and (len(take) == 1 or boxed_width([mins[i] for i in [*take, rest[0]]]) <= width):
                take.append(rest.pop(0))
            part = [cols[i] for i in take]
            fit = fit_columns([mins[i] for i in take], [naturals[i] for i in take], width)
            _print_fitted(part, fit, console)
            if not rest:
                return []
    fit = fit_columns(mins, naturals, width, _drop_order(cols, narrow))
    _print_fitted([cols[i] for i in fit.keep], fit, console)
    return [cols[i].name for i in fit.dropped]


def _drop_order(cols: Sequence[DisplayColumn], narrow) -> list[int]:
    """Columns outside `narrow` go first (rightmost first), then those in `narrow`, the last
    named first: `narrow` lists what a command shows on a narrow terminal, most wanted first."""
    if narrow is None:
        return []
    narrow = list(narrow)
    index = {c.name: i for i, c in enumerate(cols)}
    outside = [i for i in reversed(range(len(cols))) if cols[i].name not in narrow]
    return outside + [index[x] for x in reversed(narrow) if x in index]


def _print_fitted(cols, fit, console: Console) -> None:
    need = boxed_width(fit.widths)
    if need > console.width:  # the first column alone is wider: a longer line, never a cut number
        console.width = need
    console.print(_rich_table(cols, fit.widths))


def _print_pairs(summary: Mapping, width: int | None, console: Console, scales) -> None:
    """The key/value block under a table, fitted like a table: values wrap between words."""
    pairs = summary_items(summary, scales)
    keys = [_shown(k) for k, _ in pairs]
    values = [_shown(v) for _, v in pairs]
    mins = [min_width("", keys, False), min_width("", values, False)]
    naturals = [natural_width("", keys), natural_width("", values)]
    if width is None:
        widths = naturals
    else:
        widths = share_width(mins, naturals, width - plain_width(mins))
    wraps = widths[1] < naturals[1]
    extra = RichTable(show_header=False, box=None)
    extra.add_column(style="bold", overflow="fold", width=widths[0])
    extra.add_column(justify="left" if wraps else "right", overflow="fold", width=widths[1])
    for key, value in zip(keys, values):
        extra.add_row(Text(key), Text(value))
    if plain_width(widths) > console.width:
        console.width = plain_width(widths)
    console.print(extra)


def _rich(frame: Table, summary: Mapping | None, title: str, console: Console, width: int | None,
          narrow, split: bool) -> list[str]:
    """Title, table, legend and key/value block within `width`; the names of columns left out."""
    if title:
        console.print(Text(_shown(title), style="italic"))  # wraps at words across the width
    scales = table_scales(frame)
    cols = display_columns(frame, scales)
    dropped = _print_table(cols, width, console, narrow, split)
    shown = [c for c in cols if c.name not in dropped]
    lines = legend(shown, frame.column("quantity") if "quantity" in frame.columns else ())
    if lines:
        console.print(Text("\n".join(_shown(x) for x in lines), style="dim"))
    if summary:
        _print_pairs(summary, width, console, scales)
        if lines := summary_legend(summary):
            console.print(Text("\n".join(_shown(x) for x in lines), style="dim"))
    return dropped


#: Beyond this many cells a rich table takes minutes and gigabytes (analyze --terms at N = 200:
#: ~800,000 cells); format 'table' then prints the same rows as Markdown, with a note.
RICH_MAX_CELLS = 20_000


def emit(frame, document: Mapping, fmt: str, output: Path | None,
         summary: Mapping | None = None, notes=(), title: str = "", narrow: Sequence[str] | None = None,
         latex_columns=()) -> None:
    """Print or write one result in format `fmt`; notes always go to stderr too.

    `narrow`: the columns a terminal table keeps when the full table does not fit (the
    command's --columns, read from the click context, chooses otherwise). The JSON document
    gets a ``units`` block for every unit-carrying column and key. `frame`: a Table or DataFrame
    (a DataFrame is written to CSV as it is, with its own dtypes)."""
    original, frame = frame, as_table(frame)
    for text in notes:
        note(text)
    if fmt == "table" and frame.size > RICH_MAX_CELLS:
        note(f"{frame.size} cells: printed as Markdown (a rich table is slow beyond {RICH_MAX_CELLS}); "
             "--format csv or json for data")
        fmt = "markdown"
    ctx = click.get_current_context(silent=True)
    wanted = ctx.meta.get("opcount.columns") if ctx is not None else None
    if fmt == "json":
        document = dict(document)
        document.setdefault("units", units_for([*frame.columns, *_keys(document)]))
        text = to_json(document)
    elif fmt in ("csv", "markdown", "latex"):
        shown = choose_columns(frame, wanted)
        if fmt == "csv":
            text = to_csv(shown if original is frame else original[shown.columns], summary, notes)
        elif fmt == "markdown":
            text = to_markdown(shown, summary, notes)
        else:
            text = to_latex(shown, summary, notes, title, latex_columns)
    else:
        # A file gets the whole table; stdout is fitted to its width (COLUMNS when piped).
        width = None if output is not None else stream_width(sys.stdout)
        buffer = io.StringIO() if output is not None else None
        console = Console(record=output is not None, file=buffer, width=width or 1000,
                          force_terminal=None if output is None else False)
        shown = choose_columns(frame, wanted)
        dropped = _rich(shown, summary, title, console, width, narrow if wanted in (None, "auto") else None,
                        split=wanted not in (None, "auto"))
        if dropped:
            note(f"{len(dropped)} of {len(shown.columns)} columns left out to fit {width} columns: "
                 f"{', '.join(map(str, dropped))}; --columns all shows them (in parts that fit), "
                 "--columns a,b,c chooses")
        if output is None:
            return
        text = console.export_text()
    if output is None:
        sys.stdout.write(text)
    else:
        write_atomic(output, text)


def _keys(document: Mapping) -> list[str]:
    """Every key of a JSON document, nested ones included (for its units block)."""
    out: list[str] = []
    stack = [document]
    while stack:
        item = stack.pop()
        if isinstance(item, Mapping):
            for k, v in item.items():
                out.append(str(k))
                stack.append(v)
        elif isinstance(item, (list, tuple)):
            stack.extend(item)
    return list(dict.fromkeys(out))


def track(iterable, total: int, description: str):
    """Yield from `iterable` with a rich progress bar on a terminal; silent when stderr is piped."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    console = Console(stderr=True)
    if not console.is_terminal:
        yield from iterable
        return
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(), console=console, transient=True) as bar:
        task = bar.add_task(description, total=total)
        for item in iterable:
            yield item
            bar.advance(task)
