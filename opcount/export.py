"""Table exports (Markdown, LaTeX, CSV, JSON) and atomic file writing.

Markdown, LaTeX and CSV all read one `opcount.table.Table` (a pandas DataFrame is converted);
every column's header carries its unit
(`opcount.columns`). JSON documents are built from exact Python numbers so integers beyond
2**64 survive, and carry a ``units`` block.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .atomic import OutputSet, current_outputs
from .columns import COST, column, csv_header, time_scale
from .errors import InvalidInputError
from .escaping import csv_cell, latex_text, markdown_text, visible
from .paths import check_writable, probe_folder
from .table import Table, as_table

__all__ = ["FORMATS", "format_cell", "format_column", "DisplayColumn", "display_columns", "legend",
           "to_markdown", "to_latex", "to_csv", "to_json", "write_atomic", "check_writable",
           "check_distinct_outputs", "probe_folder"]

FORMATS = ("table", "markdown", "csv", "json", "latex")

#: Header abbreviation of the cost unit (the legend spells it out).
COST_ABBREV = "cu"


def _clean(value):
    """JSON cannot hold NaN or infinity: they become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (list, dict)):
        return _clean(value.item())
    return value


def to_json(document: Mapping) -> str:
    return json.dumps(_clean(dict(document)), indent=2) + "\n"


