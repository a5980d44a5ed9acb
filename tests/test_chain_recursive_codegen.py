"""Generated C of a serial chain's recursive split against Pinocchio, a C parser and make.

``generate_chain(chain, form="recursive")`` writes opc_k<i>_forward / opc_k<i>_backward per
joint and opc_recursive_control (chain.c). The library is compiled with the strict flags and
called through cffi; the parameter struct is filled here from each link's mass, centre of
mass and inertia (`test_chain_codegen.link_parameters`, not opcount's values). With the gains
zero the chain of steps is the inverse dynamics at qdd_des (Pinocchio's rnea plus the modelled
friction); with gains it is Eq. 4, rnea(q, qd, qdd_des + kv (qd_des - qd) + kp (q_des - q)).
"""

from __future__ import annotations

import shutil
import subprocess
from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from ccheck import TRIG_CALLS, c_operation_counts, header_counts
from test_chain_codegen import STRICT, link_parameters, pinocchio_reference, randomized_urdf
from test_spatial import URDFS, close, pin_from_chain, pin_from_urdf, with_random_inertia

from opcount.analysis.analyze import analyze_chain
from opcount.codegen.build import STRICT_FLAGS
from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import write_generated
from opcount.codegen.recursive import generate_recursive, load_recursive
from opcount.counting.recursive import recursive_scheme_of
from opcount.dynamics.spatial import derive_chain
from opcount.model.dh import chain_from_dh
from opcount.model.urdf import chain_from_urdf

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


def dh_chain(seed: int = 1):
    """Four joints, two prismatic, random DH geometry, gravity, friction (viscous and Coulomb) and armature."""
    rng = np.random.default_rng(seed)
    kinds = ["P", "R", "P", "R"]
    rows = [dict(type=kinds[k], alpha=float(rng.choice([0, np.pi / 2, -np.pi / 2, rng.uniform(-3, 3)])),
                 a=float(rng.uniform(-1, 1)), d=float(rng.uniform(-1, 1)), theta=float(rng.uniform(-3, 3)))
            for k in range(len(kinds))]
    chain = with_random_inertia(chain_from_dh(rows, convention="modified", gravity=rng.normal(size=3) * 5), rng,
                                friction=True)
    return chain, pin_from_chain(chain)


@cache
def robot(name: str):
    """(chain, Pinocchio model) with random inertial parameters."""
    if name == "dh":
        return dh_chain()
    return randomized_urdf(name, np.random.default_rng(sum(map(ord, name))))


@cache
def library(name: str):
    return load_recursive(generate_chain(robot(name)[0], "recursive"))


def fill_params(lib, chain, baked=False):
    """opc_arm_params from the links' mass, centre of mass and inertia (computed here)."""
    p = lib.ffi.new("opc_arm_params *")
    if baked:
        return p
    values = [link_parameters(j) for j in chain.joints]
    for name, _ in lib.ffi.typeof("opc_arm_params").fields:
        getattr(p, name)[0:len(chain.gravity) if name == "g" else chain.dof] = (
            list(chain.gravity) if name == "g" else [v[name] for v in values])
    return p


def recursive_torques(lib, p, gains, state):
    q, qd, q_des, qd_des, qdd_des = (np.asarray(x, float).tolist() for x in state[:5])
    k = lib.ffi.new("opc_gains *", {"kp": list(map(float, gains[0])), "kv": list(map(float, gains[1]))})
    return np.array(lib.control(p, k, q, qd, q_des, qd_des, qdd_des))


NAMES = ["ur5", "panda", "iiwa", "pendulum", "dh"]


@pytest.mark.parametrize("name", NAMES)
def test_zero_gains_give_the_inverse_dynamics_at_qdd_des(name):
    chain, model = robot(name)
    lib = library(name)
    n = chain.dof
    rng = np.random.default_rng(7)
    p = fill_params(lib, chain)
    for _ in range(3):
        state = tuple(rng.normal(size=(6, n)) * 1.5)
        state = (*state[:5], state[4])  # qdd = qdd_des
        ref = pinocchio_reference(model, chain, (np.zeros(n), np.zeros(n)), state)
        close(recursive_torques(lib, p, (np.zeros(n), np.zeros(n)), state), ref["inverse"])
        # q_des = q, qd_des = qd with gains: the same torques
        gains = (rng.uniform(1, 50, n), rng.uniform(1, 10, n))
        same = (state[0], state[1], state[0], state[1], state[4])
        close(recursive_torques(lib, p, gains, same), ref["inverse"])


