"""The paper's published numbers as expectations (Tables 1-4); the code derives them."""

import pytest

from opcount import analyze
from opcount.analysis.analyze import AnalysisResult


def rows(result: AnalysisResult):
    return [(c.ops.adds, c.ops.mults) for c in result.controllers]


def test_table1_paper_form():
    r = analyze(3, form="paper")
    assert rows(r) == [(64, 104), (50, 78), (14, 22)]
    assert r.joint_costs == [480, 362, 102]
    assert r.centralized_cost == 944
    assert r.max_joint_cost == 480
    assert round(r.eta_d, 2) == 0.66


def test_tree_form_3r_joint1_is_correct_count():
    r = analyze(3, form="tree")
    assert rows(r) == [(124, 194), (50, 78), (14, 22)]


@pytest.mark.parametrize("dof, eta", [(2, 0.64), (3, 0.66), (4, 0.69), (5, 0.72), (6, 0.75)])
def test_table2_eta_d(dof, eta):
    assert round(analyze(dof, form="paper").eta_d, 2) == eta


def test_table4_rows_1_and_3():
    r = analyze(3, form="paper-terms")
    assert rows(r)[0] == (30, 40)
    assert rows(r)[2] == (6, 8)
    assert r.joint_costs[0] == 190 and r.joint_costs[2] == 38


def test_other_cost_weights():
    r = analyze(3, form="paper", add_cost=2, mul_cost=3)
    assert r.joint_costs == [2 * 64 + 3 * 104, 2 * 50 + 3 * 78, 2 * 14 + 3 * 22]
    r = analyze(3, form="paper", add_cost=0.5, mul_cost=1.5)
    assert r.joint_costs[0] == pytest.approx(0.5 * 64 + 1.5 * 104)
