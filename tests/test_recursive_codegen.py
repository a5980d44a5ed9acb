"""Generated C of the recursive split: compiled by gcc, the chain of calls against Pinocchio's rnea,
operators counted by a C parser against the hand count; the simulation's recursive controller."""

from __future__ import annotations

import json
import shutil
import subprocess
from functools import cache

import numpy as np
import pytest
from ccheck import TRIG_CALLS, c_operation_counts, header_counts
from click.testing import CliRunner
from oracles import rnea

from opcount import PlanarArm
from opcount.cli import cli
from opcount.codegen.build import STRICT_FLAGS
from opcount.codegen.perjoint import write_generated
from opcount.codegen.recursive import generate_recursive, load_recursive
from opcount.errors import InvalidInputError

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="needs a C compiler")
CC = shutil.which("gcc") or shutil.which("cc")

# Hand counts per controller with the control law (tests/test_recursive.py): interior 16 adds,
# 17 mults; K_1 9, 12; K_N 10, 12.
HAND = {"first": (9, 12), "interior": (16, 17), "last": (10, 12)}


@cache
def library(dof):
    return load_recursive(generate_recursive(dof))


def commanded(q, qd, q_des, qd_des, qdd_des, kp, kv):
    return qdd_des + kv * (qd_des - qd) + kp * (q_des - q)


def case(rng, n):
    arm = PlanarArm(rng.uniform(0.1, 20, n), rng.uniform(0.1, 3, n), rng.uniform(0, 20))
    x = [rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n),
         rng.uniform(-3, 3, n), rng.uniform(-5, 5, n)]
    return arm, x, rng.uniform(0, 200, n), rng.uniform(0, 40, n)


