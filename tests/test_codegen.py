"""Generated C controllers: compiled by the system compiler, checked against Pinocchio's rnea,
their operators counted by a real C parser, the CLI's file handling."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
from functools import cache

import numpy as np
import pytest
import sympy as sp
from ccheck import TRIG_CALLS, c_operation_counts, driver_source, header_counts
from click.testing import CliRunner
from oracles import close, rnea

from opcount import PlanarArm
from opcount.cli import cli
from opcount.codegen.build import CompiledArm, CompilerNotFound, ControlInputs, Gains, load_folder, load_generated
from opcount.codegen.perjoint import (
    MARKER,
    _is_ours,
    bake_program,
    check_output_folder,
    fold_scaled,
    generate,
    write_generated,
)
from opcount.codegen.printer import ArmCPrinter, c_double
from opcount.codegen.recursive import generate_recursive
from opcount.counting.forms import controller_counts, form_program
from opcount.counting.ops import OpCount, dag_count
from opcount.errors import InvalidInputError, OpcountError

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")

DOFS = tuple(range(1, 13))
STRICT = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


@cache
def code(dof: int, form: str = "cse"):
    return generate(dof, form=form)


@cache
def compiled(dof: int, form: str = "cse") -> CompiledArm:
    return load_generated(code(dof, form))


def random_case(rng, n):
    arm = PlanarArm(rng.uniform(0.1, 20.0, n), rng.uniform(0.1, 3.0, n), rng.uniform(0.0, 20.0))
    gains = Gains(rng.uniform(0.0, 200.0, n), rng.uniform(0.0, 40.0, n))
    inputs = ControlInputs(rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n),
                           rng.uniform(-3, 3, n), rng.uniform(-5, 5, n))
    return arm, gains, inputs


def commanded(gains, x):
    """u = qdd_des + kv (qd_des - qd) + kp (q_des - q), written out here from Eq. 4."""
    g = {k: np.asarray(v, float) for k, v in vars(gains).items()}
    x = {k: np.asarray(v, float) for k, v in vars(x).items()}
    return x["qdd_des"] + g["kv"] * (x["qd_des"] - x["qd"]) + g["kp"] * (x["q_des"] - x["q"])


# --- numbers: compiled C against Pinocchio -------------------------------------------------------


@pytest.mark.parametrize("dof", DOFS)
def test_compiled_matches_pinocchio(dof):
    lib = compiled(dof)
    assert lib.dof == dof
    rng = np.random.default_rng(1000 + dof)
    for _ in range(6):
        arm, gains, x = random_case(rng, dof)
        qdd = rng.uniform(-5, 5, dof)
        assert close(lib.inverse_dynamics(arm, x.q, x.qd, qdd), rnea(arm.masses, arm.lengths, arm.gravity,
                                                                      x.q, x.qd, qdd))
        expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
        assert close(lib.central_control(arm, gains, x), expected)
        for i in range(1, dof + 1):
            assert close(lib.joint_control(i, arm, gains, x), expected[i - 1:i])


@pytest.mark.parametrize("dof", (3, 5, 8))
def test_paper_form_joint_1_is_wrong(dof):
    # Arm held straight out, at rest, no gains: tau_1 must carry the weight of every link.
    lib = compiled(dof, "paper")
    arm = PlanarArm([1.0] * dof, [1.0] * dof, 9.81)
    zero = np.zeros(dof)
    x = ControlInputs(zero, zero, zero, zero, zero)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, zero, zero, zero)
    tau_1 = lib.joint_control(1, arm, Gains(zero, zero), x)
    assert abs(tau_1 - expected[0]) > 0.1 * abs(expected[0])
    # The last two joints carry nothing from beyond i+1: there the paper's balance is exact.
    assert close(lib.joint_controls(arm, Gains(zero, zero), x)[-2:], expected[-2:])
    # Its central controller and inverse dynamics are the correct ones.
    assert close(lib.central_control(arm, Gains(zero, zero), x), expected)


def test_paper_form_exact_for_two_links():
    lib = compiled(2, "paper")
    rng = np.random.default_rng(7)
    arm, gains, x = random_case(rng, 2)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
    assert close(lib.joint_controls(arm, gains, x), expected)


def test_cbuild_rejects_wrong_lengths_and_joints():
    lib = compiled(3)
    arm, gains, x = random_case(np.random.default_rng(0), 3)
    with pytest.raises(ValueError, match="3 entries"):
        lib.inverse_dynamics(arm, [0.0, 0.0], [0.0] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match="joint must be"):
        lib.joint_control(4, arm, gains, x)


def test_compiler_not_found_is_an_opcount_error(tmp_path):
    write_generated(code(1), tmp_path / "out")
    with pytest.raises(CompilerNotFound, match="not found") as info:
        load_folder(tmp_path / "out", cc="no-such-compiler-opcount")
    assert isinstance(info.value, OpcountError)


def test_load_folder_builds_what_generate_wrote(tmp_path):
    result = CliRunner().invoke(cli, ["generate", "--dof", "2", "--out", str(tmp_path / "c")])
    assert result.exit_code == 0, result.output
    lib = load_folder(tmp_path / "c")
    arm, gains, x = random_case(np.random.default_rng(3), 2)
    expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
    assert close(lib.joint_controls(arm, gains, x), expected)


# --- counts: a C parser against the header comments and the analyzer ----------------------------


def _check_counts(gen, tmp_path, expected_joint, expected_central, expected_id):
    folder = write_generated(gen, tmp_path / "src")
    for i in range(1, gen.dof + 1):
        path = folder / f"joint_{i}.c"
        parsed = c_operation_counts(path, tmp_path)[f"opc_joint_{i}_control"]
        header = header_counts(path.read_text())[None]
        assert parsed["other_ops"] == {}
        assert set(parsed["calls"]) <= set(TRIG_CALLS)
        trig = parsed["trig"]
        ops = OpCount(parsed["adds"], parsed["mults"], parsed["divs"])
        assert ops == OpCount(header["adds"], header["mults"], header["divs"]) == expected_joint[i - 1].ops
        assert trig == header["trig"] == expected_joint[i - 1].trig
    parsed = c_operation_counts(folder / "central.c", tmp_path)
    header = header_counts((folder / "central.c").read_text())
    for name, expected in (("opc_central_control", expected_central), ("opc_inverse_dynamics", expected_id)):
        ops = OpCount(parsed[name]["adds"], parsed[name]["mults"], parsed[name]["divs"])
        assert ops == OpCount(header[name]["adds"], header[name]["mults"], header[name]["divs"]) == expected.ops
        assert set(parsed[name]["calls"]) <= set(TRIG_CALLS)
        assert parsed[name]["trig"] == header[name]["trig"] == expected.trig
    assert all(not f["adds"] and not f["mults"] for f in c_operation_counts(folder / "messages.c", tmp_path).values())
    return folder


@pytest.mark.parametrize("dof", (1, 3, 6))
def test_c_operators_equal_header_and_analyzer_cse(dof, tmp_path):
    _check_counts(code(dof), tmp_path, controller_counts(dof, "cse", control_law=True),
                  controller_counts(dof, "central", control_law=True)[0],
                  controller_counts(dof, "central", control_law=False)[0])


def test_c_operators_3r_paper_values(tmp_path):
    # 3R cse joint costs without the control law are 163/125/79, central 163 (counted on hand-built
    # trees in test_independent_paper.py); the control law adds 4 adds + 2 mults per u_j, i.e.
    # 12 + 4*6 = 36 per joint.
    folder = _check_counts(code(3), tmp_path, controller_counts(3, "cse", control_law=True),
                           controller_counts(3, "central", control_law=True)[0],
                           controller_counts(3, "central", control_law=False)[0])
    costs = [code(3).count(str(i)).cost for i in (1, 2, 3)]
    assert costs == [163 + 36, 125 + 36, 79 + 36]
    assert code(3).count("inverse_dynamics").cost == 163
    assert "control law (u_1..u_3): adds 12, mults 6" in (folder / "joint_2.c").read_text()


@pytest.mark.parametrize("dof", (2, 4))
def test_c_operators_equal_analyze_cli(dof, tmp_path):
    # What a user compares: `opcount analyze ... --control-law --format json` and the C itself.
    result = CliRunner().invoke(cli, ["analyze", "--dof", str(dof), "--form", "cse", "--control-law",
                                      "--format", "json"])
    assert result.exit_code == 0, result.output
    joints = json.loads(result.stdout)["joints"]
    folder = write_generated(code(dof), tmp_path / "src")
    for row in joints:
        i = row["joint"]
        parsed = c_operation_counts(folder / f"joint_{i}.c", tmp_path)[f"opc_joint_{i}_control"]
        assert (parsed["adds"], parsed["mults"], parsed["trig"]) == (
            row["adds"], row["mults"], row["trig"])
        assert f"cost {row['total_cost']}" in (folder / f"joint_{i}.c").read_text()


@pytest.mark.parametrize("dof", (3, 5))
def test_c_operators_paper_form(dof, tmp_path):
    # The C executes the DAG of the paper's program; the header also states the paper's tree count.
    prog = form_program(dof, "paper", control_law=True)
    dag = [type(c)(c.label, dag_count(prog.ancestors([prog.outputs[int(c.label) - 1]])), c.trig)
           for c in controller_counts(dof, "paper", control_law=True)]
    folder = _check_counts(code(dof, "paper"), tmp_path, dag,
                           controller_counts(dof, "central", control_law=True)[0],
                           controller_counts(dof, "central", control_law=False)[0])
    tree = controller_counts(dof, "paper", control_law=True)[0].ops
    assert f"adds {tree.adds}, mults {tree.mults}" in (folder / "joint_1.c").read_text()


def test_3r_is_readable(tmp_path):
    folder = write_generated(code(3), tmp_path / "src")
    text = (folder / "joint_1.c").read_text()
    assert "    const double omega_2 = in->qd[0] + in->qd[1];" in text
    assert "    const double a2x = p2x - cent_2;" in text
    assert "    const double cent_2 = p->l[1]*omega_2*omega_2;" in text
    assert "pow(" not in text
    # One local per named quantity (plus the sines and cosines), in evaluation order.
    parsed = c_operation_counts(folder / "joint_1.c", tmp_path)["opc_joint_1_control"]
    prog = form_program(3, "cse", control_law=True)
    names = [q.name for q in prog.ancestors([prog.outputs[0]])]
    # The six sines and cosines in one batch call, on q[0..2] in place.
    assert "    opc_sincos_n(3, &in->q[0], opc_sin, opc_cos);" in text
    assert parsed["locals"] == ["opc_sin", "opc_cos", "s1", "c1", "s2", "c2", "s3", "c3", *names]


# --- baked parameters ----------------------------------------------------------------------------


def test_baked_unit_arm_without_gravity_is_the_control_law(tmp_path):
    # One link, m = l = 1, g = 0: tau = m l^2 u = u, so only u_1 (4 adds, 2 mults) is left.
    arm = PlanarArm([1.0], [1.0], 0.0)
    gen = generate(1, arm=arm, bake_params=True)
    c = gen.count("1")
    assert (c.ops, c.control, c.trig) == (OpCount(4, 2), OpCount(4, 2), 0)
    folder = write_generated(gen, tmp_path / "src")
    parsed = c_operation_counts(folder / "joint_1.c", tmp_path)["opc_joint_1_control"]
    assert (parsed["adds"], parsed["mults"], parsed["calls"]) == (4, 2, {})


@pytest.mark.parametrize("dof", (3, 5))
def test_baked_matches_pinocchio_and_ignores_params(dof, tmp_path):
    rng = np.random.default_rng(50 + dof)
    arm, _, _ = random_case(rng, dof)
    gen = generate(dof, arm=arm, bake_params=True)
    lib = load_generated(gen)
    other = PlanarArm([1.0] * dof, [1.0] * dof, 1.0)  # passed, must not be read
    for _ in range(4):
        _, gains, x = random_case(rng, dof)
        qdd = rng.uniform(-5, 5, dof)
        expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
        assert close(lib.joint_controls(other, gains, x), expected)
        assert close(lib.central_control(other, gains, x), expected)
        assert close(lib.inverse_dynamics(other, x.q, x.qd, qdd),
                     rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, qdd))
    # The header counts are those of the reduced program, and the C does exactly that.
    baked = bake_program(form_program(dof, "cse", True), arm)
    joints = []
    for c in controller_counts(dof, "cse", control_law=True):
        tau = baked.outputs[int(c.label) - 1]
        joints.append(type(c)(c.label, dag_count(fold_scaled(baked.ancestors([tau]), [tau])), c.trig))
    central = bake_program(form_program(dof, "central", True), arm)
    inverse = bake_program(form_program(dof, "central", False), arm)
    cc = controller_counts(dof, "central", True)[0]
    ic = controller_counts(dof, "central", False)[0]
    _check_counts(
        gen, tmp_path, joints,
        type(cc)("central", dag_count(fold_scaled(central.quantities, central.outputs)), cc.trig),
        type(ic)("central", dag_count(fold_scaled(inverse.quantities, inverse.outputs)), ic.trig),
    )
    # Never more work than the symbolic controller.
    for c, ref in zip(gen.counts, [*controller_counts(dof, "cse", True), cc, ic]):
        assert c.ops.adds <= ref.ops.adds and c.ops.mults <= ref.ops.mults
    assert "(void)p;" in (tmp_path / "src" / "joint_1.c").read_text()


def test_baking_makes_m_l_one_constant():
    # One link: tau_1 = l1*F1y, F1y = m1*a1y, a1y = g*c1 + l1*u1. Symbolically 5 adds, 6 mults
    # (u_1: 4 adds, 2 mults); baked, m1*l1 is one constant: n_1 = 50*a1y, so 5 adds, 5 mults.
    gen = generate(1, arm=PlanarArm([10.0], [5.0], 9.81), bake_params=True)
    assert gen.count("1").reference == OpCount(5, 6)
    assert gen.count("1").ops == OpCount(5, 5)
    assert "const double n_1 = 50.0*a1y;" in gen.files["joint_1.c"]


def test_baking_folds_unit_parameters():
    # With m_i = l_i = 1 every multiplication by a parameter disappears.
    arm = PlanarArm([1.0] * 3, [1.0] * 3, 9.81)
    gen = generate(3, arm=arm, bake_params=True)
    symbolic = controller_counts(3, "cse", control_law=True)[0].ops
    assert gen.count("1").ops.adds == symbolic.adds
    assert gen.count("1").ops.mults < symbolic.mults
    assert gen.count("1").reference == symbolic


# --- compiler hygiene ----------------------------------------------------------------------------


@pytest.mark.parametrize("dof,form", [(1, "cse"), (4, "cse"), (4, "paper")])
def test_strict_flags_and_sanitizers(dof, form, tmp_path):
    folder = write_generated(code(dof, form), tmp_path / "src")
    (folder / "driver.c").write_text(driver_source(dof))
    exe = tmp_path / "driver"
    sources = sorted(str(p) for p in folder.glob("*.c"))
    build = subprocess.run([*STRICT, "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                            "-I", str(folder), *sources, "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    rng = np.random.default_rng(dof)
    arm, gains, x = random_case(rng, dof)
    qdd = rng.uniform(-5, 5, dof)
    numbers = [*arm.masses, *arm.lengths, *gains.kp, *gains.kv, *x.q, *x.qd, *x.q_des, *x.qd_des,
               *x.qdd_des, *qdd, arm.gravity]
    run = subprocess.run([str(exe)], input=" ".join(repr(float(v)) for v in numbers), capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0 and run.stderr == "", run.stderr
    out = np.array([float(v) for v in run.stdout.split()])
    expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
    assert close(out[:dof], rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, qdd))
    assert close(out[dof:2 * dof], expected)
    if form == "cse":
        assert close(out[2 * dof:], expected)


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_makefile_builds_static_library(tmp_path):
    folder = write_generated(code(3), tmp_path / "src")
    done = subprocess.run(["make", "-s", "CFLAGS=" + " ".join(STRICT[1:])], cwd=folder, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert (folder / "libopcount_arm.a").is_file()


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
@pytest.mark.parametrize("form", ["cse", "recursive"])
def test_cmake_builds_static_library(tmp_path, form):
    folder = write_generated(generate_recursive(4) if form == "recursive" else code(4), tmp_path / "src")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(folder), "-B", str(build), "-DCMAKE_C_FLAGS=-Werror"],
                ["cmake", "--build", str(build)]):
        done = subprocess.run(cmd, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
    assert (build / "libopcount_arm.a").is_file()


# --- neighbour messages --------------------------------------------------------------------------


def _chain(lib: CompiledArm, n: int, own_at, cycles: int):
    """Run the message exchange of K_1..K_n for `cycles` cycles; return each K_i's opc_inputs per cycle."""
    ffi, c = lib.ffi, lib.lib
    up = {i: ffi.new(f"opc_msg_{i}_to_{i + 1} *") for i in range(1, n)}      # K_i -> K_{i+1}
    down = {i: ffi.new(f"opc_msg_{i + 1}_to_{i} *") for i in range(1, n)}    # K_{i+1} -> K_i
    history = []
    for t in range(cycles):
        own = {i: ffi.new("opc_joint_data *", own_at(i, t)) for i in range(1, n + 1)}
        seen, new_up, new_down = {}, {}, {}
        for i in range(1, n + 1):
            recv = ([up[i - 1]] if i > 1 else []) + ([down[i]] if i < n else [])
            seen[i] = ffi.new("opc_inputs *")
            getattr(c, f"opc_joint_{i}_inputs")(own[i], *recv, seen[i])
            if n > 1:
                relay = recv if 1 < i < n else []
                out = []
                if i > 1:
                    new_down[i - 1] = ffi.new(f"opc_msg_{i}_to_{i - 1} *")
                    out.append(new_down[i - 1])
                if i < n:
                    new_up[i] = ffi.new(f"opc_msg_{i}_to_{i + 1} *")
                    out.append(new_up[i])
                getattr(c, f"opc_joint_{i}_send")(own[i], *relay, *out)
        up, down = new_up, new_down
        history.append(seen)
    return history