@pytest.mark.parametrize("name", NAMES)
def test_gains_give_eq4_computed_from_pinocchio(name):
    chain, model = robot(name)
    lib = library(name)
    n = chain.dof
    rng = np.random.default_rng(8)
    p = fill_params(lib, chain)
    for _ in range(3):
        gains = (rng.uniform(1, 50, n), rng.uniform(1, 10, n))
        state = tuple(rng.normal(size=(6, n)) * 1.5)
        q, qd, q_des, qd_des, qdd_des, _ = state
        u = qdd_des + gains[1] * (qd_des - qd) + gains[0] * (q_des - q)  # Eq. 4, written here
        ref = pin.rnea(model, model.createData(), q, qd, u)
        viscous, coulomb = (np.array([getattr(j, k) for j in chain.joints]) for k in ("viscous", "coulomb"))
        ref = ref + viscous * qd + coulomb * np.sign(qd)
        close(recursive_torques(lib, p, gains, state), ref)


def test_baked_file_inertia_equals_pinocchio():
    path, base, tip = URDFS["ur5"]
    chain = chain_from_urdf(path, base, tip, friction=False)
    model = pin_from_urdf(path, chain)  # the file's own inertias
    baked = generate_chain(chain, "recursive", numeric_inertia=True)
    assert "char unused;" in baked.files["opcount_arm.h"] and "double m[OPC_DOF]" not in baked.files["opcount_arm.h"]
    lib = load_recursive(baked)
    rng = np.random.default_rng(9)
    n = chain.dof
    gains = (rng.uniform(1, 50, n), rng.uniform(1, 10, n))
    state = tuple(rng.normal(size=(6, n)))
    got = recursive_torques(lib, fill_params(lib, chain, baked=True), gains, state)
    close(got, pinocchio_reference(model, chain, gains, state)["control"])
    symbolic = generate_chain(chain, "recursive")
    mults = lambda code: sum(c.ops.mults for c in code.counts)  # noqa: E731
    assert mults(baked) < mults(symbolic)  # the file's zeros are exploited


@pytest.mark.parametrize("name", ["ur5", "dh"])
def test_header_counts_are_the_schemes_and_the_c_counts(name, tmp_path):
    chain, _ = robot(name)
    code = generate_chain(chain, "recursive")
    folder = write_generated(code, tmp_path / "src")
    scheme = recursive_scheme_of(derive_chain(chain, control_law=True).program, control_law=True)
    analyzed = analyze_chain(chain, "recursive", control_law=True).controllers  # opcount analyze --urdf ...
    revolute = sum(j.kind == "R" for j in chain.joints)
    for i in range(1, chain.dof + 1):
        path = folder / f"joint_{i}.c"
        headers = header_counts(path.read_text())
        parsed = c_operation_counts(path, tmp_path)
        assert set(parsed) == {f"opc_k{i}_forward", f"opc_k{i}_backward"}
        total = [0, 0]
        for fn, step in ((f"opc_k{i}_forward", scheme.forward[i - 1]), (f"opc_k{i}_backward", scheme.backward[i - 1])):
            c, head = parsed[fn], headers[fn]
            assert (head["adds"], head["mults"], head["divs"]) == (step.ops.adds, step.ops.mults, 0), fn
            assert (c["adds"], c["mults"], c["divs"]) == (step.ops.adds, step.ops.mults, 0), fn
            assert set(c["calls"]) <= set(TRIG_CALLS), fn
            # only sign(qd_i) of Coulomb friction compares (own->qd > 0.0 ? 1.0 : ...), no arithmetic
            signs = int(any(s.name == f"sgn_{i}" for q in step.quantities for s in q.operands))
            assert c["other_ops"] == ({">": signs, "<": signs} if signs else {}), fn
            assert c["trig"] == head["trig"] <= 2 * revolute, fn
            total[0] += c["adds"]
            total[1] += c["mults"]
        assert tuple(total) == (analyzed[i - 1].ops.adds, analyzed[i - 1].ops.mults)
        assert f"adds {total[0]}, mults {total[1]}" in path.read_text()
    parsed = c_operation_counts(folder / "chain.c", tmp_path)
    assert parsed["opc_recursive_control"]["adds"] == parsed["opc_recursive_control"]["mults"] == 0


def test_messages_are_the_schemes_wire_scalars():
    import re

    chain, _ = robot("ur5")
    header = generate_chain(chain, "recursive").files["opcount_arm.h"]
    structs = {name: [f.strip() for f in body.split(",")]
               for body, name in re.findall(r"typedef struct {\s*double ([^;]*);\s*} (opc_\w+);", header)}
    scheme = recursive_scheme_of(derive_chain(chain, control_law=True).program, control_law=True)
    for i in range(1, chain.dof):
        assert structs[f"opc_fwd_{i}"] == [s.name for s in scheme.forward[i - 1].sends]
        assert structs[f"opc_bwd_{i}"] == [s.name for s in scheme.backward[i].sends]
    # Across an interior UR5 joint backward: the angle q_{i+1} and the 3-D force and moment f, n.
    assert structs["opc_bwd_3"] == ["q4", "f4x", "f4y", "f4z", "n4x", "n4y", "n4z"]


