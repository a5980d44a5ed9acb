"""batch.c: opc_inverse_dynamics_batch and opc_central_control_batch against Pinocchio and the single calls.

Every batch length from 1 to 9 (whole blocks of 4 states, a partial last block, a lone state),
for URDF arms with random inertia, a DH chain with prismatic joints and friction (the
sign(qd) masks), baked parameters and the planar arm; on the vector path (where the processor
has AVX2) and on the forced fallbacks; under ASan/UBSan; and the kernels' operators as a C parser
counts them against their header and the programs.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from ccheck import c_operation_counts, header_counts
from oracles import rnea
from test_chain_codegen import FIELD, SANITIZE, STRICT, link_parameters, pinocchio_reference, randomized_urdf
from test_spatial import pin_from_chain, with_random_inertia

from opcount import PlanarArm
from opcount.codegen.build import load_generated
from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import generate, write_generated
from opcount.counting.ops import dag_count
from opcount.dynamics.spatial import derive_chain
from opcount.model.dh import chain_from_dh

AVX2 = "avx2" in Path("/proc/cpuinfo").read_text().split() if Path("/proc/cpuinfo").is_file() else False
LENGTHS = range(1, 10)


def fill_params(ffi, chain, baked=False):
    """opc_arm_params from the chain's masses, centres of mass and inertias (computed in the tests)."""
    p = ffi.new("opc_arm_params *")
    if baked:
        return p
    links = [link_parameters(j) for j in chain.joints]
    for name, _ in ffi.typeof("opc_arm_params").fields:
        values = list(chain.gravity) if name == "g" else [link[name] for link in links]
        getattr(p, name)[0:len(values)] = values
    return p


def states(rng, count, n):
    return {key: rng.normal(size=(count, n)) * 1.5 for key in ("q", "qd", "q_des", "qd_des", "qdd_des", "qdd")}


def run_batch(lib, p, k, x):
    """(inverse dynamics, control) of every state by the batch calls, and the same by single calls."""
    ffi, c = lib.ffi, lib.lib
    count, n = x["q"].shape
    buf = {key: np.ascontiguousarray(v) for key, v in x.items()}
    tau_id, tau_ctl = np.full((count, n), np.nan), np.full((count, n), np.nan)
    inputs = ffi.new("opc_inputs[]", count)
    for s in range(count):
        for key in ("q", "qd", "q_des", "qd_des", "qdd_des"):
            getattr(inputs[s], key)[0:n] = list(buf[key][s])
    c.opc_inverse_dynamics_batch(p, count, *(ffi.from_buffer("double[]", buf[key]) for key in ("q", "qd", "qdd")),
                                 ffi.from_buffer("double[]", tau_id))
    c.opc_central_control_batch(p, k, count, inputs, ffi.from_buffer("double[]", tau_ctl))
    single_id, single_ctl = np.zeros((count, n)), np.zeros((count, n))
    for s in range(count):
        out = ffi.new("double[]", n)
        c.opc_inverse_dynamics(p, list(buf["q"][s]), list(buf["qd"][s]), list(buf["qdd"][s]), out)
        single_id[s] = list(out)
        c.opc_central_control(p, k, ffi.addressof(inputs[s]), out)
        single_ctl[s] = list(out)
    return tau_id, tau_ctl, single_id, single_ctl


def close(ours, theirs, rel=1e-9):
    scale = max(1.0, float(np.max(np.abs(theirs))))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=rel * scale)


def gains_of(ffi, rng, n):
    kp, kv = rng.uniform(1, 50, n), rng.uniform(1, 10, n)
    return ffi.new("opc_gains *", {"kp": list(kp), "kv": list(kv)}), (kp, kv)


def check_chain(lib, chain, model, rng, baked=False, width=4 if AVX2 else 1):
    assert lib.lib.opc_batch_width() == width
    p = fill_params(lib.ffi, chain, baked)
    k, gains = gains_of(lib.ffi, rng, chain.dof)
    for count in LENGTHS:
        x = states(rng, count, chain.dof)
        tau_id, tau_ctl, single_id, single_ctl = run_batch(lib, p, k, x)
        for s in range(count):
            ref = pinocchio_reference(model, chain, gains, tuple(x[key][s] for key in
                                                                  ("q", "qd", "q_des", "qd_des", "qdd_des", "qdd")))
            close(tau_id[s], ref["inverse"])
            close(tau_ctl[s], ref["control"])
        # The same statements in the same order: only sin/cos may differ (libmvec and libm, last bit).
        close(tau_id, single_id, 1e-13)
        close(tau_ctl, single_ctl, 1e-13)


