"""The simulated arm against Pinocchio: forward dynamics (`aba`), energy, and an independent
integration (SciPy's adaptive Runge-Kutta over Pinocchio's `aba`)."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import close, pinocchio_arm
from scipy.integrate import solve_ivp

from opcount import PlanarArm, default_arm
from opcount.simulation.plant import make_plant


@st.composite
def arms_states_torques(draw, max_dof=10):
    n = draw(st.integers(1, max_dof))
    masses = draw(st.lists(st.floats(0.1, 20.0), min_size=n, max_size=n))
    lengths = draw(st.lists(st.floats(0.1, 3.0), min_size=n, max_size=n))
    g = draw(st.floats(0.0, 20.0))
    vec = lambda lim: np.array(draw(st.lists(st.floats(-lim, lim), min_size=n, max_size=n)))  # noqa: E731
    return PlanarArm(masses, lengths, g), vec(np.pi), vec(3.0), vec(50.0)


def aba(arm, q, qd, tau):
    model, data = pinocchio_arm(arm.masses, arm.lengths, arm.gravity)
    return np.array(pin.aba(model, data, np.asarray(q, float), np.asarray(qd, float), np.asarray(tau, float)))


@settings(max_examples=60, deadline=None)
@given(arms_states_torques())
def test_c_plant_matches_pinocchio_aba(case):
    arm, q, qd, tau = case
    assert close(make_plant(arm, "c").accel(q, qd, tau), aba(arm, q, qd, tau), rel=1e-8)


@settings(max_examples=25, deadline=None)
@given(arms_states_torques(max_dof=6))
def test_python_plant_matches_pinocchio_aba(case):
    arm, q, qd, tau = case
    assert close(make_plant(arm, "python").accel(q, qd, tau), aba(arm, q, qd, tau), rel=1e-8)


def test_python_plant_large_n_uses_numpy_solve():
    rng = np.random.default_rng(3)
    arm = PlanarArm(rng.uniform(1, 5, 12), rng.uniform(0.5, 2, 12), 9.81)
    q, qd, tau = rng.normal(size=12), rng.normal(size=12), rng.normal(size=12)
    assert close(make_plant(arm, "python").accel(q, qd, tau), aba(arm, q, qd, tau), rel=1e-8)


def _integrate(plant, x0, tau, h, steps):
    x = np.array(x0, dtype=float)
    trace = np.empty((steps, x.size))
    bad = plant.integrator(x, trace)(list(tau), h, steps, 0)
    return x, trace, bad


@pytest.mark.parametrize("backend", ["c", "python"])
def test_rk4_matches_scipy_over_pinocchio(backend):
    # Same torque held for 0.5 s: our RK4 (h = 1e-4) against SciPy's DOP853 on Pinocchio's aba.
    arm = default_arm(3)
    q0, qd0, tau = np.array([0.3, -0.5, 0.8]), np.array([0.2, 0.1, -0.4]), np.array([2000.0, 500.0, 100.0])
    model, data = pinocchio_arm(arm.masses, arm.lengths, arm.gravity)

    def f(t, x):
        return np.concatenate([x[3:], pin.aba(model, data, x[:3], x[3:], tau)])

    ref = solve_ivp(f, (0, 0.5), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    x, trace, bad = _integrate(make_plant(arm, backend), np.concatenate([q0, qd0]), tau, 1e-4, 5000)
    assert bad == -1
    assert np.allclose(x, ref, rtol=0, atol=1e-9)
    assert np.array_equal(trace[-1], x)


def test_free_motion_conserves_pinocchio_energy():
    rng = np.random.default_rng(7)
    arm = PlanarArm(rng.uniform(1, 5, 5), rng.uniform(0.5, 2, 5), 9.81)
    model, data = pinocchio_arm(arm.masses, arm.lengths, arm.gravity)

    def energy(x):
        return pin.computeKineticEnergy(model, data, x[:5], x[5:]) + pin.computePotentialEnergy(model, data, x[:5])

    x0 = np.concatenate([rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5)])
    x, _, bad = _integrate(make_plant(arm, "c"), x0, np.zeros(5), 1e-4, 10000)
    assert bad == -1
    assert abs(energy(x) - energy(x0)) < 1e-8 * max(1.0, abs(energy(x0)))


def test_non_finite_state_is_reported_not_hidden():
    plant = make_plant(default_arm(3), "c")
    x, trace, bad = _integrate(plant, np.zeros(6), [float("nan"), 0.0, 0.0], 1e-3, 10)
    assert bad == 0
    assert not np.all(np.isfinite(x))


def test_c_and_python_plants_agree():
    arm = default_arm(4)
    x0 = np.array([0.1, 0.2, -0.3, 0.4, 0.5, -0.1, 0.0, 0.2])
    tau = [500.0, 200.0, 50.0, 10.0]
    xc, _, _ = _integrate(make_plant(arm, "c"), x0, tau, 1e-3, 50)
    xp, _, _ = _integrate(make_plant(arm, "python"), x0, tau, 1e-3, 50)
    assert np.allclose(xc, xp, rtol=0, atol=1e-11)


def test_mass_matrix_check_is_relative_to_each_joint():
    from opcount.errors import InvalidInputError
    from opcount.simulation.plant import check_mass_matrix

    check_mass_matrix(default_arm(3), [0.0] * 3)
    check_mass_matrix(PlanarArm([1e150, 1, 1], [5, 6, 5], 9.81), [0.0] * 3)  # joint 1 only: a scaling
    for arm in (PlanarArm([1, 1, 1e150], [5, 6, 5], 9.81),  # the tip's mass swamps every other inertia
                PlanarArm([1, 1, 1], [1e-170, 1, 1], 9.81),  # joints 1 and 2 coincide
                PlanarArm([1], [1e-200], 9.81)):  # M = m l^2 underflows
        with pytest.raises(InvalidInputError, match="singular to double precision"):
            check_mass_matrix(arm, [0.0] * arm.dof)
    with pytest.raises(InvalidInputError, match="overflows"):
        check_mass_matrix(PlanarArm([1e300] * 3, [1e10] * 3, 9.81), [0.0] * 3)


def test_make_plant_bad_backend_is_invalid_input():
    from opcount.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="unknown backend"):
        make_plant(default_arm(2), "fortran")