def format_cell(value) -> str:
    """How a table cell prints: None as a dash, floats to 4 significant digits."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and v is not None


def format_column(values) -> list[str]:
    """One format for every number of a column: whole numbers as integers; otherwise either
    fixed point with the same number of decimals (4 significant digits of the largest value,
    at least 2 of the smallest nonzero) or, when the values span too many decades for that,
    scientific notation with 4 significant digits. Text and None (a dash) are kept."""
    nums = [float(v) for v in values if _number(v) and math.isfinite(float(v))]
    whole = all(isinstance(v, int) or (isinstance(v, float) and v.is_integer() and abs(v) < 1e15)
                for v in values if _number(v) and math.isfinite(float(v)))
    fmt = None
    if nums and not whole:
        top = max(abs(x) for x in nums)
        low = min((abs(x) for x in nums if x), default=top)
        if low >= 1 and top < 1e15:  # large numbers stay readable: fixed point, few decimals
            fmt = f"{{:.{max(0, min(3 - math.floor(math.log10(low)), 1 if top >= 1e4 else 3))}f}}"
        elif top >= 1e6 or low < 1e-4:
            fmt = "{:.3e}"
        else:
            decimals = max(0, 3 - math.floor(math.log10(top)), 1 - math.floor(math.log10(low)))
            fmt = f"{{:.{decimals}f}}" if decimals <= 6 else "{:.3e}"
    out = []
    for v in values:
        if v is None:
            out.append("-")
        elif _number(v) and math.isfinite(float(v)):
            out.append(str(int(v)) if fmt is None and not isinstance(v, int) else
                       str(v) if fmt is None else fmt.format(float(v)))
        else:
            out.append(format_cell(v))
    return out


@dataclass(frozen=True)
class DisplayColumn:
    name: str  # the DataFrame column
    header: str  # short header with its unit, e.g. "latency (µs)"
    latex: str  # the same for LaTeX
    cells: tuple[str, ...]
    numeric: bool  # right-aligned, never wrapped
    unit: str | None  # as shown (a time column scaled to ms/µs shows that)
    description: str


def _unit_label(unit: str | None) -> str:
    return "" if unit in (None, "count", "1") else COST_ABBREV if unit == COST else unit


def _quantity_label(name: str) -> str:
    """A row label of a table whose rows are quantities (compare): short name and unit."""
    if name.startswith("joint_") and name[6:].isdigit():
        return f"C_T{name[6:]} ({COST_ABBREV})"
    c = column(name)
    unit = _unit_label(c.unit)
    return f"{c.short} ({unit})" if unit else c.short


def display_columns(frame) -> list[DisplayColumn]:
    """The columns of `frame` (a Table or DataFrame) as a table shows them: short headers with
    units, seconds scaled to a readable unit, one number format per column."""
    frame = as_table(frame)
    out = []
    others = [c for c in frame.columns if c != "quantity"]
    for name in frame.columns:
        info = column(name)
        values = frame.column(name)
        unit = info.unit
        if unit == "s":
            unit, factor = time_scale(values)
            values = [v / factor if _number(v) else v for v in values]
        if name == "quantity":
            cells = [_quantity_label(str(v)) for v in values]
        elif "quantity" in frame.columns:  # rows are quantities: one format per row, across the columns
            rows = frame.select(others)
            cells = [format_column(rows.row(i))[others.index(name)] for i in range(len(rows))]
        else:
            cells = format_column(values)
        numeric = any(_number(v) for v in values) and not all(isinstance(v, str) for v in values)
        label = _unit_label(unit)
        header = f"{info.short} ({label})" if label else info.short
        latex = info.latex or latex_text(info.short)
        if label:
            latex += f" ({latex_text(label)})"
        out.append(DisplayColumn(str(name), header, latex, tuple(cells), numeric, unit, info.description))
    return out


def legend(columns: list[DisplayColumn]) -> list[str]:
    """One line per shown header that is not self-explaining, and the unit abbreviations used."""
    lines = [f"{c.header.split(' (')[0]}: {c.description}" for c in columns
             if c.description and c.header.split(" (")[0] != c.name]
    if any(COST_ABBREV in c.header or any(f"({COST_ABBREV})" in x for x in c.cells) for c in columns):
        lines.append(f"{COST_ABBREV}: cost units, add_cost x adds + mul_cost x mults")
    return lines


def to_markdown(frame, summary: Mapping | None = None, notes=()) -> str:
    """A GitHub Markdown table (numeric columns right-aligned), then the summary as a
    two-column table, a legend of the headers and the notes."""
    cols = display_columns(frame)
    text = _markdown_table([c.header for c in cols], [c.cells for c in cols], [c.numeric for c in cols])
    if summary:
        values = [format_cell(v) for v in summary.values()]
        text += "\n" + _markdown_table(["quantity", "value"], [list(summary), values],
                                        [False, all(_looks_numeric(v) for v in values)])
    if lines := legend(cols):
        text += "\n" + "".join(f"- {markdown_text(line)}\n" for line in lines)
    for note in notes:
        text += f"\n> note: {markdown_text(note)}\n"
    return text


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text == "-"
    return True


def _markdown_table(headers, columns, numeric) -> str:
    esc = markdown_text  # a cell cannot open HTML, a link, a code span or another cell
    widths = [max(3, len(h), *(len(esc(x)) for x in col)) for h, col in zip(headers, columns)]
    def line(cells):
        return "| " + " | ".join(esc(c).rjust(w) if num else esc(c).ljust(w)
                                 for c, w, num in zip(cells, widths, numeric)) + " |\n"
    rule = "|" + "|".join(("-" * (w + 1) + ":") if num else ("-" * (w + 2)) for w, num in zip(widths, numeric)) + "|\n"
    rows = list(zip(*columns)) if columns and columns[0] else []
    return line(headers) + rule + "".join(line(r) for r in rows)


def _latex_cell(text: str, numeric: bool, raw: bool) -> str:
    if raw:
        return f"${text}$"
    if numeric and "e" in text and _looks_numeric(text):
        mant, exp = text.split("e")
        return f"${mant}\\times 10^{{{int(exp)}}}$"
    return latex_text(text)


def to_latex(frame, summary: Mapping | None = None, notes=(), title: str = "",
             raw_columns=()) -> str:
    """A booktabs table (``\\toprule``/``\\midrule``/``\\bottomrule``; needs ``\\usepackage{booktabs}``):
    numbers right-aligned, units in the header, the title as a comment, the legend and notes
    below as a footnote-size paragraph. Cells of `raw_columns` are LaTeX math already."""
    cols = display_columns(frame)
    spec = "".join("r" if c.numeric else "l" for c in cols)
    out = []
    if title:
        out.append(f"% {latex_text(title)}")
    out += [r"\begin{tabular}{" + spec + "}", r"\toprule",
            " & ".join(c.latex for c in cols) + r" \\", r"\midrule"]
    for row in zip(*(c.cells for c in cols)):
        out.append(" & ".join(_latex_cell(x, c.numeric, c.name in raw_columns) for x, c in zip(row, cols))
                   + r" \\")
    if summary:
        out.append(r"\midrule")
        for key, value in summary.items():
            out.append(r"\multicolumn{" + str(len(cols)) + "}{l}{" + latex_text(f"{key}: {format_cell(value)}")
                       + r"} \\")
    out += [r"\bottomrule", r"\end{tabular}"]
    lines = legend(cols) + [f"note: {n}" for n in notes]
    if lines:
        out.append(r"\par{\footnotesize " + r" \\ ".join(latex_text(x) for x in lines) + "}")
    return "\n".join(out) + "\n"


def to_csv(frame, summary: Mapping | None = None, notes=()) -> str:
    """CSV of `frame`, each header with its unit (``latency [s]``; counts and ratios bare); the
    summary and notes lead as ``# key: value`` comment lines
    (``pandas.read_csv(path, comment="#")`` reads the table back)."""
    buf = io.StringIO()
    for key, value in (summary or {}).items():
        buf.write(f"# {visible(key)}: {visible(value)}\n")
    for note in notes:
        buf.write(f"# note: {visible(note)}\n")
    import pandas as pd

    if isinstance(frame, Table):  # pandas writes the CSV (its quoting and number format)
        frame = frame.to_pandas()
    frame = frame.rename(columns={c: csv_cell(csv_header(c)) for c in frame.columns})
    # A name from a model file never starts a spreadsheet formula; other cells keep their type.
    changed = {c: [csv_cell(v) for v in frame[c]] for c in frame.columns if frame[c].dtype == object}
    changed = {c: v for c, v in changed.items() if v != list(frame[c])}
    if changed:
        frame = frame.copy()
        for c, values in changed.items():
            frame[c] = pd.Series(values, index=frame.index, dtype=object)
    frame.to_csv(buf, index=False)
    return buf.getvalue()


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write via a temporary file in the same folder and rename: never a partial file.
    An existing file keeps its permission bits; a new one gets 0644.

    Inside an open `opcount.atomic.OutputSet` the file joins that set (renamed when the set
    commits, with the others); otherwise it is a set of one, committed now."""
    outputs = current_outputs()
    if outputs is not None:
        return outputs.write(path, data)
    with OutputSet() as own:
        return own.write(path, data)


def check_distinct_outputs(**paths) -> None:
    """Refuse two options naming the same file (the second write would replace the first);
    `paths` maps option names to paths or None. Paths are resolved, so links and hard links count."""
    seen: dict[str, str] = {}  # option name -> resolved path
    for option, path in paths.items():
        if path is None:
            continue
        real = os.path.realpath(path)
        name = "--" + option.replace("_", "-")
        for other, earlier in seen.items():
            both = os.path.exists(real) and os.path.exists(earlier)
            if real == earlier or (both and os.path.samefile(real, earlier)):
                raise InvalidInputError(f"{other} and {name} name the same file {path}")
        seen[name] = real
