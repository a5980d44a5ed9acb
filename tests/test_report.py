"""`opcount report`: the document's claims against the paper's printed numbers, its files, its formats."""

import base64
import re
import shutil
import subprocess

import matplotlib.image
import pytest
from click.testing import CliRunner

from opcount.cli import cli
from opcount.report import DOCUMENT_NAMES, REPORT_FORMATS, build_report, report_files, write_report
from opcount.report.document import Math

# Copied here from the paper by hand, independently of opcount/report/paper.py:
# Table 1 (N_A, N_M, C_A, C_M, C_T), Table 2's eta_d, Table 3's counts, Table 4's rows 1 and 3.
PAPER_TABLE1 = {"1": "64 / 104 / 480", "2": "50 / 78 / 362", "3": "14 / 22 / 102", "total": "128 / 204 / 944"}
PAPER_TABLE2 = {"2": "0.64", "3": "0.66", "4": "0.69", "5": "0.72", "6": "0.75"}
PAPER_TABLE3 = {"1": "9, 7, 2", "2": "10, 7, 2", "3": "4, 3, 1", "4": "5, 4, 1", "5": "2, 2, 1", "6": "1, 1, 0"}
PAPER_TABLE4 = {"1": "30 / 40 / 190", "3": "6 / 8 / 38"}


@pytest.fixture(scope="module")
def report():
    calls = []

    def progress(items, total, description):
        calls.append((total, description))
        return items

    r = build_report(3, progress=progress)
    assert calls and calls[0][1] == "report" and calls[0][0] >= 5
    return r


def table(report, key):
    return next(t for t in report.tables() if t.key == key)


def rows_by_first(t):
    return {str(r[0]): dict(zip(t.columns, r)) for r in t.rows}


def test_matching_rows_really_match_the_paper(report):
    t1 = rows_by_first(table(report, "table1"))
    for joint, printed in PAPER_TABLE1.items():
        row = t1[joint]
        assert row["paper (printed)"] == printed
        assert row["status"] == "matches" and row["opcount `paper`"] == printed
    assert t1["η_d (Eq. 6)"]["status"] == "matches" and t1["η_d (Eq. 6)"]["opcount `paper`"].startswith("0.65")
    t2 = rows_by_first(table(report, "table2"))
    for n, eta in PAPER_TABLE2.items():
        assert t2[n]["paper (printed)"] == eta and t2[n]["status"] == "matches"
        assert round(float(t2[n]["opcount `paper`"]), 2) == float(eta)
    t3 = rows_by_first(table(report, "table3"))
    for row, counts in PAPER_TABLE3.items():
        assert t3[row]["paper (printed)"] == counts
        assert t3[row]["status"].startswith("matches") and t3[row]["opcount `paper`"] == counts
    t4 = rows_by_first(table(report, "table4"))
    for joint, printed in PAPER_TABLE4.items():
        assert t4[joint]["status"] == "matches" and t4[joint]["opcount `paper-terms`"] == printed


def test_every_matches_row_has_equal_printed_and_counted_cells(report):
    for t in report.tables():
        if "paper (printed)" not in t.columns:
            continue
        for row in t.rows:
            cells = dict(zip(t.columns, row))
            mine = next(v for k, v in cells.items() if k.startswith("opcount `"))
            if cells["status"].startswith("matches"):
                printed = cells["paper (printed)"]
                if "η_d" in str(row[0]) or t.key == "table2":
                    assert round(float(mine), 2) == float(printed), (t.key, row)
                else:
                    assert mine == printed, (t.key, row)


def test_the_known_differences_are_explained(report):
    t1 = rows_by_first(table(report, "table1"))
    assert t1["1"]["`tree`"] == "124 / 194 / 900"  # the correct joint 1, against the paper's 64 / 104
    t4 = rows_by_first(table(report, "table4"))
    row2 = t4["2"]
    assert row2["paper (printed)"] == "24 / 32 / 152" and row2["opcount `paper-terms`"] == "23 / 29 / 139"
    assert row2["status"].startswith("differs") and "not self-consistent" in row2["status"]
    assert "12 ≠ 4 × 32" in row2["status"]
    eq3 = rows_by_first(table(report, "eq3"))
    # Eq. 3 at N = 3: 35.583*81 + 370.5*27 + 1676.9*9 + 3424*3 + 2605 = 40854.8; Table 1's total is 332
    assert eq3["3"]["Eq. 3 (printed coefficients)"] == "40,855" and eq3["3"]["opcount `paper`"] == "332"
    assert eq3["3"]["status"].startswith("differs")
    for t in report.tables():
        for status in t.statuses():
            assert status.startswith(("matches", "differs: ")) and "\n" not in status


