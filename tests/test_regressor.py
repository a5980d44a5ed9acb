"""The regressor tau = Y(q, qd, qdd) pi against Pinocchio's computeJointTorqueRegressor and rnea.

Y is evaluated from the regressor program's own quantities (what is counted) and, compiled, from
the generated opc_regressor; Pinocchio's columns are mapped to opcount's order by PINOCCHIO_ORDER
(theirs m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz; ours m, mx, my, mz, XX, XY, XZ, YY, YZ, ZZ).
"""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pinocchio as pin
import pytest
from ccheck import c_operation_counts, header_counts
from hypothesis import given
from hypothesis import strategies as st
from test_chain_codegen import STRICT, link_parameters
from test_spatial import (
    SLOW,
    URDFS,
    dh_rows,
    pin_from_chain,
    pin_from_urdf,
    pin_torques,
    random_body,
    with_random_inertia,
)

import opcount
from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import write_generated
from opcount.counting.forms import program_counts
from opcount.counting.ops import dag_count
from opcount.dynamics.regressor import PINOCCHIO_ORDER, derive_regressor, regressor_columns, regressor_matrix
from opcount.errors import InvalidInputError
from opcount.model.dh import chain_from_dh
from opcount.model.urdf import chain_from_urdf


def close(ours, theirs):
    """1e-9 relative to the largest entry (floor 1)."""
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


def pinocchio_order(Y_pin: np.ndarray, chain) -> np.ndarray:
    """Pinocchio's regressor with its columns put in opcount's order (inertial columns only)."""
    Y_pin = np.asarray(Y_pin).reshape(chain.dof, -1)  # a 1-joint model's comes back 1-D
    out = np.zeros_like(Y_pin)
    for k in range(chain.dof):
        for ours, theirs in enumerate(PINOCCHIO_ORDER):
            out[:, 10 * k + ours] = Y_pin[:, 10 * k + theirs]
    return out


def inertial_part(Y: np.ndarray, chain) -> np.ndarray:
    """The 10 inertial columns of every link (friction and armature columns dropped)."""
    cols = regressor_columns(chain)
    keep = [k for k, c in enumerate(cols) if c.name.rpartition("_")[0] not in ("fv", "fc", "Ia")]
    return Y[:, keep]


def standard_parameters(chain) -> np.ndarray:
    """pi from mass, centre of mass and inertia about the centre (parallel axes computed here)."""
    values = []
    for j in chain.joints:
        p = link_parameters(j)
        values += [p[n] for n in ("m", "mx", "my", "mz", "XX", "XY", "XZ", "YY", "YZ", "ZZ")]
        values += [p[n] for n in ("fv", "fc", "Ia") if p[n]]
    return np.array(values)


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_urdf_regressor_equals_pinocchio(robot):
    path, base, tip = URDFS[robot]
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)
    rng = np.random.default_rng(sum(map(ord, robot)))
    for _ in range(4):
        q, qd, qdd = rng.normal(size=(3, chain.dof)) * 2
        Y = regressor_matrix(chain, q, qd, qdd)
        close(Y, pinocchio_order(pin.computeJointTorqueRegressor(model, model.createData(), q, qd, qdd), chain))
        close(Y @ standard_parameters(chain), pin.rnea(model, model.createData(), q, qd, qdd))


def test_iiwa_damping_is_a_regressor_column():
    path, base, tip = URDFS["iiwa"]
    chain = chain_from_urdf(path, base, tip)  # damping 0.5 on every joint: fv columns
    assert [c.name for c in regressor_columns(chain)[:11]][-1] == "fv_1"
    model = pin_from_urdf(path, chain)
    rng = np.random.default_rng(4)
    q, qd, qdd = rng.normal(size=(3, chain.dof))
    Y = regressor_matrix(chain, q, qd, qdd)
    close(Y @ standard_parameters(chain), pin_torques(model, chain, q, qd, qdd))