def test_the_same_function_generates_the_planar_arm_and_chains():
    chain, _ = robot("pendulum")
    assert generate_chain(chain, "recursive").files == generate_recursive(chain).files
    planar = generate_recursive(3).files["opcount_arm.h"]
    assert "planar 3R arm" in planar and "double l[OPC_DOF];" in planar
    pend = generate_recursive(chain).files["opcount_arm.h"]
    assert "2-joint chain" in pend and "double XX[OPC_DOF]; /*" in pend and "double l[OPC_DOF]" not in pend


def test_hand_written_two_node_driver_and_sanitizers(tmp_path):
    """K_1 and K_2 of the pendulum called one by one, under ASan/UBSan, with only their messages."""
    chain, model = robot("pendulum")
    folder = write_generated(generate_chain(chain, "recursive"), tmp_path / "gen")
    fields = [name for name, _ in library("pendulum").ffi.typeof("opc_arm_params").fields]
    reads = "\n".join(f'    for (i = 0; i < 2; ++i) if (scanf("%lf", &p.{f}[i]) != 1) return 1;' for f in fields)
    (tmp_path / "main.c").write_text(f"""#include <stdio.h>
#include "opcount_arm.h"
int main(void)
{{
    opc_arm_params p; opc_gains k; opc_joint_state s[2]; opc_k1_mem m1; opc_k2_mem m2;
    opc_fwd_1 f1; opc_bwd_1 b1; double t1, t2; int i;
{reads}
    for (i = 0; i < 2; ++i)
        if (scanf("%lf %lf %lf %lf %lf %lf %lf", &k.kp[i], &k.kv[i], &s[i].q, &s[i].qd, &s[i].q_des,
                  &s[i].qd_des, &s[i].qdd_des) != 7) return 1;
    opc_k1_forward(&p, &k, &s[0], &m1, &f1);
    opc_k2_forward(&p, &k, &s[1], &f1, &m2);
    t2 = opc_k2_backward(&p, &k, &s[1], &m2, &b1);
    t1 = opc_k1_backward(&p, &k, &s[0], &m1, &b1);
    printf("%.17g %.17g\\n", t1, t2);
    return 0;
}}
""")
    exe = tmp_path / "driver"
    sources = [str(p) for p in sorted(folder.glob("joint_*.c"))] + [str(folder / "opcount_trig.c")]
    done = subprocess.run([*STRICT, "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                           "-I", str(folder), str(tmp_path / "main.c"), *sources, "-o", str(exe), "-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    rng = np.random.default_rng(4)
    gains = (rng.uniform(1, 50, 2), rng.uniform(1, 10, 2))
    state = tuple(rng.normal(size=(6, 2)))
    values = [link_parameters(j) for j in chain.joints]
    numbers = [v[f] for f in fields for v in values]
    numbers += [x for i in range(2) for x in (gains[0][i], gains[1][i], *(state[r][i] for r in range(5)))]
    out = subprocess.run([str(exe)], input=" ".join(repr(float(x)) for x in numbers), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    close(np.array([float(x) for x in out.stdout.split()]), pinocchio_reference(model, chain, gains, state)["control"])


# --- CLI ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bake", [False, True])
def test_cli_writes_a_folder_that_make_builds(run, tmp_path, bake):
    path = URDFS["pendulum"][0]
    result = run("generate", "--urdf", str(path), "--form", "recursive", "--out", "pend",
                 *(["--bake-params"] if bake else []))
    assert result.exit_code == 0, result.output
    folder = tmp_path / "pend"
    assert sorted(p.name for p in folder.iterdir()) == [
        "CMakeLists.txt", "Makefile", "README.md", "chain.c", "joint_1.c", "joint_2.c", "opcount_arm.h",
        "opcount_trig.c", "opcount_trig.h"]
    text = (folder / "joint_1.c").read_text()
    assert f"opcount generate --urdf {path} --form recursive" in text
    assert f"`opcount analyze --urdf {path}" in text
    assert ("char unused;" in (folder / "opcount_arm.h").read_text()) == bake
    done = subprocess.run(["make", "-s", "-C", str(folder), f"CFLAGS={' '.join(STRICT_FLAGS)}"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (folder / "libopcount_arm.a").is_file()


def test_cli_refuses_the_paper_form_for_a_chain(run, tmp_path):
    result = run("generate", "--urdf", str(URDFS["pendulum"][0]), "--form", "paper", "--out", "pend")
    assert result.exit_code == 2 and "not generated for chains" in result.output
    assert not (tmp_path / "pend").exists()
