"""`opcount compare` with the timing options, through click's CliRunner."""

import json

import pandas as pd
import pytest


def test_json_latency_and_period_per_form(run):
    res = run("compare", "--dof", "3", "--time-per-unit", "1", "--hop-latency", "100", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    rows = {r["form"]: r for r in doc["forms"]}
    assert set(rows) == {"tree", "paper", "paper-terms", "cse", "central", "recursive", "balanced-period",
                         "balanced-latency"}
    # the hand formulas of tests/test_timing.py with T = 1, H = 100, S = 0
    assert (rows["recursive"]["latency"], rows["recursive"]["period"]) == (563, 100)
    assert (rows["central"]["latency"], rows["central"]["period"]) == (563, 163)
    assert (rows["cse"]["latency"], rows["cse"]["period"]) == (363, 163)
    assert "cse" in doc["best_latency"].split(", ")
    assert "recursive" in doc["best_period"].split(", ")
    assert doc["balanced_period"]["bound"] == 100  # MILP for N <= 4
    assert "wrong torques" in res.stderr


def test_csv_table_and_bus(run):
    res = run("compare", "--dof", "2", "--hop-latency", "10", "--topology", "bus", "--format", "csv", "-o", "t.csv")
    assert res.exit_code == 0, res.output
    frame = pd.read_csv("t.csv", comment="#")
    assert list(frame.columns[:3]) == ["form", "latency [s]", "period [s]"]  # CSV headers carry units
    assert "balanced-period" in set(frame["form"])
    assert "# best_period:" in open("t.csv").read()


def test_plot_is_written(run):
    res = run("compare", "--dof", "2", "--hop-latency", "50", "--form", "cse", "--form", "recursive",
              "--plot", "sweep.png", "--format", "markdown")
    assert res.exit_code == 0, res.output
    with open("sweep.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert "| recursive" in res.stdout


def test_without_timing_options_the_count_table_is_unchanged(run):
    res = run("compare", "--dof", "3", "--format", "json")
    doc = json.loads(res.stdout)
    assert "recursive" in doc["forms"] and "latency" not in res.stdout


@pytest.mark.parametrize("args", [
    ["--hop-latency", "-1"], ["--time-per-unit", "abc"], ["--per-scalar", "inf"],
    ["--plot", "figure.txt"], ["--plot", "no/such/dir/f.png"], ["--topology", "ring"],
])
def test_bad_timing_input_one_line_exit_2(run, args):
    with open("keep.png", "wb") as f:
        f.write(b"old")
    res = run("compare", "--dof", "3", *args)
    assert res.exit_code == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert open("keep.png", "rb").read() == b"old"