@SLOW
@given(st.data())
def test_random_dh_chain_regressor_equals_pinocchio(data):
    n = data.draw(st.integers(1, 5))
    convention = data.draw(st.sampled_from(["standard", "modified"]))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    rows = dh_rows(data, n)
    for row in rows:
        m, c, inertia = random_body(rng)
        row.update(mass=m, com=c.tolist(), inertia=inertia.tolist())
    chain = chain_from_dh(rows, convention=convention, gravity=rng.normal(size=3) * 5)
    model = pin_from_chain(chain)
    q, qd, qdd = rng.normal(size=(3, n))
    Y = regressor_matrix(chain, q, qd, qdd)
    close(Y, pinocchio_order(pin.computeJointTorqueRegressor(model, model.createData(), q, qd, qdd), chain))
    close(Y @ standard_parameters(chain), pin_torques(model, chain, q, qd, qdd))


@pytest.mark.parametrize("seed", [1, 2])
def test_friction_and_armature_columns(seed):
    rng = np.random.default_rng(seed)
    rows = [dict(type=t, alpha=float(rng.choice([0, math.pi / 2, -math.pi / 2])), a=float(rng.uniform(-1, 1)),
                 d=float(rng.uniform(-1, 1)), theta=0.0) for t in "RPRR"]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified"), rng, friction=True)
    names = [c.name for c in regressor_columns(chain)]
    assert names[10:13] == ["fv_1", "fc_1", "Ia_1"] and len(names) == 4 * 13
    model = pin_from_chain(chain)  # with the armature; friction added by pin_torques
    q, qd, qdd = rng.normal(size=(3, 4))
    Y = regressor_matrix(chain, q, qd, qdd)
    close(Y @ standard_parameters(chain), pin_torques(model, chain, q, qd, qdd))
    close(inertial_part(Y, chain),
          pinocchio_order(pin.computeJointTorqueRegressor(model, model.createData(), q, qd, qdd), chain))


def test_the_zeros_of_the_structure_are_exploited():
    """Y is block upper triangular (a link moves no joint beyond it): no entry, no quantity there;
    and a revolute first joint about the base z with gravity along it leaves only ZZ_1 in row 1's
    link-1 block, an input copy (qdd_1) that costs nothing."""
    chain = chain_from_urdf(*URDFS["panda"], friction=False)
    d = derive_regressor(chain)
    for r, c, _ in d.entries:
        assert c // 10 >= r
    row1_link1 = [(c, d.program.by_symbol[s].expr) for r, c, s in d.entries if r == 0 and c < 10]
    assert [(d.columns[c].name, str(e)) for c, e in row1_link1] == [("ZZ_1", "qdd1")]


@pytest.mark.parametrize("robot", ["ur5", "iiwa"])
def test_counts_per_joint_are_the_rows(robot):
    chain = chain_from_urdf(*URDFS[robot], friction=False)
    d = derive_regressor(chain)
    cse = program_counts(d.program, "cse", rows=d.rows)
    for i, row in enumerate(d.rows):
        assert cse[i].ops == dag_count(d.program.ancestors(row))
    r = opcount.analyze(chain, form="central", quantity="regressor")
    assert r.controllers[0].ops == dag_count(d.program.quantities)
    # The regressor's recursive split: every link's quantities once, so the sum is the central count.
    rec = opcount.analyze(chain, form="recursive", quantity="regressor")
    total = sum((c.ops for c in rec.controllers), type(r.controllers[0].ops)())
    assert total == r.controllers[0].ops


