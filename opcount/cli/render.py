"""Rendering of result tables: rich on a terminal, or Markdown, CSV, JSON to stdout or a file."""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping
from pathlib import Path

import click
import pandas as pd
from rich.console import Console
from rich.table import Table

from ..export import format_cell, to_csv, to_json, to_markdown, write_atomic

__all__ = ["emit", "note", "track"]


def note(text: str) -> None:
    """A one-line remark on stderr (never mixed into exported data)."""
    click.echo(f"note: {text}", err=True)


def _rich(frame: pd.DataFrame, summary: Mapping | None, title: str, console: Console) -> None:
    table = Table(title=title, title_justify="left")
    for col in frame.columns:
        text_column = col in ("joint", "form", "term", "expression", "quantity")
        table.add_column(str(col), justify="left" if text_column else "right", overflow="fold")
    for record in frame.itertuples(index=False):
        table.add_row(*(format_cell(v) for v in record))
    console.print(table)
    if summary:
        extra = Table(show_header=False, box=None)
        extra.add_column(style="bold")
        extra.add_column(justify="right", overflow="fold")
        for key, value in summary.items():
            extra.add_row(key, format_cell(value))
        console.print(extra)


#: Beyond this many cells a rich table takes minutes and gigabytes (analyze --terms at N = 200:
#: ~800,000 cells); format 'table' then prints the same rows as Markdown, with a note.
RICH_MAX_CELLS = 20_000


def emit(frame: pd.DataFrame, document: Mapping, fmt: str, output: Path | None,
         summary: Mapping | None = None, notes=(), title: str = "") -> None:
    """Print or write one result in format `fmt`; notes always go to stderr too."""
    for text in notes:
        note(text)
    if fmt == "table" and frame.size > RICH_MAX_CELLS:
        note(f"{frame.size} cells: printed as Markdown (a rich table is slow beyond {RICH_MAX_CELLS}); "
             "--format csv or json for data")
        fmt = "markdown"
    if fmt == "json":
        text = to_json(document)
    elif fmt == "csv":
        text = to_csv(frame, summary, notes)
    elif fmt == "markdown":
        text = to_markdown(frame, summary, notes)
    else:
        console = Console(record=output is not None, file=None if output is None else io.StringIO())
        if output is not None or not console.is_terminal:
            # Piped or written to a file: no terminal width to respect, and a cut number is a wrong number.
            console = Console(record=True, file=console.file, width=1000)
        _rich(frame, summary, title, console)
        if output is None:
            return
        text = console.export_text()
    if output is None:
        sys.stdout.write(text)
    else:
        write_atomic(output, text)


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