@pytest.mark.parametrize("dof", [1, 2, 3, 5, 8, 12])
def test_chain_of_calls_matches_rnea(dof):
    lib = library(dof)
    rng = np.random.default_rng(70 + dof)
    for _ in range(5):
        arm, x, kp, kv = case(rng, dof)
        expected = rnea(arm.masses, arm.lengths, arm.gravity, x[0], x[1], commanded(*x, kp, kv))
        got = lib.torques(arm, kp, kv, *x)
        assert np.allclose(got, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


DRIVER = r"""
#include <stdio.h>
#include "opcount_arm.h"
/* K_1, K_2, K_3 called one by one, each with only its own sample, memory and message. */
int main(void)
{
    opc_arm_params p; opc_gains k; opc_joint_state s[3]; int i;
    opc_k1_mem m1; opc_k2_mem m2; opc_k3_mem m3;
    opc_fwd_1 f1; opc_fwd_2 f2; opc_bwd_1 b1; opc_bwd_2 b2;
    double t1, t2, t3;
    for (i = 0; i < 3; ++i)
        if (scanf("%lf %lf %lf %lf %lf %lf %lf %lf %lf", &p.m[i], &p.l[i], &k.kp[i], &k.kv[i],
                  &s[i].q, &s[i].qd, &s[i].q_des, &s[i].qd_des, &s[i].qdd_des) != 9) return 1;
    if (scanf("%lf", &p.g) != 1) return 1;
    opc_k1_forward(&p, &k, &s[0], &m1, &f1);
    opc_k2_forward(&p, &k, &s[1], &f1, &m2, &f2);
    opc_k3_forward(&p, &k, &s[2], &f2, &m3);
    t3 = opc_k3_backward(&p, &k, &s[2], &m3, &b2);
    t2 = opc_k2_backward(&p, &k, &s[1], &m2, &b2, &b1);
    t1 = opc_k1_backward(&p, &k, &s[0], &m1, &b1);
    printf("%.17g %.17g %.17g\n", t1, t2, t3);
    return 0;
}
"""


def test_hand_written_driver_compiled_by_gcc(tmp_path):
    code = generate_recursive(3)
    folder = write_generated(code, tmp_path / "gen")
    (tmp_path / "main.c").write_text(DRIVER)
    exe = tmp_path / "driver"
    # the joints' steps and the trig unit they call (chain.c is replaced by the driver)
    sources = [str(p) for p in sorted(folder.glob("joint_*.c"))] + [str(folder / "opcount_trig.c")]
    subprocess.run([CC, *STRICT_FLAGS, "-I", str(folder), str(tmp_path / "main.c"), *sources, "-o", str(exe), "-lm"],
                   check=True, capture_output=True, text=True)
    rng = np.random.default_rng(5)
    arm, x, kp, kv = case(rng, 3)
    rows = [" ".join(repr(float(v)) for v in (arm.masses[i], arm.lengths[i], kp[i], kv[i], *(a[i] for a in x)))
            for i in range(3)]
    out = subprocess.run([str(exe)], input="\n".join(rows) + f"\n{arm.gravity!r}\n", capture_output=True,
                         text=True, check=True).stdout
    got = np.array([float(v) for v in out.split()])
    expected = rnea(arm.masses, arm.lengths, arm.gravity, x[0], x[1], commanded(*x, kp, kv))
    assert np.allclose(got, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


@pytest.mark.parametrize("dof", [2, 3, 6])
def test_operators_in_the_c_are_the_hand_count(tmp_path, dof):
    folder = write_generated(generate_recursive(dof), tmp_path / "gen")
    for i in range(1, dof + 1):
        path = folder / f"joint_{i}.c"
        parsed = c_operation_counts(path, tmp_path)
        header = header_counts(path.read_text())
        total = [0, 0]
        for fn in (f"opc_k{i}_forward", f"opc_k{i}_backward"):
            f = parsed[fn]
            assert (f["adds"], f["mults"], f["divs"]) == (header[fn]["adds"], header[fn]["mults"], 0)
            assert set(f["calls"]) <= set(TRIG_CALLS) and not f["other_ops"]
            assert f["trig"] == header[fn]["trig"]
            total[0] += f["adds"]
            total[1] += f["mults"]
        kind = "first" if i == 1 else "last" if i == dof else "interior"
        assert tuple(total) == HAND[kind], (i, total)


def test_message_structs_of_three_joints():
    import re

    header = generate_recursive(3).files["opcount_arm.h"]
    structs = {name: {f.strip() for f in body.split(",")}
               for body, name in re.findall(r"typedef struct {\s*double ([^;]*);\s*} (opc_\w+);", header)}
    # the hand count of tests/test_communication.py, with u_1 in place of qdd1 (control law)
    assert structs["opc_fwd_1"] == {"qd1", "u_1", "a1x", "a1y"}
    assert structs["opc_fwd_2"] == {"omega_2", "alpha_2", "a2x", "a2y"}
    assert structs["opc_bwd_2"] == {"q3", "F3x", "F3y", "n_3"}
    assert structs["opc_bwd_1"] == {"q2", "f2x", "f2y", "n_2"}
    assert structs["opc_k2_mem"] == {"a2x", "a2y"}  # F_2 = m_2 a_2 in the backward step
    chain = generate_recursive(3).files["chain.c"]
    calls = [line.strip().split("(")[0].split("= ")[-1] for line in chain.splitlines()
             if "opc_k" in line and "(" in line]
    assert calls == ["opc_k1_forward", "opc_k2_forward", "opc_k3_forward",
                     "opc_k3_backward", "opc_k2_backward", "opc_k1_backward"]


def test_generate_cli(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    res = runner.invoke(cli, ["generate", "--dof", "3", "--form", "cse", "--out", "gen"], catch_exceptions=False)
    assert res.exit_code == 0
    res = runner.invoke(cli, ["generate", "--dof", "3", "--form", "recursive", "--out", "gen", "--force"],
                        catch_exceptions=False)
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in (tmp_path / "gen").iterdir())
    assert names == ["CMakeLists.txt", "Makefile", "README.md", "chain.c", "joint_1.c", "joint_2.c", "joint_3.c",
                     "opcount_arm.h", "opcount_trig.c", "opcount_trig.h"]
    bad = runner.invoke(cli, ["generate", "--dof", "3", "--form", "recursive", "--out", "g2", "--bake-params"],
                        catch_exceptions=False)
    assert bad.exit_code == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_generation_builds_each_symbol_vector_a_bounded_number_of_times(monkeypatch):
    # The printer and the trig lookup used to rebuild every N-long symbol vector for each of the
    # 2N steps (and inside loops over joints): cubic in N, 33 s at N = 100. Now once per N.
    from opcount.dynamics.newton_euler import ArmSymbols

    calls = []
    vec = ArmSymbols._vec
    monkeypatch.setattr(ArmSymbols, "_vec", lambda self, stem: calls.append(stem) or vec(self, stem))
    n = 37
    generate_recursive(n)
    assert len(calls) <= 10 * n


# --- simulation --------------------------------------------------------------------------------


def test_simulated_recursive_delay_is_the_timing_models_latency():
    from opcount.simulation import simulate as sim

    arm = PlanarArm([10.0] * 3, [5.0, 6.0, 5.0], 9.81)
    scenario = sim.default_scenario(arm, duration=0.5)
    T, H = 1e-5, 2e-4
    timing = sim.Timing("honest", T, add_cost=1, mul_cost=4, hop_latency=H)
    ts, td, cost, basis = timing.resolve("recursive", 3)
    # Control law: 45 + 72 + 46 + 3 * 12 = 199 units in sequence, four hops (hand count).
    assert cost == 199 and td == pytest.approx(199 * T + 4 * H) and ts == td
    result = sim.simulate(scenario, ("recursive", "central"), sim.Timing("honest", T), comparisons=False)
    rec, cen = result.run("recursive"), result.run("central")
    assert rec.backend == "c"
    assert rec.td == cen.td  # no hop latency: the sweeps cost exactly the central controller's work
    assert np.allclose(rec.q, cen.q, atol=1e-10) and np.allclose(rec.tau, cen.tau, atol=1e-7)


def test_simulate_cli_recursive(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["simulate", "--controller", "recursive", "--duration", "0.2", "--hop-latency",
                                   "1e-4", "--format", "json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert "recursive" in json.dumps(doc)
    bad = CliRunner().invoke(cli, ["simulate", "--controller", "recursive", "--hop-latency", "-1"],
                             catch_exceptions=False)
    assert bad.exit_code == 2


@pytest.mark.parametrize("kwargs,message", [
    ({"dof": 0}, "between 1 and"), ({"dof": "3"}, "whole number"), ({"add_cost": -1}, "add cost"),
    ({"mul_cost": "x"}, "mul cost must be a number"), ({"mul_cost": float("nan")}, "mul cost"),
    ({"add_cost": 0, "mul_cost": 0}, "both 0"),
])
def test_generate_recursive_bad_arguments(monkeypatch, kwargs, message):
    def too_late(*args, **kw):
        raise AssertionError("derived before checking the arguments")

    monkeypatch.setattr("opcount.codegen.recursive.recursive_scheme", too_late)
    with pytest.raises(InvalidInputError, match=message):
        generate_recursive(**{"dof": 3, **kwargs})