def test_generated_opc_regressor_equals_pinocchio_and_its_counts(tmp_path):
    rng = np.random.default_rng(12)
    path, base, tip = URDFS["ur5"]
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)
    folder = write_generated(generate_chain(chain), tmp_path / "src")
    d = derive_regressor(chain)
    n, cols = d.shape
    (tmp_path / "main.c").write_text(f"""#include <stdio.h>
#include <string.h>
#include "opcount_arm.h"
int main(void)
{{
    opc_arm_params p; double q[OPC_DOF], qd[OPC_DOF], qdd[OPC_DOF], Y[OPC_DOF * {cols}]; int i;
    memset(&p, 0, sizeof p);
    for (i = 0; i < OPC_DOF; ++i) if (scanf("%lf %lf %lf", &q[i], &qd[i], &qdd[i]) != 3) return 1;
    opc_regressor(&p, q, qd, qdd, Y);
    for (i = 0; i < OPC_DOF * {cols}; ++i) printf("%.17g\\n", Y[i]);
    return 0;
}}
""")
    exe = tmp_path / "main"
    sources = [str(p) for p in sorted(folder.glob("*.c"))] + [str(tmp_path / "main.c")]
    done = subprocess.run([*STRICT, "-I", str(folder), *sources, "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    for _ in range(3):
        q, qd, qdd = rng.normal(size=(3, n)) * 2
        text = " ".join(repr(float(x)) for row in zip(q, qd, qdd) for x in row)
        out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, timeout=60)
        Y = np.array([float(x) for x in out.stdout.split()]).reshape(n, cols)
        close(Y, pinocchio_order(pin.computeJointTorqueRegressor(model, model.createData(), q, qd, qdd), chain))
    expected = dag_count(d.program.quantities)
    head = header_counts((folder / "central.c").read_text())["opc_regressor"]
    parsed = c_operation_counts(folder / "central.c", tmp_path)["opc_regressor"]
    assert (head["adds"], head["mults"]) == (expected.adds, expected.mults)
    assert (parsed["adds"], parsed["mults"], parsed["divs"]) == (expected.adds, expected.mults, 0)


def test_cli_counts_the_regressor(run):
    path, _, tip = URDFS["ur5"]
    res = run("analyze", "--urdf", str(path), "--tip", tip, "--quantity", "regressor", "--form", "cse",
              "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    d = derive_regressor(chain_from_urdf(path, None, tip))
    assert [j["mults"] for j in doc["joints"]] == [dag_count(d.program.ancestors(r)).mults for r in d.rows]
    assert any("quantity: regressor" in note for note in doc["notes"])


def test_cli_refuses_the_regressor_of_the_planar_arm_and_with_the_control_law(run):
    res = run("analyze", "--dof", "3", "--quantity", "regressor")
    assert res.exit_code == 2 and "need --urdf or --dh" in res.output
    path, _, tip = URDFS["ur5"]
    res = run("analyze", "--urdf", str(path), "--tip", tip, "--quantity", "regressor", "--control-law")
    assert res.exit_code == 2 and "do not apply" in res.output and "Traceback" not in res.output


def test_bad_arguments_raise_one_clear_error():
    with pytest.raises(InvalidInputError, match="needs a Chain"):
        derive_regressor("ur5")
    chain = chain_from_urdf(*URDFS["pendulum"])
    with pytest.raises(InvalidInputError):
        regressor_matrix(chain, [0.0], [0.0, 0.0], [0.0, 0.0])


def test_symbolic_geometry_evaluates_to_the_same_regressor():
    from opcount.model.families import spatial_family

    chain = spatial_family(4)
    d = derive_regressor(chain, symbolic_geometry=True)
    assert {"px_2", "g_z"} <= {s.name for s, _ in d.parameters}
    rng = np.random.default_rng(6)
    q, qd, qdd = rng.normal(size=(3, 4))
    close(regressor_matrix(chain, q, qd, qdd, derivation=d), regressor_matrix(chain, q, qd, qdd))


def test_the_planar_arm_has_no_regressor_quantity():
    with pytest.raises(InvalidInputError, match="apply to a Chain"):
        opcount.analyze(3, quantity="regressor")


def test_a_tree_is_refused_in_one_line():
    from opcount.dynamics.aba import aba_program
    from opcount.dynamics.base_parameters import base_parameters
    from opcount.dynamics.crba import crba_program
    from opcount.model.chain import Chain, Joint

    tree = Chain(tuple(Joint(f"j{k}", "R", translation=(0.1, 0, 0), mass=1.0) for k in range(3)), parents=(0, 1, 1))
    for derive in (derive_regressor, crba_program, aba_program, base_parameters):
        with pytest.raises(InvalidInputError, match="serial chains only"):
            derive(tree)