@pytest.mark.parametrize("robot", ["ur5", "panda", "iiwa"])
def test_urdf_arms_batch_equal_pinocchio(robot):
    rng = np.random.default_rng(sum(map(ord, robot)) + 7)
    chain, model = randomized_urdf(robot, rng)
    check_chain(load_generated(generate_chain(chain), part="batch"), chain, model, rng)


def friction_chain(seed=2):
    rng = np.random.default_rng(seed)
    rows = [dict(type=kind, alpha=float(rng.choice([0, np.pi / 2, -np.pi / 2])), a=float(rng.uniform(-1, 1)),
                 d=float(rng.uniform(-1, 1)), theta=float(rng.uniform(-3, 3))) for kind in "PRPR"]
    return with_random_inertia(chain_from_dh(rows, gravity=rng.normal(size=3) * 5), rng, friction=True), rng


@pytest.mark.parametrize("flag, width", [(None, 4 if AVX2 else 1), ("-DOPC_BATCH_SCALAR", 1),
                                         ("-DOPC_BATCH_NO_AVX2", 1)])
def test_prismatic_joints_and_friction_on_every_path(flag, width):
    chain, rng = friction_chain()
    code = generate_chain(chain)
    assert "opc_sign(" in code.files["batch.c"]  # Coulomb friction: sign(qd) by masks per lane
    lib = load_generated(code, part="batch", extra=[flag] if flag else [])
    check_chain(lib, chain, pin_from_chain(chain), rng, width=width)


def test_baked_parameters():
    rng = np.random.default_rng(21)
    chain, model = randomized_urdf("ur5", rng)
    code = generate_chain(chain, numeric_inertia=True)
    assert "(void)p;" in code.files["batch.c"]
    check_chain(load_generated(code, part="batch"), chain, model, rng, baked=True)


@pytest.mark.parametrize("bake", [False, True])
def test_planar_arm_batch_equal_pinocchio(bake):
    rng = np.random.default_rng(5 + bake)
    n = 5
    arm = PlanarArm(rng.uniform(0.1, 20.0, n), rng.uniform(0.1, 3.0, n), rng.uniform(0.0, 20.0))
    lib = load_generated(generate(n, arm=arm, bake_params=bake), part="batch")
    p = lib._params(arm)
    k, (kp, kv) = gains_of(lib.ffi, rng, n)
    for count in LENGTHS:
        x = states(rng, count, n)
        tau_id, tau_ctl, single_id, single_ctl = run_batch(lib, p, k, x)
        for s in range(count):
            u = x["qdd_des"][s] + kv * (x["qd_des"][s] - x["qd"][s]) + kp * (x["q_des"][s] - x["q"][s])
            close(tau_id[s], rnea(arm.masses, arm.lengths, arm.gravity, x["q"][s], x["qd"][s], x["qdd"][s]))
            close(tau_ctl[s], rnea(arm.masses, arm.lengths, arm.gravity, x["q"][s], x["qd"][s], u))
        close(tau_id, single_id, 1e-13)
        close(tau_ctl, single_ctl, 1e-13)


def test_empty_batch_touches_nothing():
    chain, model = randomized_urdf("iiwa", np.random.default_rng(1))
    lib = load_generated(generate_chain(chain), part="batch")
    p = fill_params(lib.ffi, chain)
    tau = lib.ffi.new("double[]", [7.0] * 7)
    null = lib.ffi.NULL
    lib.lib.opc_inverse_dynamics_batch(p, 0, null, null, null, tau)
    lib.lib.opc_inverse_dynamics_batch(p, -3, null, null, null, tau)
    lib.lib.opc_central_control_batch(p, null, 0, null, tau)
    assert list(tau) == [7.0] * 7


DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "opcount_arm.h"
int main(void)
{
    opc_arm_params p; opc_gains k; int count, s, i;
    double *P = (double *)&p;
    for (i = 0; i < (int)(sizeof p / sizeof(double)); ++i) if (scanf("%lf", &P[i]) != 1) return 1;
    for (i = 0; i < OPC_DOF; ++i) if (scanf("%lf %lf", &k.kp[i], &k.kv[i]) != 2) return 1;
    if (scanf("%d", &count) != 1) return 1;
    /* Exactly sized heap blocks: a read or write past a batch's last state is an ASan error. */
    opc_inputs *in = malloc(sizeof *in * count);
    double *q = malloc(sizeof(double) * count * OPC_DOF), *qd = malloc(sizeof(double) * count * OPC_DOF);
    double *qdd = malloc(sizeof(double) * count * OPC_DOF), *tau = malloc(sizeof(double) * count * OPC_DOF);
    for (s = 0; s < count; ++s)
        for (i = 0; i < OPC_DOF; ++i) {
            if (scanf("%lf %lf %lf %lf %lf %lf", &in[s].q[i], &in[s].qd[i], &in[s].q_des[i], &in[s].qd_des[i],
                      &in[s].qdd_des[i], &qdd[s * OPC_DOF + i]) != 6) return 1;
            q[s * OPC_DOF + i] = in[s].q[i];
            qd[s * OPC_DOF + i] = in[s].qd[i];
        }
    opc_inverse_dynamics_batch(&p, count, q, qd, qdd, tau);
    for (i = 0; i < count * OPC_DOF; ++i) printf("%.17g\n", tau[i]);
    opc_central_control_batch(&p, &k, count, in, tau);
    for (i = 0; i < count * OPC_DOF; ++i) printf("%.17g\n", tau[i]);
    free(in); free(q); free(qd); free(qdd); free(tau);
    return 0;
}
"""


def test_sanitizers_clean(tmp_path):
    chain, rng = friction_chain(3)
    model = pin_from_chain(chain)
    src = write_generated(generate_chain(chain), tmp_path / "src")
    (tmp_path / "driver.c").write_text(DRIVER)
    exe = tmp_path / "driver"
    done = subprocess.run([*STRICT, *SANITIZE, "-I", str(src), str(src / "central.c"), str(src / "batch.c"),
                           str(src / "opcount_trig.c"), str(tmp_path / "driver.c"), "-o", str(exe), "-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    fields = FIELD.findall((src / "opcount_arm.h").read_text().split("opc_arm_params")[0])
    links = [link_parameters(j) for j in chain.joints]
    n = chain.dof
    params = [v for f, _ in fields for v in (list(chain.gravity) if f == "g" else [link[f] for link in links])]
    kp, kv = rng.uniform(1, 50, n), rng.uniform(1, 10, n)
    for count in (1, 5, 8):
        x = states(rng, count, n)
        numbers = [*params, *np.column_stack([kp, kv]).ravel(), count]
        numbers += list(np.stack([x[key] for key in ("q", "qd", "q_des", "qd_des", "qdd_des", "qdd")], axis=-1).ravel())
        out = subprocess.run([str(exe)], input=" ".join(repr(float(v)) if not isinstance(v, int) else str(v)
                                                        for v in numbers),
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and out.stderr == "", out.stderr
        values = np.array([float(v) for v in out.stdout.split()]).reshape(2, count, n)
        for s in range(count):
            ref = pinocchio_reference(model, chain, (kp, kv), tuple(x[key][s] for key in
                                                                    ("q", "qd", "q_des", "qd_des", "qdd_des", "qdd")))
            close(values[0, s], ref["inverse"])
            close(values[1, s], ref["control"])


@pytest.mark.parametrize("robot", ["ur5", "friction"])
def test_kernel_counts_are_the_programs_counts_and_the_c_counts(robot, tmp_path):
    chain = friction_chain()[0] if robot == "friction" else randomized_urdf(robot, np.random.default_rng(3))[0]
    code = generate_chain(chain)
    folder = write_generated(code, tmp_path / "src")
    # pycparser reads the vector build with the attributes dropped (the vector types become doubles).
    (tmp_path / "batch_plain.c").write_text("#define __attribute__(x)\n" + (folder / "batch.c").read_text())
    (tmp_path / "opcount_arm.h").write_text((folder / "opcount_arm.h").read_text())
    (tmp_path / "opcount_trig.h").write_text((folder / "opcount_trig.h").read_text())
    parsed = c_operation_counts(tmp_path / "batch_plain.c", tmp_path)
    headers = header_counts((folder / "batch.c").read_text())
    programs = {"opc_inverse_dynamics_v4": derive_chain(chain).program,
                "opc_central_control_v4": derive_chain(chain, control_law=True).program}
    for fn, program in programs.items():
        expected = dag_count(program.quantities)
        head, c = headers[fn], parsed[fn]
        assert (head["adds"], head["mults"], head["divs"]) == (expected.adds, expected.mults, expected.divs), fn
        assert (c["adds"], c["mults"], c["divs"]) == (expected.adds, expected.mults, expected.divs), fn
        assert c["trig"] == 4 * head["trig"], fn  # four states' sines and cosines in one batch call
        assert head["trig"] == code.count("inverse_dynamics" if "inverse" in fn else "central").trig
    # sign(qd) is masks: no arithmetic (the block loops' + and * are on indices, not on doubles).
    assert not any(parsed["opc_sign"][key] for key in ("adds", "mults", "divs"))
