"""`opcount.analysis.sweep` and `opcount sweep`: ranges, the paper's Table 2, agreement with `analyze`."""

import json

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracles import naive_count

from opcount import MAX_DOF, analyze
from opcount.analysis.sweep import SWEEP_COLUMNS, format_dofs, parse_dof_range, sweep
from opcount.counting.forms import FORMS
from opcount.dynamics.newton_euler import derive_program
from opcount.errors import InvalidInputError

TABLE2 = {2: 0.64, 3: 0.66, 4: 0.69, 5: 0.72, 6: 0.75}  # the paper's Table 2


# --- ranges ------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("2..6", (2, 3, 4, 5, 6)),
    ("2,4,8", (2, 4, 8)),
    ("2..4,8", (2, 3, 4, 8)),
    ("5", (5,)),
    (" 3 .. 4 , 1", (1, 3, 4)),
    ("2..4,3", (2, 3, 4)),
    (f"1..{MAX_DOF}", tuple(range(1, MAX_DOF + 1))),
])
def test_parse_dof_range(text, expected):
    assert parse_dof_range(text) == expected


@pytest.mark.parametrize("text", ["6..2", "0..3", "a..b", f"2..{MAX_DOF + 1}", "", "2,,3", "-1", "2.5",
                                  "2...6", "2..", "..6", "two"])
def test_parse_dof_range_rejects(text):
    with pytest.raises(InvalidInputError):
        parse_dof_range(text)


@given(st.integers(1, MAX_DOF), st.integers(1, MAX_DOF))
def test_parse_range_property(a, b):
    lo, hi = min(a, b), max(a, b)
    assert parse_dof_range(f"{lo}..{hi}") == tuple(range(lo, hi + 1))
    assert parse_dof_range(f"{hi},{lo}") == tuple(sorted({lo, hi}))


# --- the paper's numbers -------------------------------------------------------------------------

def test_table2_reproduced():
    frame = sweep("2..6", "paper").to_pandas()
    assert list(frame["N"]) == [2, 3, 4, 5, 6]
    assert {n: round(e, 2) for n, e in zip(frame["N"], frame["eta_d"], strict=True)} == TABLE2


def test_table1_totals_in_sweep_row():
    row = sweep([3], "paper").to_pandas().iloc[0]
    # Table 1 totals: N_A 128, N_M 204, C_T 944, max 480
    assert (row["adds"], row["mults"], row["centralized_cost"], row["max_joint_cost"]) == (128, 204, 944, 480)
    assert row["n_arith"] == 332


@pytest.mark.parametrize("form", FORMS)
def test_rows_agree_with_analyze(form):
    result = sweep("2..6", form, add_cost=2, mul_cost=3)
    for row in result.to_pandas().to_dict("records"):
        r = analyze(row["N"], form=form, add_cost=2, mul_cost=3)
        assert row["adds"] == sum(c.ops.adds for c in r.controllers)
        assert row["mults"] == sum(c.ops.mults for c in r.controllers)
        assert row["n_arith"] == row["adds"] + row["mults"]
        assert row["centralized_cost"] == r.centralized_cost == 2 * row["adds"] + 3 * row["mults"]
        assert row["max_joint_cost"] == r.max_joint_cost
        assert row["eta_d"] == pytest.approx(row["centralized_cost"] / (row["N"] * row["max_joint_cost"]))
        assert row["speedup"] == pytest.approx(row["centralized_cost"] / row["max_joint_cost"])
        assert row["shared_central_cost"] == r.shared_central_cost
        assert row["eta_d_shared"] == pytest.approx(r.eta_d_shared)
        assert row["speedup_shared"] == pytest.approx(r.speedup_shared)
        assert row["controllers"] == (1 if form == "central" else row["N"])


@pytest.mark.parametrize("dof", [2, 3])
def test_tree_n_arith_against_independent_count(dof):
    """N_Arith of the tree form = an independent count of the inlined torques."""
    program = derive_program(dof, "correct")
    total = [0, 0]
    for tau in program.outputs:
        adds, mults = naive_count(program.inline(tau))
        total[0] += adds
        total[1] += mults
    row = sweep([dof], "tree").to_pandas().iloc[0]
    assert (row["adds"], row["mults"]) == tuple(total)


def test_all_forms_and_order():
    result = sweep([2, 3], ["all"])
    assert result.forms == FORMS
    frame = result.to_pandas()
    assert list(frame.columns) == list(SWEEP_COLUMNS)
    assert list(zip(frame["N"], frame["form"], strict=True)) == [(n, f) for n in (2, 3) for f in FORMS]
    assert sweep([2], ["cse", "tree", "cse"]).forms == ("cse", "tree")


def test_paper_note_once():
    result = sweep("2..6", ["paper", "tree"])
    assert len(result.notes) == 1 and "paper" in result.notes[0]
    assert sweep("2..3", "tree").notes == ()


