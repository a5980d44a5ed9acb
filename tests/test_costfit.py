"""`opcount.analysis.costfit` and `opcount fit`: fits, the exact-interpolation flag, held-out judgement."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from opcount.analysis.costfit import (
    DEFAULT_DEGREE,
    fit_exponential,
    fit_models,
    fit_polynomial,
    fit_sweep,
    format_polynomial,
)
from opcount.analysis.sweep import sweep
from opcount.cli import sweep as cli_sweep
from opcount.errors import InvalidInputError

EQ3 = (2605, 3424, 1676.9, 370.5, 35.583)  # the paper's Eq. 3, ascending powers


@pytest.fixture(scope="module")
def tree_fit():
    return fit_sweep(sweep("2..12", "tree"), "tree", "n_arith", range(2, 7), range(7, 13))


def test_format_is_eq3():
    assert format_polynomial(EQ3) == "N_Arith = 35.583 N^4 + 370.5 N^3 + 1676.9 N^2 + 3424 N + 2605"
    assert format_polynomial([-1, 0, 2.5], "C_Tc") == "C_Tc = 2.5 N^2 + 0 N - 1"
    assert format_polynomial([-3, -2]) == "N_Arith = -2 N - 3"


def test_quartic_through_eq3_is_exact_interpolation():
    """Five points of Eq. 3 give Eq. 3 back, with R^2 = 1: a quartic through five points proves nothing."""
    n = np.arange(2, 7)
    y = sum(a * n**k for k, a in enumerate(EQ3))
    m = fit_polynomial(n, y, 4)
    assert m.params == pytest.approx(EQ3, rel=1e-8)
    assert m.formula == "N_Arith = 35.583 N^4 + 370.5 N^3 + 1676.9 N^2 + 3424 N + 2605"
    assert m.exact_interpolation and m.r2 == pytest.approx(1.0)
    assert "proves nothing" in m.warning
    # The same five points with noise: still R^2 = 1, still exact.
    noisy = fit_polynomial(n, y * np.array([1.3, 0.7, 1.1, 0.9, 1.2]), 4)
    assert noisy.exact_interpolation and noisy.r2 == pytest.approx(1.0)


def test_exact_flag_and_too_few_points():
    n = [2, 3, 4, 5, 6, 7]
    assert not fit_polynomial(n, [1, 4, 9, 16, 25, 37], 4).exact_interpolation
    assert fit_polynomial(n[:2], [1, 4], 1).exact_interpolation
    with pytest.raises(InvalidInputError):
        fit_polynomial(n[:4], [1, 2, 3, 4], 4)
    with pytest.raises(InvalidInputError):
        fit_polynomial(n, [1] * 6, -1)


def test_r2_of_a_line_is_squared_correlation():
    rng = np.random.default_rng(1)
    n = np.arange(1, 21)
    y = 3 * n + rng.normal(0, 4, n.size)
    assert fit_polynomial(n, y, 1).r2 == pytest.approx(np.corrcoef(n, y)[0, 1] ** 2)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-50, 50), min_size=1, max_size=4), st.integers(1, 4))
def test_polynomial_recovers_polynomial_data(coef, extra):
    """Data from a known polynomial: coefficients back, held-out N predicted to round-off."""
    degree = len(coef) - 1
    n = np.arange(2, 2 + degree + 1 + extra)
    y = sum(a * n.astype(float) ** k for k, a in enumerate(coef))
    m = fit_polynomial(n, y, degree)
    assert np.allclose(m.params, coef, atol=1e-6 * (1 + max(map(abs, coef))))
    far = np.arange(20, 25)
    assert np.allclose(m.predict(far), sum(a * far.astype(float) ** k for k, a in enumerate(coef)),
                       rtol=1e-6, atol=1e-6)


def test_exponential_with_offset():
    n = np.arange(1, 10)
    m = fit_exponential(n, 3 * 2.0**n + 50)
    assert m.params == pytest.approx((3, 2, 50), rel=1e-6)
    assert "curve_fit" in m.method and not m.exact_interpolation
    assert m.formula == "N_Arith = 3 * 2^N + 50"


def test_exponential_falls_back_to_log_linear():
    m = fit_exponential([2, 3, 4], [12, 24, 48])  # 3 points cannot fix a, b and c
    assert m.param_names == ("a", "b") and m.params == pytest.approx((3, 2))
    assert "log-linear" in m.method and "not identifiable" in m.method
    assert not m.exact_interpolation
    two = fit_exponential([2, 3], [12, 24])
    assert two.exact_interpolation
    # A straight line: curve_fit finds no finite exponential; the method says which fit was used.
    line = fit_exponential(np.arange(2, 13), 27 * np.arange(2, 13) - 23.0)
    assert line.kind == "exponential" and line.method
    with pytest.raises(InvalidInputError):
        fit_exponential([2, 3, 4], [1, 0, 2])
    with pytest.raises(InvalidInputError):
        fit_exponential([2], [5])


def test_best_model_by_held_out_data():
    n = np.arange(2, 9)
    exp_data = fit_models(n, 2.0**n, [10, 12], [2.0**10, 2.0**12], degree=2)
    assert exp_data.best == "exp"
    lin = fit_models(n, 5 * n + 1.0, [10, 12], [51, 61], degree=1)
    assert lin.best == "poly1"
    assert lin.holdout_errors("poly1")["max_rel_error"] < 1e-9
    assert fit_models(n, 2.0**n).best is None  # nothing held out, nothing to judge


def test_miss_factor_is_symmetric_and_penalises_nonpositive():
    c = fit_models([1, 2, 3, 4], [16, 8, 4, 2], [5, 6], [1, 0.5], degree=1)
    e = c.holdout_errors("poly1")  # the line predicts -2.5 and -7: infinitely wrong
    assert math.isinf(e["geo_mean_miss"]) and math.isinf(e["worst_miss"]) and e["worst_miss_dof"] == 5
    assert c.best == "exp" and c.holdout_errors("exp")["max_rel_error"] < 1e-6
    # Ten times too many and ten times too few miss by the same factor.
    hi = fit_models([1, 2], [1, 2], [3], [0.3], degree=1).holdout_errors("poly1")
    lo = fit_models([1, 2], [1, 2], [3], [30], degree=1).holdout_errors("poly1")
    assert hi["worst_miss"] == pytest.approx(10) and lo["worst_miss"] == pytest.approx(10)
    assert hi["max_rel_error"] == pytest.approx(9) and lo["max_rel_error"] == pytest.approx(0.9)


def test_fit_rejects():
    with pytest.raises(InvalidInputError):
        fit_models([2, 3, 4], [1, 2, 3], [4], [5], degree=1)  # overlap
    with pytest.raises(InvalidInputError):
        fit_models([2, 3, 4], [1, 2, 3], [5], [0], degree=1)
    with pytest.raises(InvalidInputError):
        fit_models([2, 3], [1, 2, 3])
    s = sweep("2..6", "tree")
    with pytest.raises(InvalidInputError):
        fit_sweep(s, "tree", holdout_dofs=[7])  # not swept
    with pytest.raises(InvalidInputError):
        fit_sweep(s, "cse")
    with pytest.raises(InvalidInputError):
        fit_sweep(s, "tree", quantity="bogus")


def test_tree_best_is_exponential_and_quartic_misses_n10(tree_fit):
    """The issue's check: the counts grow exponentially; Eq. 3's quartic misses N = 10 badly."""
    assert tree_fit.best == "exp"
    frame = tree_fit.to_pandas().set_index("N")
    assert frame.loc[10, "set"] == "held-out"
    assert frame.loc[10, "poly4_ratio"] > 5  # the quartic predicts far too few
    assert tree_fit.model("poly4").exact_interpolation
    poly, exp = tree_fit.holdout_errors("poly4"), tree_fit.holdout_errors("exp")
    assert exp["geo_mean_miss"] < poly["geo_mean_miss"]
    assert frame.loc[10, "actual"] == sweep([10], "tree").to_pandas()["n_arith"].iloc[0]


def test_polynomial_forms_are_polynomial():
    """cse and central counts are polynomial in N (one pass over a linear recursion): poly wins there."""
    s = sweep("2..12", ["cse", "central"])
    for form in ("cse", "central"):
        c = fit_sweep(s, form, "n_arith", range(2, 7), range(7, 13))
        assert c.best == "poly4"
        assert c.holdout_errors("poly4")["max_rel_error"] < 1e-9


def test_cost_quantity(tree_fit):
    s = sweep("2..8", "tree", add_cost=1, mul_cost=4)
    c = fit_sweep(s, "tree", "cost", range(2, 7), [7, 8])
    assert list(c.to_pandas()["actual"]) == list(s.to_pandas()["centralized_cost"])
    assert c.model("poly4").formula.startswith("C_Tc = ")


def test_result_objects_serialise(tree_fit):
    doc = json.loads(json.dumps(tree_fit.to_dict(), default=float))
    assert doc["best"] == "exp" and doc["holdout_dofs"] == list(range(7, 13))
    assert {m["name"] for m in doc["models"]} == {"poly4", "exp"}
    assert doc["models"][0]["exact_interpolation"] is True
    frame = tree_fit.to_pandas()
    assert list(frame.columns[:3]) == ["N", "set", "actual"]
    assert {"poly4", "poly4_rel_err", "poly4_ratio", "exp", "exp_rel_err", "exp_ratio"} <= set(frame.columns)
    assert tree_fit.summary()["best extrapolating model"] == "exp"


def test_cli_default_degree_matches_core():
    assert cli_sweep.DEFAULT_DEGREE == DEFAULT_DEGREE


def test_cli_fit(run):
    res = run("fit", "--dof", "2..6", "--holdout", "7..12", "--form", "tree")
    assert res.exit_code == 0
    assert "best extrapolating model" in res.stdout and "exp" in res.stdout
    assert "N_Arith = " in res.stdout and "exact interpolation" in res.stderr
    doc = json.loads(run("fit", "--format", "json").stdout)
    assert doc["fits"][0]["best"] == "exp" and doc["degree"] == 4
    n10 = next(p for p in doc["fits"][0]["points"] if p["N"] == 10)
    assert n10["poly4_ratio"] > 5
    run("fit", "--format", "csv", "--output", "f.csv", "--quantity", "cost", "--degree", "3")
    frame = pd.read_csv("f.csv", comment="#")
    assert list(frame["N"]) == list(range(2, 13)) and "poly3" in frame.columns
    assert "poly3 R^2" in open("f.csv").read()


def test_cli_fit_several_forms_and_no_holdout(run):
    doc = json.loads(run("fit", "--form", "paper", "--form", "cse", "--format", "json").stdout)
    assert [f["label"] for f in doc["fits"]] == ["paper", "cse"]
    doc = json.loads(run("fit", "--dof", "2..8", "--holdout", "none", "--format", "json").stdout)
    assert doc["fits"][0]["holdout_dofs"] == [] and doc["fits"][0]["best"] is None


@pytest.mark.parametrize("args", [["--dof", "2..4"], ["--holdout", "6..8"], ["--dof", "6..2"],
                                  ["--holdout", "x"], ["--quantity", "nope"], ["--degree", "-1"],
                                  ["--log"], ["--plot", "f.gif"]])
def test_cli_fit_bad_input(run, args):
    res = run("fit", *args)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("opcount: error:")
