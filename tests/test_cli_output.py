"""What the user sees: one JSON document on stdout, tables that fit 80 and 100 columns, LaTeX
that compiles, Markdown with right-aligned numbers, units in headers."""

from __future__ import annotations

import json
import os
import pty
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from opcount.analysis.costfit import fit_sweep
from opcount.analysis.sweep import sweep
from opcount.export import format_column

ROOT = Path(__file__).resolve().parents[1]
# The installed opcount, never the source tree in the working folder (it has no opcount/templates).
ENV = {**os.environ, "PYTHONSAFEPATH": "1"}

# Every command with options that exercise its paths; quick ones (a few seconds each).
JSON_RUNS = [
    ["analyze", "--dof", "3"],
    ["analyze", "--dof", "3", "--terms"],
    ["compare", "--dof", "3"],
    ["compare", "--dof", "3", "--time-per-unit", "1e-6", "--hop-latency", "1e-5", "--per-scalar", "1e-7"],
    ["compare", "--dof", "2", "--topology", "bus", "--hop-latency", "1e-5"],
    ["sweep", "--dof", "2..4", "--form", "paper"],
    ["fit", "--dof", "2..6", "--holdout", "7..8", "--form", "central"],
    ["derive", "--dof", "2"],
    ["simulate", "--dof", "2", "--duration", "0.2", "-c", "distributed", "-c", "pid"],
]


def _run(args, **kw):
    return subprocess.run([sys.executable, "-m", "opcount", *args], capture_output=True, text=True, env=ENV,
                          timeout=300, **kw)


@pytest.mark.parametrize("args", JSON_RUNS, ids=lambda a: " ".join(a))
def test_json_stdout_is_one_document(args):
    # A subprocess: a library writing to file descriptor 1 from C is seen here, not by CliRunner.
    res = _run([*args, "--format", "json"])
    assert res.returncode == 0, res.stderr
    json.loads(res.stdout)  # the whole of stdout, nothing before or after the document


def test_json_units_block():
    res = _run(JSON_RUNS[3] + ["--format", "json"])
    doc = json.loads(res.stdout)
    assert doc["units"]["latency"] == "s" and doc["units"]["period"] == "s"
    assert doc["units"]["max_controller_cost"] == "cost units"
    # the paper's 3R tree joint 1 costs 900 units; at the stated 1 us per unit its latency is 900 us
    tree = next(r for r in doc["forms"] if r["form"] == "tree")
    assert tree["latency"] >= 900e-6 and tree["period"] >= 900e-6

def _in_terminal(args, columns: int) -> str:
    """Run under a pseudo-terminal `columns` wide; the text with escape codes removed."""
    master, slave = pty.openpty()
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
    env = {**ENV, "COLUMNS": str(columns), "LINES": "50", "TERM": "xterm"}
    subprocess.run([sys.executable, "-m", "opcount", *args], stdout=slave, stderr=subprocess.DEVNULL, env=env,
                   timeout=300, check=True)
    os.close(slave)
    reader.join(timeout=10)
    os.close(master)
    text = b"".join(chunks).decode("utf-8", "replace").replace("\r\n", "\n")
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)


TABLE_RUNS = [
    ["analyze", "--dof", "3"],
    ["compare", "--dof", "3"],
    ["compare", "--dof", "3", "--time-per-unit", "1e-6"],
    ["sweep", "--dof", "2..6", "--form", "all"],
    ["fit", "--form", "tree", "--form", "central"],
    ["simulate", "--dof", "2", "--duration", "0.2", "-c", "distributed", "-c", "central"],
]


@pytest.mark.parametrize("columns", [80, 100])
@pytest.mark.parametrize("args", TABLE_RUNS, ids=lambda a: " ".join(a))
def test_numbers_never_split_across_lines(args, columns):
    text = _in_terminal(args, columns)
    body = [line for line in text.splitlines() if line.startswith("│")]
    assert body, text
    for line in body:
        cells = [c.strip() for c in line.strip("│").split("│")]
        if not cells[0]:  # a continuation line: some cell of the row above wrapped
            assert not any(re.search(r"\d", c) for c in cells), f"a number wrapped at {columns}:\n{text}"
        for c in cells:  # whole numbers only: no cell ends in a cut-off digit group like '0.655'/'6'
            assert not c.endswith(("…", "...")), line
    # headers break only between words: every header word is a whole known word
    heads = [line for line in text.splitlines() if line.startswith("┃")]
    words = {w for line in heads for cell in line.strip("┃").split("┃") for w in cell.split()}
    assert not words & {"contr", "oller", "laten", "cy", "perio", "paper-ter"}, heads


def test_narrow_terminal_drops_columns_and_all_restores_them():
    narrow = _in_terminal(["sweep", "--dof", "2..3", "--form", "tree"], 80)
    assert max(len(line) for line in narrow.splitlines() if line.startswith("│")) <= 80
    assert "η_d sh" not in narrow
    wide = _in_terminal(["sweep", "--dof", "2..3", "--form", "tree", "--columns", "all"], 80)
    assert "η_d sh" in wide


