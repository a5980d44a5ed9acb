"""Generated C of serial chains against Pinocchio: rnea, crba, nonLinearEffects, the Eq. 4 law.

Every function of a generated folder is compiled with the strict flags (and once under
ASan/UBSan), driven from stdin by a small C main, and compared with Pinocchio on the
same random inertial parameters; the parameter values put into the C struct are computed
here from mass, centre of mass and inertia (not read from opcount). The header counts are
checked against pycparser's count of the C and against `dag_count` of the programs.
"""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pinocchio as pin
import pytest
from ccheck import c_operation_counts, header_counts
from test_spatial import URDFS, pin_from_chain, pin_from_urdf, with_random_inertia

from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import write_generated
from opcount.counting.ops import dag_count
from opcount.dynamics.chain_functions import bias_program
from opcount.dynamics.aba import aba_program
from opcount.dynamics.crba import crba_program
from opcount.dynamics.regressor import derive_regressor
from opcount.dynamics.spatial import derive_chain
from opcount.errors import InvalidInputError
from opcount.model.dh import chain_from_dh, load_dh_toml
from opcount.model.urdf import chain_from_urdf

STRICT = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
SANITIZE = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
FIELD = re.compile(r"^\s*double (\w+)\[(OPC_DOF|3)\];", re.M)


def link_parameters(joint) -> dict[str, float]:
    """m, first moments m c and the inertia about the joint frame's origin (parallel axes)."""
    m, c, ic = joint.mass, np.array(joint.com), np.array(joint.inertia)
    io = ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    out = dict(m=m, mx=m * c[0], my=m * c[1], mz=m * c[2], XX=io[0, 0], XY=io[0, 1], XZ=io[0, 2],
               YY=io[1, 1], YZ=io[1, 2], ZZ=io[2, 2])
    out.update(fv=joint.viscous, fc=joint.coulomb, Ia=joint.armature)
    return out


def driver(fields, dof: int) -> str:
    reads = [f"p.{name}[i]" for name, size in fields]
    body = "\n".join(
        f'    for (i = 0; i < {"3" if size == "3" else "OPC_DOF"}; ++i) if (scanf("%lf", &{r}) != 1) return 1;'
        for r, (name, size) in zip(reads, fields))
    vecs = "\n".join(f'    for (i = 0; i < OPC_DOF; ++i) if (scanf("%lf", &{v}[i]) != 1) return 1;'
                     for v in ("k.kp", "k.kv", "in.q", "in.qd", "in.q_des", "in.qd_des", "in.qdd_des", "qdd"))
    joints = "\n".join(f'    printf("%.17g\\n", opc_joint_{i}_control(&p, &k, &in));' for i in range(1, dof + 1))
    return f"""#include <stdio.h>
#include <string.h>
#include "opcount_arm.h"
int main(void)
{{
    opc_arm_params p; opc_gains k; opc_inputs in; double qdd[OPC_DOF], tau[OPC_DOF], M[OPC_DOF * OPC_DOF];
    int i;
    memset(&p, 0, sizeof p);
{body}
{vecs}
    opc_inverse_dynamics(&p, in.q, in.qd, qdd, tau);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", tau[i]);
    opc_central_control(&p, &k, &in, tau);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", tau[i]);
{joints}
    opc_mass_matrix(&p, in.q, M);
    for (i = 0; i < OPC_DOF * OPC_DOF; ++i) printf("%.17g\\n", M[i]);
    opc_bias(&p, in.q, in.qd, tau);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", tau[i]);
    return 0;
}}
"""