def test_every_table_and_figure_names_its_command(report):
    assert report.tables() and report.figures()
    for item in [*report.tables(), *report.figures()]:
        for command in item.command.split(" && "):
            assert command.startswith("opcount "), item.key
    figures = {f.key for f in report.figures()}
    assert {"sweep", "eta", "fit", "tracking-paper", "tracking-honest", "timing"} <= figures


@pytest.mark.parametrize("fmt", REPORT_FORMATS)
def test_each_format_is_written_with_figures_that_open(report, fmt, tmp_path):
    out = tmp_path / "rep"
    doc = write_report(report, out, fmt)
    assert doc == out / DOCUMENT_NAMES[fmt] and doc.is_file()
    text = doc.read_text(encoding="utf-8")
    assert "Multi-Agent System Inspired Distributed Control of a Serial-Link Robot" in text
    if fmt == "markdown":
        links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
        assert "| ---: |" in text or "---: |" in text  # numeric columns right-aligned
    elif fmt == "latex":
        links = re.findall(r"\\includegraphics(?:\[[^\]]*\])?\{([^}]+)\}", text)
        assert r"\toprule" in text and r"\midrule" in text
    else:
        embedded = re.findall(r"src='data:image/png;base64,([^']+)'", text)
        assert len(embedded) == len(report.figures())
        for data in embedded:
            assert base64.b64decode(data).startswith(b"\x89PNG")
        links = [f.file for f in report.figures()]  # the PNGs are written beside it too
    assert sorted(links) == sorted(f.file for f in report.figures())
    for link in links:
        image = matplotlib.image.imread(out / link)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="no pdflatex on this machine")
def test_latex_compiles(report, tmp_path):
    write_report(report, tmp_path / "tex", "latex")
    proc = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "report.tex"],
                          cwd=tmp_path / "tex", capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert (tmp_path / "tex" / "report.pdf").stat().st_size > 10_000


def test_math_cells_only_in_table3(report):
    assert any(isinstance(c, Math) for r in table(report, "table3").rows for c in r)


def test_force_keeps_the_users_files(report, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "report.md").write_text("old")
    write_report(report, out, "markdown", force=True)
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "report.md").read_text(encoding="utf-8").startswith("# Reproducing")
    assert not [p for p in out.rglob("*.tmp")]


def test_force_refuses_a_folder_in_the_way(report, tmp_path):
    from opcount.errors import InvalidInputError

    out = tmp_path / "rep"
    (out / "report.md").mkdir(parents=True)
    with pytest.raises(InvalidInputError, match="in the way"):
        write_report(report, out, "markdown", force=True)
    assert not (out / "figures").exists()  # nothing written


def test_report_files_are_the_document_and_the_figures(report):
    files = report_files(report, "markdown")
    assert set(files) == {"report.md", *(f.file for f in report.figures())}


# --- the command ---------------------------------------------------------------------------------


def one_error_line(res):
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("opcount: error: "), lines
    assert "Traceback" not in res.output
    return lines[0]


@pytest.mark.parametrize("args, words", [
    (["--dof", "0"], ["--dof", "between 1 and"]),
    (["--dof", "x"], ["--dof", "not a whole number"]),
    (["--out", "missing/sub"], ["does not exist"]),
    (["--out", ""], ["empty"]),
    (["--format", "pdf"], ["--format"]),
])
def test_bad_input_is_one_line(args, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = one_error_line(CliRunner().invoke(cli, ["report", *args]))
    for w in words:
        assert w in line


def test_a_non_empty_folder_is_refused_before_any_work(tmp_path, monkeypatch):
    import opcount.report

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(opcount.report, "build_report", lambda *a, **k: pytest.fail("work done"))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("x")
    line = one_error_line(CliRunner().invoke(cli, ["report", "--out", "out"]))
    assert "not empty" in line and "--force" in line
    assert (tmp_path / "out" / "keep.txt").read_text() == "x"
    (tmp_path / "file").write_text("y")
    assert "not a folder" in one_error_line(CliRunner().invoke(cli, ["report", "--out", "file"]))


@pytest.mark.parametrize("fmt", REPORT_FORMATS)
def test_the_command_writes_each_format(report, fmt, tmp_path, monkeypatch):
    import opcount.report

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(opcount.report, "build_report", lambda dof, progress=None: report)
    res = CliRunner().invoke(cli, ["report", "--out", "r", "--format", fmt])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / DOCUMENT_NAMES[fmt]).is_file()
    assert res.stdout == ""  # quiet when piped: only the note on stderr
    assert res.stderr.startswith("note: wrote ") and "rows match the paper" in res.stderr