def test_a_chain_table_fits_a_70_column_terminal():
    # The UR5's table has a sign column the planar arm's lacks: at 70 columns it drops a derived
    # cost column (the rightmost of those analyze may leave out: mult cost; add cost still fits)
    # instead of printing lines the terminal would break inside numbers.
    from test_spatial import URDFS

    path, _, tip = URDFS["ur5"]
    text = _in_terminal(["analyze", "--urdf", str(path), "--tip", tip], 70)
    table = [line for line in text.splitlines() if line.startswith(("┏", "┃", "┡", "│", "└"))]
    assert table and max(len(line) for line in table) <= 70, text
    assert "sign" in text and "C_T" in text and "mult cost" not in text
    assert "479770" in text  # joint 1's tree cost, whole


def test_markdown_right_aligns_numbers_and_names_units():
    res = _run(["compare", "--dof", "3", "--time-per-unit", "1e-6", "--format", "markdown"])
    header, rule = res.stdout.splitlines()[:2]
    cells = [c.strip() for c in header.strip("|").split("|")]
    aligns = [c.strip() for c in rule.strip("|").split("|")]
    assert cells[0] == "form" and not aligns[0].endswith(":")
    assert "latency (µs)" in cells and aligns[cells.index("latency (µs)")].endswith(":")
    # 1 us per cost unit: the tree controller (900 units at joint 1, Table 1) takes 900 us
    tree = next(line for line in res.stdout.splitlines() if line.startswith("| tree"))
    assert float([c.strip() for c in tree.strip("|").split("|")][cells.index("latency (µs)")]) == 900


def test_csv_headers_carry_units():
    res = _run(["simulate", "--dof", "2", "--duration", "0.2", "-c", "pid", "--format", "csv"])
    header = next(line for line in res.stdout.splitlines() if not line.startswith("#"))
    # a name that ends in its unit does not name it twice (ts_ms, not ts_ms [ms])
    assert "ts_ms," in header and "[ms]" not in header
    assert "rms_error [rad]" in header and "cost [cost units]" in header


def test_one_format_per_column():
    assert format_column([12123, 53224.0, 224520.3]) == ["12123", "53224", "224520"]  # not 1.212e+04 beside 53224
    assert format_column([0.6556, 1.967]) == ["0.656", "1.967"]
    assert format_column([900, 163, None]) == ["900", "163", "-"]
    # never scientific notation: fixed point, at most 6 places (JSON and CSV keep every digit)
    assert format_column([1e-14, 0.25]) == ["0.000000", "0.250000"]
    # a quantity's own precision: eta_d always 4 places, whole counts as integers
    assert format_column([0.5, 0.2791], 4, whole=False) == ["0.5000", "0.2791"]
    assert format_column([3.0, 12.0], 1) == ["3", "12"]


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex not installed")
def test_latex_tables_compile(tmp_path):
    tables = [_run(["analyze", "--dof", "3", "--form", "paper", "--format", "latex"]).stdout,
              _run(["compare", "--dof", "3", "--time-per-unit", "1e-6", "--format", "latex"]).stdout,
              _run(["analyze", "--dof", "2", "--terms", "--latex"]).stdout]
    assert all(r"\toprule" in t and r"\bottomrule" in t for t in tables)
    assert "480" in tables[0]  # Table 1: the paper's joint 1 costs 480 units
    doc = ("\\documentclass{article}\\usepackage[utf8]{inputenc}\\usepackage{booktabs}\\usepackage{amsmath}"
           "\\begin{document}\n" + "\n\n".join(tables) + "\n\\end{document}\n")
    (tmp_path / "t.tex").write_text(doc, encoding="utf-8")
    res = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "t.tex"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout[-2000:]
    assert (tmp_path / "t.pdf").exists()


def test_fit_formula_and_straight_line_flag():
    result = sweep(range(2, 9), ["central"])
    c = fit_sweep(result, "central", "n_arith", range(2, 7), range(7, 9), 4)
    # central counts grow as 27 N - 23 (31 at N=2, 58 at N=3): the fitted N^4..N^2 terms are noise
    assert c.model("poly4").formula == "N_Arith = 27 N - 23"
    assert c.model("exp").straight_line
    assert any("straight line in disguise" in n for n in c.notes)
    assert "geo-mean miss" in " ".join(c.summary())


def test_derive_formats_and_key():
    res = _run(["derive", "--dof", "2"])
    assert "key: s_i, c_i: sin q_i, cos q_i" in res.stdout
    doc = json.loads(_run(["derive", "--dof", "2", "--format", "json"]).stdout)
    assert [r["name"] for r in doc["rows"]] == ["tau_1", "tau_2"]
    latex = _run(["derive", "--dof", "2", "--latex"]).stdout
    assert "\\begin{aligned}" in latex  # tau_1 of the 2R arm is long: broken over lines
    assert max(len(line) for line in latex.splitlines() if not line.startswith("%")) < 400


def test_help_lists_whole_summaries():
    res = _run(["--help"], )
    assert not any(line.rstrip().endswith("...") for line in res.stdout.splitlines()[1:])
    assert "Table 1" in res.stdout