def build(code, folder, sanitize=False):
    write_generated(code, folder / "src")
    src = folder / "src"
    fields = FIELD.findall((src / "opcount_arm.h").read_text().split("opc_arm_params")[0])
    (folder / "driver.c").write_text(driver(fields, code.dof))
    exe = folder / ("driver_san" if sanitize else "driver")
    sources = sorted(str(p) for p in src.glob("*.c")) + [str(folder / "driver.c")]
    done = subprocess.run([*STRICT, *(SANITIZE if sanitize else []), "-I", str(src), *sources, "-o", str(exe), "-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    return exe, fields


def run(exe, fields, chain, gains, state, baked):
    numbers = []
    params = [link_parameters(j) for j in chain.joints]
    if not baked:
        for name, _ in fields:
            numbers += list(chain.gravity) if name == "g" else [p[name] for p in params]
    numbers += [*gains[0], *gains[1], *np.concatenate(state)]
    done = subprocess.run([str(exe)], input=" ".join(repr(float(x)) for x in numbers), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    out = np.array([float(x) for x in done.stdout.split()])
    n = chain.dof
    parts = np.split(out, np.cumsum([n, n, n, n * n]))
    return dict(inverse=parts[0], central=parts[1], joints=parts[2], M=parts[3].reshape(n, n), bias=parts[4])


def close(ours, theirs):
    """1e-9 relative to the largest entry (floor 1)."""
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


def pinocchio_reference(model, chain, gains, state):
    q, qd, q_des, qd_des, qdd_des, qdd = state
    data = model.createData()
    viscous, coulomb = (np.array([getattr(j, k) for j in chain.joints]) for k in ("viscous", "coulomb"))
    friction = viscous * qd + coulomb * np.sign(qd)
    u = qdd_des + gains[1] * (qd_des - qd) + gains[0] * (q_des - q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return dict(inverse=pin.rnea(model, data, q, qd, qdd) + friction,
                control=pin.rnea(model, data, q, qd, u) + friction,
                M=M, bias=pin.nonLinearEffects(model, data, q, qd) + friction)


def check_against(model, chain, exe, fields, rng, baked=False):
    n = chain.dof
    for _ in range(2):
        gains = (rng.uniform(1, 50, n), rng.uniform(1, 10, n))
        state = tuple(rng.normal(size=(6, n)) * 1.5)
        ours = run(exe, fields, chain, gains, state, baked)
        ref = pinocchio_reference(model, chain, gains, state)
        close(ours["inverse"], ref["inverse"])
        close(ours["central"], ref["control"])
        close(ours["joints"], ref["control"])
        close(ours["M"], ref["M"])
        close(ours["bias"], ref["bias"])
        np.testing.assert_array_equal(ours["M"], ours["M"].T)


def randomized_urdf(robot, rng):
    path, base, tip = URDFS[robot]
    chain = with_random_inertia(chain_from_urdf(path, base, tip, friction=False), rng)
    model = pin_from_urdf(path, chain)
    for k, j in enumerate(chain.joints, start=1):
        model.inertias[k] = pin.Inertia(j.mass, np.array(j.com), np.array(j.inertia))
    return chain, model


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa", "pendulum"])
def test_urdf_robot_functions_equal_pinocchio(robot, tmp_path):
    rng = np.random.default_rng(sum(map(ord, robot)))
    chain, model = randomized_urdf(robot, rng)
    exe, fields = build(generate_chain(chain), tmp_path)
    check_against(model, chain, exe, fields, rng)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_dh_chain_with_prismatic_joints_and_friction(seed, tmp_path):
    rng = np.random.default_rng(seed)
    n = 4
    kinds = ["P", "R", "P", "R"] if seed != 3 else ["R", "P", "P", "R"]
    rows = [dict(type=kinds[k], alpha=float(rng.choice([0, np.pi / 2, -np.pi / 2, rng.uniform(-3, 3)])),
                 a=float(rng.uniform(-1, 1)), d=float(rng.uniform(-1, 1)), theta=float(rng.uniform(-3, 3)))
            for k in range(n)]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified" if seed % 2 else "standard",
                                              gravity=rng.normal(size=3) * 5), rng, friction=True)
    model = pin_from_chain(chain)
    exe, fields = build(generate_chain(chain), tmp_path)
    assert {"fv", "fc", "Ia"} <= {name for name, _ in fields}
    check_against(model, chain, exe, fields, rng)


def test_baked_parameters_equal_pinocchio_and_cost_less(tmp_path):
    rng = np.random.default_rng(5)
    chain, model = randomized_urdf("ur5", rng)
    baked = generate_chain(chain, numeric_inertia=True)
    symbolic = generate_chain(chain)
    exe, fields = build(baked, tmp_path)
    assert not fields  # nothing symbolic left
    check_against(model, chain, exe, fields, rng, baked=True)
    for label in ("inverse_dynamics", "mass_matrix", "bias"):
        assert baked.count(label).reference == symbolic.count(label).ops
        assert baked.count(label).ops.mults <= symbolic.count(label).ops.mults  # random inertia: no zeros
    # The file's own inertia (diagonal, centres of mass on an axis): its zeros are exploited.
    path, base, tip = URDFS["ur5"]
    ur5 = chain_from_urdf(path, base, tip, friction=False)
    file_baked, file_symbolic = generate_chain(ur5, numeric_inertia=True), generate_chain(ur5)
    for label in ("inverse_dynamics", "mass_matrix", "bias", "central"):
        assert file_baked.count(label).ops.mults < file_symbolic.count(label).ops.mults


def test_sanitizers_clean(tmp_path):
    rng = np.random.default_rng(11)
    chain, model = randomized_urdf("iiwa", rng)
    exe, fields = build(generate_chain(chain), tmp_path, sanitize=True)
    check_against(model, chain, exe, fields, rng)


@pytest.mark.parametrize("robot", ["ur5", "iiwa"])
def test_header_counts_are_the_programs_counts_and_the_c_counts(robot, tmp_path):
    rng = np.random.default_rng(3)
    chain, _ = randomized_urdf(robot, rng)
    code = generate_chain(chain)
    folder = write_generated(code, tmp_path / "src")
    ctl = derive_chain(chain, control_law=True).program
    inv = derive_chain(chain).program
    programs = {"opc_central_control": ctl.quantities, "opc_inverse_dynamics": inv.quantities,
                "opc_mass_matrix": crba_program(chain).quantities,
                "opc_bias": bias_program(inv).quantities, "opc_regressor": derive_regressor(chain).program.quantities,
                "opc_forward_dynamics": aba_program(chain).quantities}
    for i, tau in enumerate(ctl.outputs, start=1):
        programs[f"opc_joint_{i}_control"] = ctl.ancestors([tau])
    revolute = sum(j.kind == "R" for j in chain.joints)
    seen = set()
    for path in sorted(folder.glob("*.c")):
        if path.name in ("messages.c", "opcount_trig.c", "batch.c"):  # copies, the sin/cos batch itself,
            continue  # and the vector kernels (tests/test_batch.py counts those)
        headers = header_counts(path.read_text())
        parsed = c_operation_counts(path, tmp_path)
        for fn, c in parsed.items():
            head = headers.get(fn, headers.get(None))
            expected = dag_count(programs[fn])
            assert (head["adds"], head["mults"], head["divs"]) == (expected.adds, expected.mults, expected.divs), fn
            assert (c["adds"], c["mults"], c["divs"]) == (expected.adds, expected.mults, expected.divs), fn
            assert c["trig"] == head["trig"], fn  # sin/cos values, called one by one or in a batch
            assert head["trig"] <= 2 * revolute
            seen.add(fn)
    assert seen == set(programs)


def test_paper_form_is_refused_for_chains():
    chain = chain_from_urdf(*URDFS["pendulum"])
    with pytest.raises(InvalidInputError, match="not generated for chains"):
        generate_chain(chain, form="paper")


# --- CLI ---------------------------------------------------------------------------------------------


def test_cli_generates_a_chain_folder_that_builds(run, tmp_path):
    path = URDFS["pendulum"][0]
    result = run("generate", "--urdf", str(path), "--out", "pend")
    assert result.exit_code == 0, result.output
    folder = tmp_path / "pend"
    names = {p.name for p in folder.iterdir()}
    assert {"opcount_arm.h", "central.c", "joint_1.c", "joint_2.c", "messages.c", "Makefile", "CMakeLists.txt"} <= names
    header = (folder / "opcount_arm.h").read_text()
    assert "opc_mass_matrix" in header and "double XX[OPC_DOF];" in header and "double l[OPC_DOF]" not in header
    assert f"opcount generate --urdf {path}" in (folder / "central.c").read_text()
    done = subprocess.run(["make", "-s", "-C", str(folder), "CFLAGS=-std=c99 -O2 -Wall -Wextra -Werror -pedantic"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (folder / "libopcount_arm.a").is_file()


def test_cli_bake_params_leaves_no_inertia_field(run, tmp_path):
    result = run("generate", "--urdf", str(URDFS["pendulum"][0]), "--out", "pend", "--bake-params")
    assert result.exit_code == 0, result.output
    header = (tmp_path / "pend" / "opcount_arm.h").read_text()
    assert "char unused;" in header and "double m[OPC_DOF]" not in header


@pytest.mark.parametrize("extra, message", [
    (["--form", "paper"], "not generated for chains"),
    (["--dof", "3"], "describe the planar arm"),
])
def test_cli_refuses_in_one_line(run, tmp_path, extra, message):
    result = run("generate", "--urdf", str(URDFS["pendulum"][0]), "--out", "pend", *extra)
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "pend").exists()


def test_cli_refuses_a_non_empty_folder_and_changes_nothing(run, tmp_path):
    (tmp_path / "pend").mkdir()
    (tmp_path / "pend" / "mine.txt").write_text("keep")
    result = run("generate", "--urdf", str(URDFS["pendulum"][0]), "--out", "pend")
    assert result.exit_code == 2 and "not empty" in result.output
    assert [p.name for p in (tmp_path / "pend").iterdir()] == ["mine.txt"]


def test_cli_dh_file_with_a_prismatic_joint_equals_pinocchio(run, tmp_path):
    (tmp_path / "arm.toml").write_text(
        'name = "two"\nconvention = "modified"\ngravity = [0, 0, -9.8]\n'
        '[[joint]]\ntype = "R"\nalpha = 0.0\na = 0.0\nd = 0.1\ntheta = 0.0\nmass = 2.0\n'
        'com = [0.1, 0, 0]\ninertia = [0.1, 0, 0, 0.1, 0, 0.1]\nviscous = 0.5\n'
        '[[joint]]\ntype = "P"\nalpha = 1.5707963267948966\na = 0.3\nd = 0.0\ntheta = 0.0\nmass = 1.5\n'
        'com = [0, 0.05, 0.1]\ninertia = [0.02, 0, 0, 0.03, 0, 0.01]\n')
    result = run("generate", "--dh", "arm.toml", "--out", "two")
    assert result.exit_code == 0, result.output
    chain = load_dh_toml(tmp_path / "arm.toml")
    src = tmp_path / "two"
    fields = FIELD.findall((src / "opcount_arm.h").read_text().split("opc_arm_params")[0])
    assert ("fv", "OPC_DOF") in fields
    (tmp_path / "driver.c").write_text(driver(fields, chain.dof))
    exe = tmp_path / "driver"
    sources = sorted(str(p) for p in src.glob("*.c")) + [str(tmp_path / "driver.c")]
    done = subprocess.run([*STRICT, "-I", str(src), *sources, "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    check_against(pin_from_chain(chain), chain, exe, fields, np.random.default_rng(2))
