"""Input edges of the public API: every function in opcount.__all__ answers bad arguments with
InvalidInputError (one message), deep TOML nesting is one line, one rule for non-finite states."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from click.testing import CliRunner

import opcount
from opcount.cli import cli
from opcount.errors import InvalidInputError
from opcount.model.arm import check_vector


def test_deeply_nested_toml_is_one_line(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("masses = " + "[" * 500 + "1" + "]" * 500 + "\nlengths = [1]\n")
    with pytest.raises(InvalidInputError, match="nested too deeply"):
        opcount.load_params(path)
    limit = sys.getrecursionlimit()  # the refusal must not depend on the interpreter's limit
    sys.setrecursionlimit(20_000)
    try:
        with pytest.raises(InvalidInputError, match="nested too deeply"):
            opcount.load_params(path)
    finally:
        sys.setrecursionlimit(limit)
    result = CliRunner().invoke(cli, ["analyze", "--params", str(path)])
    assert result.exit_code == 2 and "nested too deeply" in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_moderately_nested_toml_is_refused_as_not_numbers(tmp_path):
    path = tmp_path / "nested.toml"
    path.write_text("masses = " + "[" * 3 + "1" + "]" * 3 + "\nlengths = [1]\n")
    with pytest.raises(InvalidInputError, match="numbers only"):
        opcount.load_params(path)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_states_are_refused_alike(bad):
    arm = opcount.default_arm(2)
    with pytest.raises(InvalidInputError, match="non-finite"):
        opcount.inverse_dynamics(arm, [bad, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="non-finite"):
        opcount.inverse_dynamics(arm, [0.0, 0.0], [0.0, bad], [0.0, 0.0])


@pytest.mark.parametrize("bad", [
    np.array([1 + 1j, 0]), [1j, 0.0], np.array([1.0, 2.0], dtype=object), np.array([True, False]),
    ["1", "2"], np.array(["a", "b"]), [[0.0, 0.0]], [0.0], "ab", None,
])
def test_complex_object_and_other_arrays_are_refused(bad):
    with pytest.raises(InvalidInputError):
        check_vector("q", bad, 2)
    with pytest.raises(InvalidInputError):
        opcount.inverse_dynamics(opcount.default_arm(2), bad, [0.0, 0.0], [0.0, 0.0])


def test_integer_and_float_arrays_still_pass():
    assert check_vector("q", np.array([1, 2]), 2) == [1.0, 2.0]
    assert check_vector("q", (0.5, np.float32(0.25)), 2) == [0.5, 0.25]


BAD = [None, 5, 1.5, "x", b"x", [[1]], {"a": 1}, object(), 1 + 2j, 10 ** 400, float("nan"), True]
IDS = [type(b).__name__ + str(i) for i, b in enumerate(BAD)]


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_sweep_bad_arguments(bad):
    for kwargs in ({"dofs": bad}, {"dofs": [2], "forms": bad}, {"dofs": [2], "add_cost": bad}):
        if ("forms" in kwargs and bad is None) or ("add_cost" in kwargs and bad in (5, 1.5)):
            continue  # valid arguments
        with pytest.raises(InvalidInputError):
            opcount.sweep(**kwargs)


def test_sweep_of_an_int_names_what_it_wants():
    with pytest.raises(InvalidInputError, match="sequence of whole numbers or a range text"):
        opcount.sweep(5)


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_derive_program_bad_arguments(bad):
    for args in ((bad,), (2, bad), (2, "correct", bad)):
        if args in ((2, "correct", True), (5,)):
            continue  # valid arguments
        with pytest.raises(InvalidInputError):
            opcount.derive_program(*args)


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_fit_models_bad_arguments(bad):
    good_n, good_y = [2, 3, 4, 5, 6, 7], [10, 20, 40, 80, 160, 320]
    calls = [lambda: opcount.fit_models(good_n, [bad] * 6), lambda: opcount.fit_models(bad, good_y),
             lambda: opcount.fit_models(good_n, good_y, [8], [bad])]
    if not isinstance(bad, (int, float)) or isinstance(bad, bool) or bad != bad or bad > 1e300:
        for call in calls[:1] + calls[2:]:
            with pytest.raises(InvalidInputError):
                call()
    with pytest.raises(InvalidInputError):
        calls[1]()


def test_fit_models_huge_counts_are_one_message():
    with pytest.raises(InvalidInputError, match="too large"):
        opcount.fit_models([2, 3, 4, 5, 6], [10 ** 400] * 5, degree=2)


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_fit_sweep_bad_arguments(bad):
    result = opcount.sweep([2, 3, 4, 5, 6, 7], "paper")
    for call in (lambda: opcount.fit_sweep(bad, "paper"), lambda: opcount.fit_sweep(result, bad),
                 lambda: opcount.fit_sweep(result, "paper", bad),
                 *([] if bad is None else [lambda: opcount.fit_sweep(result, "paper", fit_dofs=bad)]),
                 lambda: opcount.fit_sweep(result, "paper", holdout_dofs=bad)):
        with pytest.raises(InvalidInputError):
            call()


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_other_public_functions_bad_arguments(bad):
    calls = [lambda: opcount.analyze(2, bad), lambda: opcount.parse_dof_range(bad),
             lambda: opcount.PlanarArm(bad, [1.0])]
    if bad != 5:  # 5 is a valid N
        calls += [lambda: opcount.analyze(bad), lambda: opcount.default_arm(bad)]
    for call in calls:
        with pytest.raises(InvalidInputError):
            call()
