"""Rendering of result tables: rich on a terminal, or Markdown, LaTeX, CSV, JSON to stdout or a file."""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table as RichTable
from rich.text import Text

from ..columns import units_for
from ..escaping import terminal_text
from ..export import display_columns, format_cell, legend, to_csv, to_json, to_latex, to_markdown, write_atomic
from ..table import Table, as_table

__all__ = ["emit", "note", "track", "choose_columns"]


def note(text: str) -> None:
    """A one-line remark on stderr (never mixed into exported data)."""
    click.echo(f"note: {terminal_text(text)}", err=True)


def _min_width(c) -> int:
    """The narrowest a column may be: its longest header word, and for numbers its widest cell."""
    word = max(map(len, c.header.split()), default=1)
    if c.numeric:
        return max(word, *(len(x) for x in c.cells))
    return max(word, min(20, max((len(x) for x in c.cells), default=1)))


def _natural_width(frame: Table) -> int:
    """Width of the rich table with every column at its narrowest (borders and padding included)."""
    return 1 + sum(3 + _min_width(c) for c in display_columns(frame))


def choose_columns(frame: Table, wanted: str | None, narrow: Sequence[str] | None,
                   width: int | None) -> tuple[Table, list[str]]:
    """The columns to show, and the names hidden. `wanted` is "all", "auto"/None (the `narrow`
    set when the full table does not fit `width`) or a comma-separated list of column names."""
    if wanted not in (None, "auto", "all"):
        names = [x.strip() for x in wanted.split(",") if x.strip()]
        unknown = [x for x in names if x not in frame.columns]
        if unknown or not names:
            raise click.BadParameter(f"no column {unknown[0]!r}; columns: {', '.join(map(str, frame.columns))}"
                                     if unknown else "no column named", param_hint="'--columns'")
        return frame.select(names), [c for c in frame.columns if c not in names]
    if wanted == "all" or narrow is None or width is None or _natural_width(frame) <= width:
        return frame, []
    keep = [c for c in frame.columns if c in narrow]
    return frame.select(keep), [c for c in frame.columns if c not in keep]


def _rich(frame: Table, summary: Mapping | None, title: str, console: Console) -> None:
    if title:
        console.print(Text(terminal_text(title), style="italic"))  # wraps at words across the full width
    table = RichTable(title_justify="left")
    cols = display_columns(frame)
    for c in cols:
        # A number is never wrapped or cut: the column is at least as wide as its widest cell, and
        # headers break only between words.
        table.add_column(c.header, justify="right" if c.numeric else "left", overflow="fold",
                         min_width=_min_width(c))
    for row in zip(*(c.cells for c in cols)):  # Text: a cell is never read as rich markup
        table.add_row(*(Text(terminal_text(x)) for x in row))
    need = 1 + sum(3 + _min_width(c) for c in cols)
    if need > console.width:  # too wide even at its narrowest: longer lines, never a cut number
        console.width = need
    console.print(table)
    lines = legend(cols)
    if lines:
        console.print(Text("\n".join(terminal_text(x) for x in lines), style="dim"))
    if summary:
        extra = RichTable(show_header=False, box=None)
        extra.add_column(style="bold", overflow="fold")
        extra.add_column(justify="right", overflow="fold")
        for key, value in summary.items():
            extra.add_row(Text(terminal_text(key)), Text(terminal_text(format_cell(value))))
        console.print(extra)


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
        shown, _ = choose_columns(frame, wanted, None, None)
        if fmt == "csv":
            text = to_csv(shown if original is frame else original[shown.columns], summary, notes)
        elif fmt == "markdown":
            text = to_markdown(shown, summary, notes)
        else:
            text = to_latex(shown, summary, notes, title, latex_columns)
    else:
        console = Console(record=output is not None, file=None if output is None else io.StringIO())
        width = console.width
        if output is not None or not console.is_terminal:
            # Piped or written to a file: no terminal width to respect, and a cut number is a wrong number.
            console = Console(record=True, file=console.file, width=1000)
            width = None
        shown, hidden = choose_columns(frame, wanted, narrow, width)
        if hidden and wanted in (None, "auto"):
            note(f"{len(hidden)} columns left out to fit {width} columns ({', '.join(map(str, hidden))}); "
                 "--columns all shows them, --columns a,b,c chooses")
        _rich(shown, summary, title, console)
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
