"""`opcount messages`: every message of one control cycle, in every export format, against what
the schemes send by construction (README, Beyond the paper; the paper's Fig. 5)."""

from __future__ import annotations

import csv
import io
import json

import pytest
from click.testing import CliRunner
from test_spatial import URDFS

from opcount.cli import cli


def _run(*args):
    res = CliRunner().invoke(cli, ["messages", *args])
    assert res.exit_code == 0, res.output
    return res.stdout


def _json(*args):
    return json.loads(_run(*args, "--format", "json"))


@pytest.mark.parametrize("n", [2, 3, 5])
def test_the_papers_scheme_forwards_every_state_hop_by_hop(n):
    # Fig. 5: every K_i needs q, qd, qdd of every joint, forwarded along the chain. Joint j's
    # three scalars cross each link between j and every other joint once: 3 N (N - 1) in all.
    doc = _json("--dof", str(n), "--form", "cse")
    rows = doc["messages"]
    assert doc["scalars_per_cycle"] == 3 * n * (n - 1) == sum(r["scalars"] for r in rows)
    assert {r["sweep"] for r in rows} == {"state"}
    for r in rows:
        low, high = map(int, r["link"].split("-"))
        towards_tip = r["direction"] == "to tip"
        sender = int(r["from"][1:])
        assert sender == (low if towards_tip else high) and r["to"] == f"K{high if towards_tip else low}"
        # towards the tip a link carries the states of every joint at or before its base end
        joints = sorted({int(s.lstrip("qd")) for s in r["carries"]})
        assert joints == (list(range(1, low + 1)) if towards_tip else list(range(high, n + 1)))
        assert r["scalars"] == len(r["carries"]) == 3 * len(joints)


def test_the_recursive_split_sends_one_message_per_link_direction_and_sweep():
    doc = _json("--dof", "4")
    rows = doc["messages"]
    assert [(r["link"], r["direction"], r["sweep"]) for r in rows] == [
        ("1-2", "to tip", "forward"), ("2-3", "to tip", "forward"), ("3-4", "to tip", "forward"),
        ("3-4", "to base", "backward"), ("2-3", "to base", "backward"), ("1-2", "to base", "backward")]
    # backward: K_i+1 sends K_i the angle q_i+1, the force f_i+1 (x, y) and the moment n_i+1
    for r in rows[3:]:
        i = int(r["from"][1:])
        assert r["to"] == f"K{i - 1}" and r["carries"][0] == f"q{i}" and f"n_{i}" in r["carries"]
        assert r["scalars"] == 4
    assert doc["messages_per_cycle"] == 6 and doc["rounds"] == 6


def test_a_central_controller_gathers_states_and_sends_torques_back():
    rows = _json("--dof", "3", "--form", "central", "--topology", "bus")["messages"]
    assert [r["sweep"] for r in rows] == ["state", "state", "torques"]
    assert all(r["link"] == "bus" and r["to"] == "all" for r in rows)
    assert rows[-1]["from"] == "K1" and rows[-1]["carries"] == ["n_2", "n_3"]  # K1 keeps its own torque


def test_every_format_holds_the_same_messages():
    rows = _json("--dof", "3")["messages"]
    text = _run("--dof", "3", "--format", "csv")
    body = [line for line in text.splitlines() if not line.startswith("#")]
    table = list(csv.DictReader(io.StringIO("\n".join(body))))
    assert [(t["link"], t["sweep"], int(t["scalars"]), t["carries"].split()) for t in table] == \
           [(r["link"], r["sweep"], r["scalars"], r["carries"]) for r in rows]
    assert "# scalars_per_cycle: 16" in text
    md = _run("--dof", "3", "--format", "markdown")
    latex = _run("--dof", "3", "--format", "latex")
    terminal = _run("--dof", "3")
    for r in rows:
        assert " ".join(r["carries"]) in md
        assert " ".join(r["carries"]).replace("_", r"\_") in latex
        assert r["carries"][0] in terminal
    assert r"\toprule" in latex and "forward sweep" in terminal


def test_a_urdf_chains_split():
    path, _, tip = URDFS["ur5"]
    doc = _json("--urdf", str(path), "--tip", tip)
    rows = doc["messages"]
    assert len(rows) == 10 and doc["dof"] == 6  # 5 links, one message each way
    for r in rows:
        if r["sweep"] == "backward":  # the angle of the sending joint, then force and moment components
            i = int(r["from"][1:])
            assert r["carries"][0] == f"q{i}"
            assert {s[0] for s in r["carries"][1:]} <= {"f", "n", "F", "N"}


@pytest.mark.parametrize("args, says", [
    (["--dof", "3", "--urdf", "x.urdf"], "not found"),
    (["--dof", "2", "--form", "nope"], "Invalid value for '--form'"),
    (["--dof", "-2"], "cannot be negative"),
])
def test_bad_input_is_one_line(args, says):
    res = CliRunner().invoke(cli, ["messages", *args])
    assert res.exit_code == 2 and says in res.output and len(res.output.strip().splitlines()) == 1


@pytest.mark.parametrize("model", [["--dof", "3"], ["--urdf", str(URDFS["ur5"][0]), "--tip", URDFS["ur5"][2]]],
                         ids=["3R", "ur5"])
def test_every_name_a_message_carries_is_in_the_derive_key(model):
    import re

    carried = {s for r in _json(*model)["messages"] for s in r["carries"]}
    res = CliRunner().invoke(cli, ["derive", "--key", *model, "--format", "json"])
    assert res.exit_code == 0, res.output
    key = json.loads(res.stdout)
    described = {r["name"]: r["description"] for r in key["rows"]}
    assert all(described.values())
    inputs = {s for s in carried if re.fullmatch(r"q(d|dd)?\d+", s)}  # joint states: the symbols key
    assert carried - inputs <= set(described), sorted(carried - inputs - set(described))
    assert "qd_i" in key["symbols"] and "qdd_i" in key["symbols"]
    if "U2xy" in described:  # the chain's U and t names are spelled out in the symbols key too
        assert "U<i><a><b>" in key["symbols"] and "t<i>" in key["symbols"]