@pytest.mark.parametrize("dof", (1, 3, 5))
def test_messages_arrive_after_one_cycle_per_hop(dof):
    # Joint j's reading at cycle t is 1000 j + t; K_i must see it |i - j| cycles late (Fig. 5 relaying).
    lib = compiled(dof)
    fields = ("q", "qd", "q_des", "qd_des", "qdd_des")
    stamp = lambda j, t: {f: 1000.0 * j + t + 0.1 * k for k, f in enumerate(fields)}  # noqa: E731
    history = _chain(lib, dof, stamp, cycles=2 * dof + 1)
    for t, seen in enumerate(history):
        for i in range(1, dof + 1):
            for j in range(1, dof + 1):
                lag = abs(i - j)
                want = stamp(j, t - lag) if t >= lag else {f: 0.0 for f in fields}
                assert {f: getattr(seen[i], f)[j - 1] for f in fields} == want, (t, i, j)


def test_controllers_on_relayed_data_match_pinocchio():
    dof = 5
    lib = compiled(dof)
    rng = np.random.default_rng(11)
    arm, gains, x = random_case(rng, dof)
    data = lambda j, t: {f: float(getattr(x, f)[j - 1]) for f in vars(x)}  # noqa: E731
    seen = _chain(lib, dof, data, cycles=dof)[-1]  # N - 1 cycles fill the chain
    expected = rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x))
    p, k = lib._params(arm), lib._gains(gains)
    got = [getattr(lib.lib, f"opc_joint_{i}_control")(p, k, seen[i]) for i in range(1, dof + 1)]
    assert close(np.array(got), expected)


