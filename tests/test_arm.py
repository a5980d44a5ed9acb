import math

import pytest

from opcount import InvalidInputError, PlanarArm, default_arm, load_params


def test_defaults_are_the_papers_arm():
    arm = default_arm(3)
    assert arm.masses == (10.0, 10.0, 10.0) and arm.lengths == (5.0, 6.0, 5.0) and arm.gravity == 9.81
    assert default_arm(5).lengths == (5.0, 6.0, 5.0, 5.0, 6.0)


@pytest.mark.parametrize(
    "masses, lengths, g",
    [([1, -1], [1, 1], 9.81), ([1, math.nan], [1, 1], 9.81), ([1, 1], [1, 0], 9.81),
     ([1, 1], [1], 9.81), ([1], [1], math.inf), (["a"], [1], 9.81), ([], [], 9.81)],
)
def test_bad_parameters_are_refused(masses, lengths, g):
    with pytest.raises(InvalidInputError):
        PlanarArm(masses, lengths, g)


def test_toml_parameters(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text("masses = [1, 2]\nlengths = [3, 4]\ngravity = 1.5\n")
    assert load_params(path) == PlanarArm([1, 2], [3, 4], 1.5)
    path.write_text("masses = [1, 2\n")
    with pytest.raises(InvalidInputError):
        load_params(path)
    path.write_text("masses = [1, 2]\n")
    with pytest.raises(InvalidInputError, match="lengths"):
        load_params(path)
    with pytest.raises(InvalidInputError, match="not found"):
        load_params(tmp_path / "missing.toml")
