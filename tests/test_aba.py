"""The ABA forward-dynamics program against Pinocchio's aba, and its counts against Featherstone's table
(Featherstone 2008, Table 10.1: ABA 224n - 259 mults, 205n - 248 adds)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from test_spatial import URDFS, pin_from_chain, pin_from_urdf, with_random_inertia

from opcount.counting.ops import dag_count
from opcount.dynamics.aba import aba_program, torque_inputs
from opcount.dynamics.numeric import evaluate_program
from opcount.dynamics.regressor import state_values
from opcount.dynamics.spatial import derive_chain
from opcount.errors import InvalidInputError
from opcount.model.dh import chain_from_dh
from opcount.model.families import spatial_family
from opcount.model.urdf import chain_from_urdf


def forward_dynamics(chain, q, qd, tau, **options):
    values = dict(derive_chain(chain, **options).parameters) | state_values(chain.dof, q, qd, np.zeros(chain.dof))
    values |= dict(zip(torque_inputs(chain.dof), tau))
    return evaluate_program(aba_program(chain, **options), values)


def close(ours, theirs):
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_urdf_forward_dynamics_equals_pinocchio(robot):
    path, base, tip = URDFS[robot]
    rng = np.random.default_rng(sum(map(ord, robot)))
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)
    for _ in range(3):
        q, qd, tau = rng.normal(size=(3, chain.dof)) * 2
        ref = pin.aba(model, model.createData(), q, qd, tau)
        close(forward_dynamics(chain, q, qd, tau), ref)
        close(forward_dynamics(chain, q, qd, tau, numeric_inertia=True), ref)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_random_chains_with_prismatic_joints_friction_and_armature(seed):
    rng = np.random.default_rng(seed)
    rows = [dict(type=str(rng.choice(["R", "P"])), alpha=float(rng.choice([0, math.pi / 2, rng.uniform(-3, 3)])),
                 a=float(rng.uniform(-1, 1)), d=float(rng.uniform(-1, 1)), theta=float(rng.uniform(-3, 3)))
            for _ in range(5)]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified" if seed % 2 else "standard",
                                              gravity=rng.normal(size=3) * 5), rng, friction=seed % 2 == 1)
    model = pin_from_chain(chain)  # with the armature
    q, qd, tau = rng.normal(size=(3, 5))
    viscous, coulomb = (np.array([getattr(j, k) for j in chain.joints]) for k in ("viscous", "coulomb"))
    friction = viscous * qd + coulomb * np.sign(qd)
    ref = pin.aba(model, model.createData(), q, qd, tau - friction)
    close(forward_dynamics(chain, q, qd, tau), ref)
    close(forward_dynamics(chain, q, qd, tau, symbolic_geometry=True), ref)


def test_forward_dynamics_inverts_the_inverse_dynamics():
    chain = with_random_inertia(spatial_family(5), np.random.default_rng(8))
    model = pin_from_chain(chain)
    rng = np.random.default_rng(9)
    q, qd, qdd = rng.normal(size=(3, 5))
    tau = pin.rnea(model, model.createData(), q, qd, qdd)
    close(forward_dynamics(chain, q, qd, tau), qdd)


@pytest.mark.parametrize("n", [6, 7])
def test_below_featherstones_table_for_the_spatial_family(n):
    ops = dag_count(aba_program(spatial_family(n)).quantities)
    assert ops.mults + ops.divs < 224 * n - 259 and ops.adds < 205 * n - 248
    assert ops.divs == n  # one 1 / D_i per joint


def test_refuses_what_is_not_a_chain():
    with pytest.raises(InvalidInputError, match="needs a Chain"):
        aba_program("panda")


@pytest.mark.parametrize("baked", [False, True])
def test_generated_opc_forward_dynamics_equals_pinocchio(tmp_path, baked):
    import subprocess

    from ccheck import c_operation_counts, header_counts
    from test_chain_codegen import STRICT, link_parameters

    from opcount.codegen.chain import generate_chain
    from opcount.codegen.perjoint import write_generated

    rng = np.random.default_rng(21)
    rows = [dict(type=t, alpha=float(rng.choice([0, math.pi / 2])), a=float(rng.uniform(-1, 1)),
                 d=float(rng.uniform(-1, 1)), theta=0.0) for t in "RPRR"]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified"), rng, friction=True)
    model = pin_from_chain(chain)
    folder = write_generated(generate_chain(chain, numeric_inertia=baked), tmp_path / "src")
    fields = [] if baked else [f for f in ("m", "mx", "my", "mz", "XX", "XY", "XZ", "YY", "YZ", "ZZ", "fv", "fc", "Ia")]
    reads = "\n".join(f'    for (i = 0; i < OPC_DOF; ++i) if (scanf("%lf", &p.{f}[i]) != 1) return 1;' for f in fields)
    (tmp_path / "main.c").write_text(f"""#include <stdio.h>
#include <string.h>
#include "opcount_arm.h"
int main(void)
{{
    opc_arm_params p; double q[OPC_DOF], qd[OPC_DOF], tau[OPC_DOF], qdd[OPC_DOF]; int i;
    memset(&p, 0, sizeof p);
{reads}
    for (i = 0; i < OPC_DOF; ++i) if (scanf("%lf %lf %lf", &q[i], &qd[i], &tau[i]) != 3) return 1;
    opc_forward_dynamics(&p, q, qd, tau, qdd);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", qdd[i]);
    return 0;
}}
""")
    exe = tmp_path / "main"
    sources = [str(p) for p in sorted(folder.glob("*.c"))] + [str(tmp_path / "main.c")]
    done = subprocess.run([*STRICT, "-I", str(folder), *sources, "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    params = [link_parameters(j) for j in chain.joints]
    numbers = [p[f] for f in fields for p in params]
    q, qd, tau = rng.normal(size=(3, chain.dof))
    numbers += [x for row in zip(q, qd, tau) for x in row]
    out = subprocess.run([str(exe)], input=" ".join(repr(float(x)) for x in numbers), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    viscous, coulomb = (np.array([getattr(j, k) for j in chain.joints]) for k in ("viscous", "coulomb"))
    friction = viscous * qd + coulomb * np.sign(qd)
    close(np.array([float(x) for x in out.stdout.split()]), pin.aba(model, model.createData(), q, qd, tau - friction))
    expected = dag_count(aba_program(chain, numeric_inertia=baked).quantities)
    head = header_counts((folder / "central.c").read_text())["opc_forward_dynamics"]
    parsed = c_operation_counts(folder / "central.c", tmp_path)["opc_forward_dynamics"]
    assert (head["adds"], head["mults"], head["divs"]) == (expected.adds, expected.mults, expected.divs)
    assert (parsed["adds"], parsed["mults"], parsed["divs"]) == (expected.adds, expected.mults, expected.divs)