# --- CLI and file handling -----------------------------------------------------------------------


def test_cli_writes_files_and_refuses_non_empty_folder(tmp_path):
    runner = CliRunner()
    out = tmp_path / "arm"
    result = runner.invoke(cli, ["generate", "--dof", "3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    names = {"opcount_arm.h", "joint_1.c", "joint_2.c", "joint_3.c", "central.c", "batch.c", "messages.h", "messages.c",
             "opcount_trig.h", "opcount_trig.c", "Makefile", "CMakeLists.txt", "README.md"}
    assert {p.name for p in out.iterdir()} == names
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm"]  # no temporary left behind
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    result = runner.invoke(cli, ["generate", "--dof", "2", "--out", str(out)])
    assert result.exit_code == 2
    assert "not empty" in result.output and "Traceback" not in result.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # --force replaces the generated files, drops stale joints of the earlier run, keeps the user's.
    (out / "notes.txt").write_text("mine")
    result = runner.invoke(cli, ["generate", "--dof", "2", "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    assert not (out / "joint_3.c").exists() and (out / "notes.txt").read_text() == "mine"
    assert "#define OPC_DOF 2" in (out / "opcount_arm.h").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm"]


def test_force_across_layouts_leaves_a_folder_that_builds(tmp_path):
    # recursive -> cse -> recursive: each time only the current layout's files remain (plus the user's).
    out = tmp_path / "arm"
    runner = CliRunner()
    assert runner.invoke(cli, ["generate", "--dof", "3", "--form", "recursive", "--out", str(out)]).exit_code == 0
    (out / "notes.txt").write_text("mine")
    for form, gone, there in (("cse", "chain.c", "central.c"), ("recursive", "central.c", "chain.c")):
        result = runner.invoke(cli, ["generate", "--dof", "3", "--form", form, "--out", str(out), "--force"])
        assert result.exit_code == 0, result.output
        assert not (out / gone).exists() and (out / there).exists()
        assert (out / "notes.txt").read_text() == "mine"
        sources = sorted(str(p) for p in out.glob("*.c"))
        subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-c", *sources], cwd=tmp_path, check=True)
        for obj in tmp_path.glob("*.o"):
            obj.unlink()


def test_cli_fills_an_existing_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    result = CliRunner().invoke(cli, ["generate", "--dof", "1", "--out", str(tmp_path / "empty")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "empty" / "joint_1.c").is_file()


@pytest.mark.parametrize("args,message", [
    (["--dof", "0"], "between 1 and"),
    (["--dof", "3", "--form", "tree"], "not generated"),
    (["--dof", "3", "--form", "central"], "always generated"),
    (["--dof", "2", "--masses", "1,-1", "--lengths", "1,1"], "positive"),
    (["--dof", "3", "--masses", "1,1", "--lengths", "1,1"], "--masses has 2 values for 3 links"),
    (["--dof", "3", "--params", "missing.toml"], "not found"),
])
def test_cli_bad_input_is_one_line_exit_2(args, message, tmp_path):
    out = tmp_path / "x"
    result = CliRunner().invoke(cli, ["generate", *args, "--out", str(out)])
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_out_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("keep")
    result = CliRunner().invoke(cli, ["generate", "--dof", "1", "--out", str(tmp_path / "f"), "--force"])
    assert result.exit_code == 2 and "not a folder" in result.output
    assert (tmp_path / "f").read_text() == "keep"


def test_cli_out_in_missing_folder_is_refused(tmp_path):
    result = CliRunner().invoke(cli, ["generate", "--dof", "1", "--out", str(tmp_path / "no" / "x")])
    assert result.exit_code == 2 and "does not exist" in result.output
    assert not (tmp_path / "no").exists()


def _refused(result, *words):
    """Exit 2 with exactly one line on stderr, containing every one of `words`."""
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("opcount: error: "), result.stderr
    assert all(w in lines[0] for w in words), lines[0]


def _snapshot(folder):
    """Every entry (hidden ones too): its type and, for a regular file, its bytes."""
    out = {}
    for p in folder.iterdir():
        mode = os.lstat(p).st_mode
        out[p.name] = (stat.S_IFMT(mode), p.read_bytes() if stat.S_ISREG(mode) else None)
    return out


@pytest.mark.parametrize("kind", ["folder", "symlink", "fifo"])
def test_failed_force_replaces_nothing(tmp_path, kind):
    # Every target is checked before any is replaced: a folder, symlink or pipe where a generated
    # file goes is refused by name, and the folder stays exactly as it was (no temporary left).
    out, runner = tmp_path / "gp", CliRunner()
    assert runner.invoke(cli, ["generate", "--dof", "3", "--out", str(out)]).exit_code == 0
    (out / "joint_3.c").unlink()
    if kind == "folder":
        (out / "joint_3.c").mkdir()
    elif kind == "symlink":
        (tmp_path / "elsewhere.c").write_text("mine")
        (out / "joint_3.c").symlink_to(tmp_path / "elsewhere.c")
    else:
        os.mkfifo(out / "joint_3.c")
    before = _snapshot(out)
    result = runner.invoke(cli, ["generate", "--dof", "3", "--form", "paper", "--out", str(out), "--force"])
    _refused(result, str(out / "joint_3.c"))
    assert _snapshot(out) == before
    assert kind != "symlink" or (tmp_path / "elsewhere.c").read_text() == "mine"


def test_force_removes_only_stale_files_generate_could_write(tmp_path):
    out, runner = tmp_path / "arm", CliRunner()
    assert runner.invoke(cli, ["generate", "--dof", "4", "--out", str(out)]).exit_code == 0
    # The user's copies carry the marker, but generate never writes files of these names.
    copies = {"joint_1_backup.c": "joint_1.c", "my_central_v1.c": "central.c", "joint_03.c": "joint_3.c",
              "Makefile.orig": "Makefile", "chain.c~": "central.c"}
    for copy, original in copies.items():
        shutil.copy(out / original, out / copy)
    kept = {copy: (out / copy).read_bytes() for copy in copies}
    (out / "joint_4.c").write_text("/* the user's own joint 4, no marker */\n")
    result = runner.invoke(cli, ["generate", "--dof", "2", "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    assert not (out / "joint_3.c").exists()  # stale, named like ours, marked: removed
    assert (out / "joint_4.c").read_text().startswith("/* the user's own")
    assert {copy: (out / copy).read_bytes() for copy in copies if (out / copy).exists()} == kept


@pytest.mark.parametrize("form,name", [("cse", "Makefile"), ("cse", "README.md"), ("recursive", "chain.c"),
                                       ("cse", "joint_2.c")])
def test_force_refuses_a_users_file_with_a_generated_name(tmp_path, form, name):
    # --force overwrites only what opcount wrote: a hand-written Makefile (no marker) is refused by
    # name before anything is written, and the folder stays exactly as it was.
    out, runner = tmp_path / "arm", CliRunner()
    assert runner.invoke(cli, ["generate", "--dof", "2", "--form", form, "--out", str(out)]).exit_code == 0
    (out / name).write_text("# my own\n")
    before = _snapshot(out)
    result = runner.invoke(cli, ["generate", "--dof", "3", "--form", form, "--out", str(out), "--force"])
    _refused(result, f"{out / name} was not written by opcount", "move it")
    assert _snapshot(out) == before
    with pytest.raises(InvalidInputError, match="not written by opcount"):
        write_generated(generate_recursive(2) if form == "recursive" else code(2), out, force=True)
    assert _snapshot(out) == before


def test_marker_is_found_in_a_long_header(tmp_path):
    # In central.c of a 100R arm the marker ends past character 200: it must still count as opcount's.
    head = code(10).files["central.c"].replace("planar 10R", "planar 100R").replace("--dof 10", "--dof 100")
    assert head.find(MARKER) + len(MARKER) > 200
    (tmp_path / "central.c").write_text(head)
    assert _is_ours(tmp_path / "central.c")


@pytest.mark.parametrize("value", ["1e308", "1e200"])
def test_cli_baked_overflow_is_one_line(tmp_path, value):
    out = tmp_path / "D"
    values = ",".join([value] * 3)
    result = CliRunner().invoke(cli, ["generate", "--dof", "3", "--out", str(out), "--bake-params",
                                      "--masses", values, "--lengths", values])
    _refused(result, "l1*m1", "does not fit a C double", "drop --bake-params")
    assert not out.exists()


def test_cprinter_bad_input_is_invalid_input():
    with pytest.raises(InvalidInputError, match="does not fit a C double"):
        c_double(float("inf"))
    with pytest.raises(InvalidInputError, match="1.00E"):  # shortened, not 400 digits
        c_double(sp.Integer(10) ** 400)
    with pytest.raises(InvalidInputError, match="inputs must be one of"):
        ArmCPrinter(3, "nope")
    with pytest.raises(InvalidInputError, match="DOF"):
        ArmCPrinter(0)
    with pytest.raises(InvalidInputError, match="power of a compound base"):
        ArmCPrinter(2).doprint((sp.Symbol("a") + sp.Symbol("b")) ** 2)


@pytest.mark.parametrize("kwargs,message", [
    ({"dof": 0}, "between 1 and"), ({"dof": "3"}, "whole number"), ({"form": "nope"}, "unknown form"),
    ({"form": None}, "form must be a string"), ({"form": ["cse"]}, "form must be a string"),
    ({"arm": [1.0, 1.0, 1.0]}, "must be a PlanarArm"), ({"add_cost": -1}, "add cost"),
    ({"mul_cost": "x"}, "mul cost must be a number"), ({"mul_cost": float("nan")}, "mul cost"),
    ({"add_cost": 0, "mul_cost": 0}, "both 0"),
])
def test_generate_api_bad_arguments(monkeypatch, kwargs, message):
    def too_late(*args, **kw):
        raise AssertionError("derived before checking the arguments")

    monkeypatch.setattr("opcount.codegen.perjoint.form_program", too_late)
    with pytest.raises(InvalidInputError, match=message):
        generate(**{"dof": 3, **kwargs})


def test_write_generated_bad_arguments(tmp_path):
    with pytest.raises(InvalidInputError, match="must be a path"):
        write_generated(code(1), None)
    with pytest.raises(InvalidInputError, match="must be a GeneratedCode"):
        write_generated(None, tmp_path / "x")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("form", ["cse", "recursive"])
def test_cli_zero_costs_refused(tmp_path, form):
    out = tmp_path / "x"
    result = CliRunner().invoke(cli, ["generate", "--dof", "2", "--form", form, "--out", str(out),
                                      "--add-cost", "0", "--mul-cost", "0"])
    _refused(result, "both 0")
    assert not out.exists()


@pytest.mark.parametrize("form", ["cse", "recursive"])
def test_cli_checks_the_folder_before_generating(tmp_path, monkeypatch, form):
    def too_early(*args, **kwargs):
        raise AssertionError("generated before checking --out")

    monkeypatch.setattr("opcount.cli.generate.generate", too_early)
    monkeypatch.setattr("opcount.codegen.recursive.generate_recursive", too_early)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    (tmp_path / "file").write_text("mine")
    for out, words in ((tmp_path / "full", ["not empty"]), (tmp_path / "file", ["not a folder"]),
                       (tmp_path / "no" / "x", ["does not exist"])):
        result = CliRunner().invoke(cli, ["generate", "--dof", "2", "--form", form, "--out", str(out)])
        _refused(result, str(out), *words)
    assert (tmp_path / "full" / "notes.txt").read_text() == "mine" and (tmp_path / "file").read_text() == "mine"


def test_check_output_folder(tmp_path):
    assert check_output_folder(tmp_path / "new") == tmp_path / "new" and not (tmp_path / "new").exists()
    (tmp_path / "x").write_text("")
    with pytest.raises(InvalidInputError, match="not empty"):
        check_output_folder(tmp_path)
    assert check_output_folder(tmp_path, force=True) == tmp_path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]  # the write probe is gone


def test_cli_out_dot_and_a_symlinked_folder_are_filled(tmp_path, monkeypatch):
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    result = CliRunner().invoke(cli, ["generate", "--dof", "2", "--out", "."])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "here" / "joint_2.c").is_file()
    (tmp_path / "target").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "target", target_is_directory=True)
    for extra in ([], ["--force"]):
        result = CliRunner().invoke(cli, ["generate", "--dof", "2", "--out", str(tmp_path / "link"), *extra])
        assert result.exit_code == 0, result.output
    assert (tmp_path / "link").is_symlink() and (tmp_path / "target" / "joint_2.c").is_file()
    assert not [p for p in (tmp_path / "target").iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("out,words", [("", ["name is empty"]), (" ", ["' '", "blank"]), ("\t ", ["blank"]),
                                       ("a" * 300, ["File name too long"]),
                                       ("dangling", ["dangling", "symbolic link"])])
def test_cli_bad_folder_names_are_one_line(tmp_path, monkeypatch, out, words):
    monkeypatch.chdir(tmp_path)  # empty: "" must not silently mean it
    if out == "dangling":
        (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    before = _snapshot(tmp_path)
    _refused(CliRunner().invoke(cli, ["generate", "--dof", "2", "--out", out]), *words)
    assert _snapshot(tmp_path) == before


def test_generate_help_offers_only_generated_forms():
    result = CliRunner().invoke(cli, ["generate", "--help"])
    assert result.exit_code == 0
    assert "[cse|paper|recursive]" in result.output and "'recursive'" in result.output
    # no analyzer-only form among the choices ("tree" also appears in --urdf's help: the whole tree)
    assert "|tree" not in result.output and "tree|" not in result.output and "paper-terms" not in result.output


def test_cli_bake_params_from_toml(tmp_path):
    params = tmp_path / "arm.toml"
    params.write_text("masses = [2.0, 3.0]\nlengths = [0.5, 0.25]\ngravity = 9.81\n")
    out = tmp_path / "baked"
    result = CliRunner().invoke(cli, ["generate", "--params", str(params), "--bake-params", "--out", str(out)])
    assert result.exit_code == 0, result.output
    text = (out / "joint_1.c").read_text()
    assert "p->m[" not in text and "(void)p;" in text
    lib = load_folder(out)
    arm = PlanarArm([2.0, 3.0], [0.5, 0.25], 9.81)
    _, gains, x = random_case(np.random.default_rng(5), 2)
    assert close(lib.joint_controls(arm, gains, x),
                 rnea(arm.masses, arm.lengths, arm.gravity, x.q, x.qd, commanded(gains, x)))


def test_core_refuses_bake_without_numbers_and_wrong_dof():
    with pytest.raises(InvalidInputError, match="needs the arm"):
        generate(3, bake_params=True)
    with pytest.raises(InvalidInputError, match="2 links"):
        generate(3, arm=PlanarArm([1.0, 1.0], [1.0, 1.0]))


def test_generated_code_result_object():
    gen = code(3)
    frame = gen.to_pandas()
    assert list(frame["label"]) == ["1", "2", "3", "central", "inverse_dynamics"]
    doc = gen.to_dict()
    assert doc["dof"] == 3 and doc["form"] == "cse" and not doc["baked"]
    assert "joint_3.c" in doc["files"]
    with pytest.raises(TypeError):
        gen.files["x.c"] = ""  # read-only mapping
    assert os.sep not in "".join(gen.files)  # flat file set, nothing outside DIR
