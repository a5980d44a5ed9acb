"""Base parameters: the regrouping rules' named combinations against the rank and the column space
of Pinocchio's regressor stacked over random states, and the inverse dynamics in base parameters
against Pinocchio's rnea."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_chain_analysis import puma_rows
from test_regressor import pinocchio_order, standard_parameters
from test_spatial import SLOW, URDFS, dh_rows, pin_from_chain, pin_from_urdf, random_body, with_random_inertia

import opcount
from opcount.dynamics.base_parameters import base_inverse_dynamics, base_parameters, base_regressor
from opcount.dynamics.numeric import evaluate_program
from opcount.dynamics.regressor import regressor_columns, regressor_matrix, state_values
from opcount.model.dh import chain_from_dh
from opcount.model.urdf import chain_from_urdf


def close(ours, theirs, rel=1e-9):
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=rel * scale)


def dh(rows):
    return chain_from_dh([dict(type=k, alpha=al, a=a, d=d, theta=0.0) for k, al, a, d in rows], convention="modified")


H = math.pi / 2
CHAINS = {
    "ur5": lambda: chain_from_urdf(*URDFS["ur5"], friction=False),
    "panda": lambda: chain_from_urdf(*URDFS["panda"], friction=False),
    "iiwa": lambda: chain_from_urdf(*URDFS["iiwa"], friction=False),
    "puma": lambda: chain_from_dh(puma_rows(), convention="modified"),
    "scara": lambda: dh([("R", 0, 0, .3), ("R", 0, .4, 0), ("P", 0, .3, 0), ("R", 0, 0, .1)]),
    "stanford": lambda: dh([("R", 0, 0, .4), ("R", -H, 0, .15), ("P", H, 0, 0), ("R", 0, 0, 0), ("R", -H, 0, 0),
                            ("R", H, 0, 0)]),
    "cartesian-wrist": lambda: dh([("P", 0, 0, .4), ("P", -H, .1, .2), ("P", H, .2, .1), ("R", H, .1, 0)]),
    # hypothesis found it: a prismatic joint between r1 and r2 whose frame sees the first axis
    # off its own axes (theta = 1.5): its first moment along that axis moves.
    "rpr-offset": lambda: chain_from_dh([dict(type="R", alpha=0.0, a=0.0, d=0.0, theta=0.0),
                                         dict(type="P", alpha=H, a=0.0, d=0.0, theta=1.5),
                                         dict(type="R", alpha=0.0, a=0.0, d=0.0, theta=0.0)], convention="modified"),
    "rx90": lambda: dh([("R", 0, 0, 0), ("R", -H, 0, 0), ("R", 0, .45, 0), ("R", H, 0, .45), ("R", -H, 0, 0),
                        ("R", H, 0, 0)]),
    "rpp": lambda: dh([("R", 0, 0, .4), ("P", 0, .1, .2), ("P", -H, .2, .1), ("R", H, .1, 0)]),
}


def pin_model(name, chain):
    if name in URDFS:
        return pin_from_urdf(URDFS[name][0], chain)
    return pin_from_chain(chain)


def stacked_pinocchio(model, chain, rng, states=40):
    """Pinocchio's regressor over random states, in opcount's column order."""
    data = model.createData()
    blocks = []
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, chain.dof)
        qd, qdd = rng.normal(size=(2, chain.dof)) * 2
        blocks.append(pinocchio_order(pin.computeJointTorqueRegressor(model, data, q, qd, qdd), chain))
    return np.vstack(blocks)


def pinocchio_rank(W):
    """Rank by singular values (numpy's SVD, not opcount's QR), columns at rounding level dropped."""
    norms = np.linalg.norm(W, axis=0)
    live = norms > 1e-9 * norms.max()
    s = np.linalg.svd(W[:, live] / norms[live], compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_symbolic_count_is_the_rank_of_pinocchios_regressor(name):
    chain = CHAINS[name]()
    bp = base_parameters(chain)
    W = stacked_pinocchio(pin_model(name, chain), chain, np.random.default_rng(1))
    assert bp.count == pinocchio_rank(W) == bp.numeric.rank
    assert bp.agrees


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_combinations_reproduce_pinocchios_column_space(name):
    """W pi = W_b beta for every pi: W = W_b B, B the symbolic combinations' coefficients."""
    chain = CHAINS[name]()
    bp = base_parameters(chain)
    W = stacked_pinocchio(pin_model(name, chain), chain, np.random.default_rng(2))
    index = {c: k for k, c in enumerate(regressor_columns(chain))}
    Wb = W[:, [index[c] for c in bp.base_columns]]
    close(Wb @ bp.coefficient_matrix, W, 1e-8)
    assert np.linalg.matrix_rank(Wb / np.linalg.norm(Wb, axis=0)) == bp.count


