"""The one column-fitting rule, judged from outside: the README's main commands in a real
pseudo-terminal 60, 80 and 100 columns wide (its window size set, no COLUMNS) and piped with
COLUMNS=80. No line is longer than the width, every table border is whole, and every number of
the table's data (its CSV, the same rows and summary in full precision) is printed whole, unless
its column is named in the note of what was left out."""

from __future__ import annotations

import csv
import fcntl
import io
import math
import os
import pty
import re
import struct
import subprocess
import sys
import termios
import threading
from functools import cache

import pytest
from rich.cells import cell_len
from test_spatial import URDFS

ENV = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
ENV.update(PYTHONSAFEPATH="1", TERM="xterm")
UR5, _, UR5_TIP = URDFS["ur5"]

# The README's main commands (quick variants of its examples).
RUNS = [
    ["analyze", "--dof", "3", "--form", "paper"],
    ["sweep", "--dof", "2..6", "--form", "paper"],
    ["sweep", "--dof", "2..4", "--form", "all"],
    ["compare", "--dof", "3"],
    ["compare", "--dof", "3", "--time-per-unit", "1e-6", "--hop-latency", "1e-5"],
    ["sweep", "--dof", "2..6", "--fit", "--holdout", "7..9"],
    ["fit", "--dof", "2..6", "--holdout", "7..9", "--form", "tree"],
    ["simulate", "--dof", "2", "--duration", "0.2"],
    ["analyze", "--urdf", str(UR5), "--tip", UR5_TIP],
    ["compare", "--urdf", str(UR5), "--tip", UR5_TIP],
    ["messages", "--urdf", str(UR5), "--tip", UR5_TIP],
]
WIDTHS = [60, 80, 100]
_ESC = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b\][^\x07]*\x07")


def _clean(raw: bytes) -> str:
    text = _ESC.sub("", raw.decode("utf-8", "replace")).replace("\r\n", "\n")
    return "\n".join(line.rsplit("\r", 1)[-1] for line in text.split("\n"))  # a progress bar redrawn in place


def in_pty(args, columns: int) -> str:
    """stdout and stderr of `opcount ARGS` on a terminal `columns` wide."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, columns, 0, 0))
    chunks: list[bytes] = []

    def read():
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    res = subprocess.run([sys.executable, "-m", "opcount", *args], stdin=slave, stdout=slave, stderr=slave,
                         env=ENV, timeout=300)
    os.close(slave)
    reader.join(timeout=10)
    os.close(master)
    assert res.returncode == 0
    return _clean(b"".join(chunks))


def piped(args, columns: int | None, fmt: str = "table") -> str:
    env = dict(ENV, **({"COLUMNS": str(columns)} if columns else {}))
    res = subprocess.run([sys.executable, "-m", "opcount", *args, "--format", fmt], capture_output=True,
                         env=env, timeout=300, stdin=subprocess.DEVNULL)
    assert res.returncode == 0, res.stderr
    return res.stdout.decode() + ("" if fmt != "table" else res.stderr.decode())


@cache
def _csv(args: tuple) -> str:
    return piped(list(args), None, "csv")


def table_data(args):
    """The table's numbers in full precision: {column: [values]} and the summary {key: value}."""
    text = _csv(tuple(args))
    summary, rows = {}, []
    for line in text.splitlines():
        if line.startswith("# ") and not line.startswith("# note:"):
            key, _, value = line[2:].partition(": ")
            summary[key] = value
        elif not line.startswith("#"):
            rows.append(line)
    reader = list(csv.reader(io.StringIO("\n".join(rows))))
    header = [h.split(" [")[0] for h in reader[0]]
    return {h: [r[i] for r in reader[1:]] for i, h in enumerate(header)}, summary


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return None


def _decimals(text: str) -> int:
    mantissa, _, exponent = text.lower().partition("e")
    places = len(mantissa.partition(".")[2])
    return places - int(exponent or 0)


def shown_as(value: float, cell: str) -> bool:
    """`cell` is `value` rounded as printed, in s, ms, µs or ns for a time."""
    x = _number(cell)
    if x is None:
        return False
    tolerance = 0.5 * 10.0 ** -_decimals(cell) * (1 + 1e-9) + 1e-12
    return any(abs(x - value * scale) <= tolerance for scale in (1, 1e3, 1e6, 1e9))


def dropped_names(text: str) -> set[str]:
    """The column names the note says were left out."""
    flat = " ".join(text.split())
    m = re.search(r"columns left out to fit \d+ columns: (.*?); --columns all", flat)
    return {x.strip() for x in m.group(1).split(",")} if m else set()


def check_fits(text: str, width: int, args) -> None:
    lines = text.splitlines()
    long = [line for line in lines if cell_len(line.rstrip()) > width]
    assert not long, f"lines wider than {width}:\n" + "\n".join(long)
    # Borders intact: each table line ends with the right border and a table's lines are of one width.
    ends = {"┏": "┓", "┃": "┃", "┡": "┩", "│": "│", "└": "┘"}
    block: list[str] = []
    for line in lines + [""]:
        line = line.rstrip()
        if line[:1] in ends:
            assert line.endswith(ends[line[0]]), f"broken border at {width}: {line!r}\n{text}"
            block.append(line)
        elif block:
            assert len({cell_len(x) for x in block}) == 1, "\n".join(block)
            block = []
    # No cropped number: every number of a shown column appears as a whole cell, and every
    # numeric cell printed is one of the data's numbers.
    columns, summary = table_data(args)
    gone = dropped_names(text)
    cells = [c.strip() for line in lines if line.startswith("│") for c in line.strip("│").split("│")]
    numbers = [c for c in cells if _number(c) is not None]
    assert numbers, text
    data = [float(v) for name, values in columns.items() if name not in gone for v in values
            if _number(v) is not None and math.isfinite(float(v))]
    for name, values in columns.items():
        if name in gone:
            continue
        for v in values:
            x = _number(v)
            if x is None or not math.isfinite(x):
                continue
            assert any(shown_as(x, c) for c in numbers), f"{name} = {v} not shown whole at {width}:\n{text}"
    for c in numbers:
        assert any(shown_as(x, c) for x in data), f"cell {c!r} is no number of the table at {width}:\n{text}"
    words = text.split()
    for key, value in summary.items():
        x = _number(value)
        if x is not None and math.isfinite(x):
            assert any(shown_as(x, w) for w in words), f"{key} = {value} not shown whole at {width}:\n{text}"


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("args", RUNS, ids=lambda a: " ".join(x for x in a if "/" not in x))
def test_a_terminal_table_fits_and_keeps_every_number(args, width):
    check_fits(in_pty(args, width), width, args)


@pytest.mark.parametrize("args", RUNS, ids=lambda a: " ".join(x for x in a if "/" not in x))
def test_piped_output_honours_columns(args):
    check_fits(piped(args, 80), 80, args)


def test_piped_without_columns_prints_the_whole_table():
    text = piped(["sweep", "--dof", "2..3"], None)
    assert "η_d sh" in text and "left out" not in text


def test_columns_all_prints_parts_that_fit():
    text = in_pty(["sweep", "--dof", "2..3", "--columns", "all"], 60)
    assert max(cell_len(line.rstrip()) for line in text.splitlines()) <= 60
    assert text.count("┏") >= 2 and "η_d sh" in text and "speedup sh" in text and "left out" not in text