def test_progress_hook_sees_every_analysis():
    seen = []

    def progress(iterable, total, description):
        seen.append(total)
        yield from iterable

    result = sweep("2..4", ["tree", "cse"], progress=progress)
    assert seen == [6] and len(result.results) == 6


def test_huge_counts_exact():
    result = sweep([32], "tree")
    frame = result.to_pandas()
    n_arith = frame["n_arith"].iloc[0]
    assert isinstance(n_arith, int) and n_arith > 2**63
    assert n_arith == sum(c.ops.arith for c in analyze(32).controllers)
    doc = json.loads(json.dumps(result.to_dict()))
    assert doc["rows"][0]["n_arith"] == n_arith


@pytest.mark.parametrize("kwargs", [dict(dofs=[]), dict(dofs=[0]), dict(dofs="6..2"), dict(forms=["nope"]),
                                    dict(forms=[]), dict(add_cost=-1)])
def test_sweep_rejects(kwargs):
    args = {"dofs": [2], "forms": ["tree"], **kwargs}
    with pytest.raises(InvalidInputError):
        sweep(**args)


# --- CLI -----------------------------------------------------------------------------------------

def test_cli_table2_json(run):
    res = run("sweep", "--dof", "2..6", "--form", "paper", "--format", "json")
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert {row["N"]: round(row["eta_d"], 2) for row in doc["rows"]} == TABLE2
    for row in doc["rows"]:
        assert row["centralized_cost"] == analyze(row["N"], form="paper").centralized_cost
    assert res.stderr.count("form 'paper'") == 1


def test_cli_formats(run):
    res = run("sweep", "--dof", "2..4,6", "--form", "paper", "--form", "cse", "--format", "csv", "-o", "s.csv")
    assert res.exit_code == 0
    frame = pd.read_csv("s.csv", comment="#")
    cost = {"centralized_cost", "max_joint_cost", "shared_central_cost"}  # CSV headers carry units
    assert list(frame.columns) == [f"{c} [cost units]" if c in cost else c for c in SWEEP_COLUMNS]
    assert len(frame) == 8
    assert list(frame[frame["form"] == "paper"]["centralized_cost [cost units]"]) == [208, 944, 3147, 23646]
    md = run("sweep", "--dof", "3", "--form", "paper", "--format", "markdown").stdout
    assert md.startswith("| ") and md.split("|")[1].strip() == "N" and " 944 |" in md
    table = run("sweep", "--dof", "3", "--form", "paper").stdout
    assert "944" in table and "480" in table


def test_cli_all_forms(run):
    doc = json.loads(run("sweep", "--dof", "2", "--form", "all", "--format", "json").stdout)
    assert [row["form"] for row in doc["rows"]] == list(FORMS)


def test_cli_sweep_fit(run):
    res = run("sweep", "--dof", "2..6", "--fit", "--holdout", "7..10", "--format", "json")
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert [row["N"] for row in doc["rows"]] == list(range(2, 11))
    assert doc["fits"][0]["best"] == "exp"
    assert "exact interpolation" in res.stderr
    csv = run("sweep", "--dof", "2..6", "--fit", "--holdout", "7..10", "--format", "csv").stdout
    assert "poly4_ratio" in csv.splitlines()[[k for k, line in enumerate(csv.splitlines())
                                               if not line.startswith("#")][0]]


@pytest.mark.parametrize("args", [
    ["--dof", "6..2"], ["--dof", "0..3"], ["--dof", "a..b"], ["--dof", f"2..{MAX_DOF + 1}"], ["--dof", ""],
    ["--dof", "2..4", "--form", "nope"], ["--dof", "2..4", "--holdout", "5..6"],
    ["--dof", "2..4", "--log"], ["--dof", "2..6", "--fit", "--holdout", "5..8"],
    ["--dof", "2..4", "--plot", "out.jpg"], ["--dof", "2..4", "--output", "no/such/dir/x.csv"],
])
def test_cli_bad_input_one_line_exit_2(run, args):
    res = run("sweep", *args)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("opcount: error:") and "Traceback" not in res.stderr


def test_cli_bad_input_keeps_existing_output(run, tmp_path):
    (tmp_path / "keep.csv").write_text("precious\n")
    assert run("sweep", "--dof", "6..2", "--output", "keep.csv").exit_code == 2
    assert (tmp_path / "keep.csv").read_text() == "precious\n"


@given(st.sets(st.integers(1, 40), min_size=1, max_size=12))
def test_format_dofs_is_the_inverse_of_parse(ns):
    assert parse_dof_range(format_dofs(ns)) == tuple(sorted(ns))


def test_fit_refuses_too_few_points_before_sweeping(run):
    for args in (("sweep", "--dof", "2..3", "--fit"), ("fit", "--dof", "2,4,6,8", "--holdout", "3,10")):
        res = run(*args)
        assert res.exit_code == 2 and "cannot fix them" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = run("fit", "--dof", "2,4,6,8", "--holdout", "3,10", "--degree", "3", "--format", "markdown")
    assert res.exit_code == 0