@pytest.mark.parametrize("name", ["ur5", "panda", "puma", "scara", "stanford"])
def test_inverse_dynamics_in_base_parameters_equals_rnea(name):
    rng = np.random.default_rng(3)
    chain = with_random_inertia(CHAINS[name](), rng)
    model = pin_model(name, chain)
    for k, j in enumerate(chain.joints, start=1):
        model.inertias[k] = pin.Inertia(j.mass, np.array(j.com), np.array(j.inertia))
    bp = base_parameters(chain)
    beta = bp.coefficient_matrix @ standard_parameters(chain)
    d = base_inverse_dynamics(chain)
    assert [s.name for s, _ in d.parameters if s in set(b.symbol for b in bp.parameters)] == \
        [b.name for b in bp.parameters]
    yb = base_regressor(chain)
    for _ in range(3):
        q, qd, qdd = rng.normal(size=(3, chain.dof))
        tau = pin.rnea(model, model.createData(), q, qd, qdd)
        close(regressor_matrix(chain, q, qd, qdd, derivation=yb) @ beta, tau)
        values = {b.symbol: v for b, v in zip(bp.parameters, beta)} | state_values(chain.dof, q, qd, qdd)
        close(evaluate_program(d.program, values), tau)
        close(evaluate_program(d.program, dict(d.parameters) | state_values(chain.dof, q, qd, qdd)), tau)


def test_readable_names_follow_khalil():
    bp = base_parameters(CHAINS["puma"]())
    by = {b.name: b.combination for b in bp.parameters}
    assert str(by["XXR_6"]) == "XX_6 - YY_6"
    assert "ZZ_6" in by and "m_6" not in by and "YY_6" not in by
    assert str(by["myR_5"]) == "my_5 - mz_6"


def test_armatures_of_the_first_and_a_perpendicular_second_axis_join_their_zz():
    rng = np.random.default_rng(5)
    chain = with_random_inertia(dh([("R", 0, 0, .3), ("R", -H, .2, 0), ("R", 0, .3, .1)]), rng, friction=True)
    bp = base_parameters(chain)
    by = {b.name: str(b.combination) for b in bp.parameters}
    assert "Ia_1" in by["ZZR_1"] and "Ia_2" in by["ZZR_2"] and "Ia_3" in by
    assert not {"Ia_1", "Ia_2"} & set(by)
    assert bp.count == bp.numeric.rank and bp.agrees


@pytest.mark.parametrize("name, peer", [("puma", (315, 253)), ("rx90", (287, 226))])
def test_inverse_dynamics_in_base_parameters_meets_opensymoro(name, peer):
    """OpenSYMORO's customized inverse dynamics in base parameters: PUMA 560 315 mults / 253 adds,
    RX-90 287 / 226 (not below them: equal)."""
    r = opcount.analyze(CHAINS[name](), form="central", parameters="base")
    ops = r.controllers[0].ops
    assert ops.mults <= peer[0] and ops.adds <= peer[1]
    full = opcount.analyze(CHAINS[name](), form="central").controllers[0].ops
    assert ops.mults < full.mults and ops.adds < full.adds


@SLOW
@given(st.data())
def test_random_dh_chains_agree(data):
    n = data.draw(st.integers(1, 5))
    rows = dh_rows(data, n)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    for row in rows:
        m, c, inertia = random_body(rng)
        row.update(mass=m, com=c.tolist(), inertia=inertia.tolist())
    chain = chain_from_dh(rows, convention=data.draw(st.sampled_from(["standard", "modified"])))
    bp = base_parameters(chain)
    assert bp.count == pinocchio_rank(stacked_pinocchio(pin_from_chain(chain), chain, rng)) == bp.numeric.rank
    assert bp.agrees


def test_cli_prints_the_base_parameters(run, tmp_path):
    res = run("base-parameters", "--dh", str(_puma_toml(tmp_path)),
              "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["count"] == doc["numeric_rank"] == len(doc["parameters"]) and doc["agrees"]
    res = run("analyze", "--dh", str(_puma_toml(tmp_path)), "--form", "central", "--parameters", "base",
              "--format", "json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["joints"][0]["mults"] <= 315
    res = run("base-parameters", "--dh", str(_puma_toml(tmp_path)), "--symbolic-geometry")
    assert res.exit_code == 2 and "do not apply" in res.output


def _puma_toml(tmp_path):
    from test_chain_analysis import puma_toml

    return puma_toml(tmp_path)
