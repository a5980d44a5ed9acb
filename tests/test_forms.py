"""Repeated-term elimination (issue 3): Table 3 and 4, cse/central honesty, growth, compare exports."""

import json
import math

import numpy as np
import pandas as pd
import pytest
import sympy as sp
from click.testing import CliRunner
from oracles import rnea

from opcount import PlanarArm, analyze
from opcount.analysis.comparison import compare_forms
from opcount.cli import cli
from opcount.counting.terms import repeated_terms
from opcount.dynamics.evaluate import compile_program
from opcount.dynamics.newton_euler import derive_program
from opcount.dynamics.program import Program


def test_table3_terms_and_counts_from_the_report():
    report = repeated_terms(3, "paper")
    rows = {t.table3_row: t for t in report.terms if t.table3_row}
    assert {k: rows[k].counts for k in rows} == {
        1: (9, 7, 2), 2: (10, 7, 2), 3: (4, 3, 1), 4: (5, 4, 1), 5: (2, 2, 1), 6: (1, 1, 0)}
    S = {s.name: s for s in derive_program(3).inputs}
    l1, l2, l3, g, qd1, qd2, qd3 = (S[k] for k in ("l1", "l2", "l3", "g", "qd1", "qd2", "qd3"))
    qdd1, qdd2, qdd3, s1, c1 = (S[k] for k in ("qdd1", "qdd2", "qdd3", "s1", "c1"))
    expected = {
        1: -l1 * qd1**2 + s1 * g,
        2: l1 * qdd1 + c1 * g,
        3: l2 * (qd1 + qd2) ** 2,  # the paper prints it with its minus sign
        4: l2 * (qdd1 + qdd2),
        5: l3 * (qdd1 + qdd2 + qdd3),  # the paper's row 5 prints l2 where l3 is meant
        6: l3 * (qd1 + qd2 + qd3) ** 2,
    }
    for k, expr in expected.items():
        assert sp.expand(rows[k].expression - expr) == 0, k
    # every listed term really repeats
    assert all(sum(t.counts) >= 2 for t in report.terms)


def test_table4_joint2_is_what_the_rules_give():
    # The paper's 24/32 for joint 2 is not self-consistent (C_M printed as 12); the same rules
    # that give rows 1 and 3 exactly give this (the hand count in test_independent_paper.py too).
    r = analyze(3, form="paper-terms")
    assert (r.controllers[1].ops.adds, r.controllers[1].ops.mults) == (23, 29)


@pytest.mark.parametrize("dof", range(1, 21))
def test_cse_never_costs_more_than_tree_and_central_never_more_than_sum(dof):
    tree = analyze(dof, "tree")
    cse = analyze(dof, "cse")
    central = analyze(dof, "central")
    for t, c in zip(tree.joint_costs, cse.joint_costs):
        assert c <= t
    assert central.centralized_cost <= cse.centralized_cost
    # Every quantity is an ancestor of tau_1: joint 1's cse controller is the central controller.
    assert cse.joint_costs[0] == central.centralized_cost


def test_sympy_cse_finds_nothing_beyond_the_named_quantities():
    for dof in (3, 8):
        for law in (False, True):
            replacements, _ = sp.cse([q.expr for q in derive_program(dof, control_law=law).quantities])
            assert replacements == []


def _per_joint_function(program, j):
    tau = program.outputs[j]
    sub = Program(program.dof, program.variant, program.inputs, tuple(program.ancestors([tau])), (tau,))
    return compile_program(sub)


