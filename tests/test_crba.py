"""The CRBA mass-matrix program against Pinocchio's crba, and its counts against the column-by-column
program and Featherstone's table (Featherstone 2008, Table 10.1: CRBA 10n^2 + 22n - 32 mults,
6n^2 + 37n - 43 adds)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from test_spatial import URDFS, pin_from_chain, pin_from_urdf, with_random_inertia

from opcount.counting.ops import dag_count
from opcount.dynamics.chain_functions import mass_matrix_outputs, mass_matrix_program
from opcount.dynamics.crba import crba_program
from opcount.dynamics.numeric import evaluate_program
from opcount.dynamics.regressor import state_values
from opcount.dynamics.spatial import derive_chain
from opcount.errors import InvalidInputError
from opcount.model.dh import chain_from_dh
from opcount.model.families import spatial_family
from opcount.model.urdf import chain_from_urdf


def crba_matrix(chain, q, **options):
    n = chain.dof
    program = crba_program(chain, **options)
    values = dict(derive_chain(chain, **options).parameters) | state_values(n, q, np.zeros(n), np.zeros(n))
    M = np.zeros((n, n))
    for (i, j), v in zip(mass_matrix_outputs(n), evaluate_program(program, values)):
        M[i - 1, j - 1] = M[j - 1, i - 1] = v
    return M


def pin_mass_matrix(model, q):
    M = pin.crba(model, model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def close(ours, theirs):
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_urdf_mass_matrix_equals_pinocchio(robot):
    path, base, tip = URDFS[robot]
    rng = np.random.default_rng(sum(map(ord, robot)))
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)
    for _ in range(3):
        q = rng.normal(size=chain.dof) * 2
        close(crba_matrix(chain, q), pin_mass_matrix(model, q))
        close(crba_matrix(chain, q, numeric_inertia=True), pin_mass_matrix(model, q))


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_random_chains_with_prismatic_joints_and_armature(seed):
    rng = np.random.default_rng(seed)
    rows = [dict(type=str(rng.choice(["R", "P"])), alpha=float(rng.choice([0, math.pi / 2, rng.uniform(-3, 3)])),
                 a=float(rng.uniform(-1, 1)), d=float(rng.uniform(-1, 1)), theta=float(rng.uniform(-3, 3)))
            for _ in range(5)]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified" if seed % 2 else "standard"), rng,
                                friction=True)
    model = pin_from_chain(chain)  # with the armature
    q = rng.normal(size=5)
    close(crba_matrix(chain, q), pin_mass_matrix(model, q))
    close(crba_matrix(chain, q, symbolic_geometry=True), pin_mass_matrix(model, q))


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_crba_costs_less_than_the_column_by_column_program(robot):
    chain = chain_from_urdf(*URDFS[robot], friction=False)
    crba, columns = dag_count(crba_program(chain).quantities), dag_count(mass_matrix_program(chain).quantities)
    assert crba.mults < columns.mults and crba.adds < columns.adds


@pytest.mark.parametrize("n", [6, 7])
def test_below_featherstones_table_for_the_spatial_family(n):
    ops = dag_count(crba_program(spatial_family(n)).quantities)
    assert ops.mults < 10 * n * n + 22 * n - 32 and ops.adds < 6 * n * n + 37 * n - 43


def test_refuses_what_is_not_a_chain():
    with pytest.raises(InvalidInputError, match="needs a Chain"):
        crba_program(3)