@pytest.mark.parametrize("dof", range(1, 21))
def test_reduced_programs_evaluate_to_tree_and_pinocchio(dof):
    rng = np.random.default_rng(dof)
    arm = PlanarArm(rng.uniform(0.5, 5, dof), rng.uniform(0.2, 2, dof), 9.81)
    q, qd, qdd = (rng.uniform(-2, 2, dof) for _ in range(3))
    program = derive_program(dof)
    args = (list(q), list(qd), list(qdd), list(arm.masses), list(arm.lengths), arm.gravity)
    central = np.array(compile_program(program)(*args))
    per_joint = np.array([_per_joint_function(program, j)(*args)[0] for j in range(dof)])
    expected = rnea(arm.masses, arm.lengths, arm.gravity, q, qd, qdd)
    scale = max(1.0, np.abs(expected).max())
    assert np.allclose(per_joint, central, rtol=0, atol=1e-12 * scale)
    assert np.allclose(central, expected, rtol=0, atol=1e-9 * scale)
    if dof <= 6:  # the inlined tree itself, evaluated as one expression (28k operations at N = 6)
        values = dict(zip([*program.inputs], [*q, *qd, *arm.masses, *arm.lengths, arm.gravity,
                                              *np.sin(q), *np.cos(q), *qdd]))
        for j, tau in enumerate(program.outputs):
            tree_value = float(program.inline(tau).xreplace(values))
            assert math.isclose(tree_value, per_joint[j], rel_tol=1e-12, abs_tol=1e-12 * scale)


def test_growth_polynomial_for_shared_forms_exponential_for_tree():
    dofs = range(3, 31)
    central = [analyze(n, "central").centralized_cost for n in dofs]
    cse_sum = [analyze(n, "cse").centralized_cost for n in dofs]
    tree = [analyze(n, "tree").joint_costs[0] for n in dofs]
    assert len(set(np.diff(central))) == 1  # linear in N
    assert len(set(np.diff(cse_sum, 2))) == 1  # quadratic in N
    ratios = [b / a for a, b in zip(tree, tree[1:])]
    assert min(ratios[5:]) > 3.9  # joint 1's tree grows like 4^N


def test_compare_exports(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    res = runner.invoke(cli, ["compare", "--dof", "3", "--format", "json"])
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    single = json.loads(runner.invoke(cli, ["analyze", "--dof", "3", "--form", "cse", "--format", "json"]).stdout)
    units = single.pop("units")  # compare states them once, for every form
    assert set(units.items()) <= set(doc["units"].items())
    assert set(doc["forms"]) >= {"tree", "paper", "paper-terms", "cse", "central"}
    for form_doc in doc["forms"].values():
        assert set(single) <= set(form_doc)
    assert doc["forms"]["cse"] == single
    md = runner.invoke(cli, ["compare", "--dof", "3", "--format", "markdown"]).stdout
    assert md.startswith("| quantity") and "η_d sh" in md and "| C_T1 (cu)" in md
    assert runner.invoke(cli, ["compare", "--dof", "3", "--format", "csv", "-o", "c.csv"]).exit_code == 0
    frame = pd.read_csv("c.csv", comment="#").set_index("quantity")
    assert frame.loc["joint_1", "paper"] == 480 and frame.loc["centralized_cost", "paper"] == 944
    assert frame.loc["shared_central_cost", "tree"] == frame.loc["centralized_cost", "central"]


def test_compare_object_matches_analyze():
    comp = compare_forms(4, ("tree", "cse"))
    frame = comp.to_pandas().set_index("quantity")
    assert frame.loc["max_joint_cost", "tree"] == analyze(4, "tree").max_joint_cost


def test_terms_cli_all_formats(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    res = runner.invoke(cli, ["analyze", "--dof", "3", "--form", "paper", "--terms", "--format", "json"])
    doc = json.loads(res.stdout)
    row1 = next(t for t in doc["terms"] if t["table3_row"] == 1)
    assert row1["counts"] == [9, 7, 2]
    latex = runner.invoke(cli, ["analyze", "--dof", "3", "--form", "paper", "--terms", "--latex",
                                "--format", "markdown"]).stdout
    assert "\\dot" in latex or "qd_{1}" in latex or "l_{1}" in latex
    csv = runner.invoke(cli, ["analyze", "--dof", "3", "--terms", "--format", "csv"]).stdout
    assert csv.splitlines()[0].startswith("term,expression")
