"""Every chain form, count and report: the public API and the CLI on general serial chains.

Reference figures are SymPyBotics' published operation counts of its generated inverse
dynamics (PUMA 560: 378 multiplications, 319 additions; planar n-R with full symbolic
inertia and symbolic lengths: 40n - 30 and 31n - 28); opcount's central form must need fewer.
"""

import json
import math
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

import opcount
from opcount.cli import cli
from opcount.counting.forms import program_counts
from opcount.counting.ops import count_ops
from opcount.counting.recursive import recursive_scheme_of, run_scheme
from opcount.dynamics.spatial import derive_chain
from opcount.errors import InvalidInputError
from opcount.model.dh import chain_from_dh
from opcount.model.families import planar_inertia_family, spatial_family

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA = ROBOTS / "panda_description" / "urdf" / "panda.urdf"

PUMA_ALPHA = (0.0, -math.pi / 2, 0.0, math.pi / 2, -math.pi / 2, math.pi / 2)
PUMA_A = (0.0, 0.0, 0.4318, -0.0203, 0.0, 0.0)
PUMA_D = (0.0, 0.2435, -0.0934, 0.4331, 0.0, 0.0)


def puma_rows():
    return [dict(type="R", alpha=al, a=a, d=d, theta=0.0, mass=1.0) for al, a, d in zip(PUMA_ALPHA, PUMA_A, PUMA_D)]


def puma_toml(tmp_path):
    lines = ['name = "PUMA 560"', 'convention = "modified"']
    for row in puma_rows():
        lines += ["[[joint]]", 'type = "R"'] + [f"{k} = {row[k]!r}" for k in ("alpha", "a", "d", "theta", "mass")]
    path = tmp_path / "puma.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# -- the SymPyBotics comparison ----------------------------------------------------------------


def test_puma_central_beats_sympybotics_through_the_api():
    r = opcount.analyze(chain_from_dh(puma_rows(), convention="modified"), form="central")
    ops = r.controllers[0].ops
    assert ops.mults < 378 and ops.adds < 319
    assert "inertia symbolic" in r.header and "geometry numeric" in r.header


def test_puma_central_beats_sympybotics_through_the_cli(tmp_path):
    res = run("analyze", "--dh", puma_toml(tmp_path), "--form", "central", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["model"]["geometry"] == "numeric" and doc["model"]["inertia"].startswith("symbolic")
    (row,) = doc["joints"]
    assert row["mults"] < 378 and row["adds"] < 319


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_planar_full_inertia_symbolic_lengths_beat_sympybotics(n):
    r = opcount.analyze(planar_inertia_family(n), form="central", symbolic_geometry=True)
    ops = r.controllers[0].ops
    assert ops.mults < 40 * n - 30 and ops.adds < 31 * n - 28
    assert "geometry symbolic" in r.header


def test_planar_family_sweep_cli_beats_sympybotics():
    res = run("sweep", "--family", "planar-inertia", "--dof", "2..4", "--form", "central", "--format", "json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["rows"]
    assert [r["N"] for r in rows] == [2, 3, 4]
    # numeric unit lengths: still below the symbolic-length figures
    assert all(r["mults"] < 40 * r["N"] - 30 and r["adds"] < 31 * r["N"] - 28 for r in rows)


# -- structural facts of the forms on a chain -------------------------------------------------


@pytest.mark.parametrize("chain", [spatial_family(5), planar_inertia_family(4),
                                   chain_from_dh(puma_rows(), convention="modified")],
                         ids=["spatial", "planar", "puma"])
def test_forms_relate_as_on_the_planar_arm(chain):
    res = {f: opcount.analyze(chain, form=f) for f in ("tree", "cse", "central", "recursive")}
    central = res["central"].controllers[0].ops
    # the recursive split computes every quantity exactly once, spread over the controllers
    assert sum((c.ops for c in res["recursive"].controllers), opcount.OpCount()) == central
    # joint 1's torque needs most of the program: all of it on a planar arm, where every moment is
    # about z; on a spatial arm tau_1 = z_1 . n_1 does not need every component of the later moments
    cse1 = res["cse"].controllers[0].ops
    if chain.name.startswith("planar"):
        assert cse1 == central
    else:
        assert cse1.adds <= central.adds and cse1.mults <= central.mults
        assert cse1.mults > 0.9 * central.mults
    for t, c in zip(res["tree"].controllers, res["cse"].controllers):
        assert t.ops.adds >= c.ops.adds and t.ops.mults >= c.ops.mults
    assert res["recursive"].eta_d > res["cse"].eta_d_shared


def test_recursive_split_executed_equals_rnea():
    """Each controller with only its own memory and the scheme's messages computes its torque."""
    from opcount.model.urdf import chain_from_urdf

    chain = chain_from_urdf(UR5, tip="tool0")
    d = derive_chain(chain)
    scheme = recursive_scheme_of(d.program)
    model = pin.buildModelFromUrdf(str(UR5))
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-1, 1, size=(3, chain.dof))
        values = dict(d.parameters)
        for k in range(chain.dof):
            values.update({f"q{k + 1}": q[k], f"qd{k + 1}": qd[k], f"qdd{k + 1}": qdd[k]})
        ours = run_scheme(scheme, values)
        theirs = pin.rnea(model, model.createData(), q, qd, qdd)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * max(1.0, np.abs(theirs).max()))
        np.testing.assert_allclose(opcount.inverse_dynamics(chain, q, qd, qdd), theirs, rtol=0,
                                   atol=1e-9 * max(1.0, np.abs(theirs).max()))


def test_recursive_messages_are_bounded_along_the_chain():
    scheme = recursive_scheme_of(derive_chain(spatial_family(8)).program)
    sizes = [len(s.receives) for s in scheme.forward[1:]] + [len(s.receives) for s in scheme.backward[:-1]]
    assert max(sizes) <= 20  # a spatial Newton-Euler message: w, dw, a, U (forward); f, n, q (backward)
    interior = [scheme.controller_ops(i) for i in range(3, 7)]
    assert len(set(interior)) == 1  # the same work at every interior joint, whatever N


def test_sign_is_its_own_column_never_in_the_cost():
    chain = spatial_family(3)
    joints = tuple(j.__class__(**{**j.__dict__, "coulomb": 0.5}) for j in chain.joints)
    rough = chain.__class__(joints, chain.gravity, "rough")
    d = derive_chain(rough)
    assert len(d.sign_inputs) == 3
    # Coulomb friction of joint i enters tau_i alone
    assert [c.sign for c in program_counts(d.program, "cse", d.sign_inputs)] == [1, 1, 1]
    assert program_counts(d.program, "central", d.sign_inputs)[0].sign == 3
    r = opcount.analyze(rough, form="recursive")
    assert [c.sign for c in r.controllers] == [1, 1, 1]
    assert "sign" in r.to_pandas().columns and "sign" not in opcount.analyze(3).to_pandas().columns
    # the cost is adds and mults only
    assert all(r.cost_of(c) == c.ops.adds + 4 * c.ops.mults for c in r.controllers)


def test_paper_forms_are_planar_only():
    with pytest.raises(InvalidInputError) as exc:
        opcount.analyze(spatial_family(2), form="paper")
    assert "planar arm only" in str(exc.value) and "\n" not in str(exc.value)


def test_fifty_dof_spatial_member_counts():
    r = opcount.analyze(spatial_family(50), form="central")
    assert r.controllers[0].ops.mults < 50 * 80  # linear in N, never expanded


# -- CLI --------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["table", "markdown", "csv", "json", "latex"])
def test_analyze_urdf_every_format(fmt):
    res = run("analyze", "--urdf", UR5, "--tip", "tool0", "--form", "recursive", "--format", fmt)
    assert res.exit_code == 0, res.output
    assert "Traceback" not in res.output
    if fmt == "json":
        doc = json.loads(res.stdout)
        assert doc["model"]["name"] == "ur5" and len(doc["joints"]) == 6
    elif fmt == "table":
        assert "geometry numeric" in res.stdout and "inertia symbolic" in res.stdout


def test_compare_and_derive_on_a_chain(tmp_path):
    res = run("compare", "--urdf", UR5, "--tip", "tool0", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc["forms"]) == {"tree", "cse", "central", "recursive"}
    # the timing table for a chain: tests/test_chain_timing.py
    pend = ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_simple.urdf"
    res = run("derive", "--urdf", pend)
    assert res.exit_code == 0 and "tau_1 = " in res.stdout and "qdd1" in res.stdout
    res = run("derive", "--urdf", UR5, "--tip", "tool0", "--program", "--format", "json")
    assert res.exit_code == 0 and json.loads(res.stdout)["rows"]
    res = run("derive", "--urdf", UR5, "--tip", "tool0")
    assert res.exit_code == 2 and "--program" in res.stderr


URDF_HEAD = '<?xml version="1.0"?>\n<robot name="t">\n'
LINK = ('<link name="{n}"><inertial><origin xyz="0.1 0 0"/><mass value="{m}"/>'
        '<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>\n')
JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><origin xyz="0.1 0 0"/>'
         '<axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/>{x}</joint>\n')


def urdf(tmp_path, links, joints):
    text = URDF_HEAD
    for name, m, ixx in links:
        text += LINK.format(n=name, m=m, ixx=ixx)
    for name, kind, p, c, *extra in joints:
        text += JOINT.format(n=name, t=kind, p=p, c=c, x=extra[0] if extra else "")
    path = tmp_path / "r.urdf"
    path.write_text(text + "</robot>\n")
    return path


GOOD = [("a", 1, 0.1), ("b", 1, 0.1), ("c", 1, 0.1)]


@pytest.mark.parametrize("case", ["xml", "leaves", "tip", "floating", "mimic", "nan", "negative", "notpd",
                                  "dh-field", "dh-convention", "paper"])
def test_bad_input_one_line_exit_2(tmp_path, case):
    if case == "xml":
        path = tmp_path / "bad.urdf"
        path.write_text(URDF_HEAD + '<link name="a">')
        args = ["analyze", "--urdf", path]
    elif case in ("leaves", "tip"):
        path = urdf(tmp_path, GOOD, [("j1", "revolute", "a", "b"), ("j2", "revolute", "a", "c")])
        args = ["analyze", "--urdf", path] + (["--tip", "nope"] if case == "tip" else [])
    elif case in ("floating", "mimic"):
        joints = [("j1", "revolute", "a", "b"),
                  ("j2", "floating", "b", "c") if case == "floating"
                  else ("j2", "revolute", "b", "c", '<mimic joint="j1"/>')]
        args = ["analyze", "--urdf", urdf(tmp_path, GOOD, joints)]
    elif case in ("nan", "negative", "notpd"):
        bad = {"nan": ("b", "nan", 0.1), "negative": ("b", -1, 0.1), "notpd": ("b", 1, -0.5)}[case]
        args = ["analyze", "--urdf", urdf(tmp_path, [GOOD[0], bad], [("j1", "revolute", "a", "b")])]
    elif case == "dh-field":
        path = tmp_path / "arm.toml"
        path.write_text('[[joint]]\ntype = "R"\nalpha = 0.0\na = 0.0\ntheta = 0.0\n')
        args = ["analyze", "--dh", path]
    elif case == "dh-convention":
        path = tmp_path / "arm.toml"
        path.write_text('convention = "sideways"\n[[joint]]\ntype = "R"\nalpha = 0.0\na = 0.0\nd = 0.0\ntheta = 0.0\n')
        args = ["analyze", "--dh", path]
    else:
        args = ["analyze", "--urdf", UR5, "--tip", "tool0", "--form", "paper"]
    for command in ("analyze", "compare"):
        if command == "compare" and case == "paper" or command == "analyze" and case == "leaves":
            continue  # analyze takes a tree (tests/test_tree.py); compare refuses one
        res = run(command, *args[1:])
        assert res.exit_code == 2, (case, command, res.output)
        assert res.stdout == "", (case, command)
        lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("note:")]
        assert len(lines) == 1 and "Traceback" not in res.stderr, (case, command, res.stderr)


PENDULUM = ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_simple.urdf"


def _paths(program, root, target) -> int:
    """Occurrences of `target` in the inlined tree of `root`, by plain recursion over the operands
    (exponential, fine for two joints): the count `--terms` must report."""
    if root == target:
        return 1
    qty = program.by_symbol.get(root)
    if qty is None:
        return 0
    return sum(times * _paths(program, sym, target) for sym, times in qty.operands.items())


def test_chain_terms_are_the_quantities_that_repeat_in_the_inlined_torques():
    from opcount.counting.terms import chain_repeated_terms
    from opcount.model.urdf import chain_from_urdf

    chain = chain_from_urdf(PENDULUM)
    program = opcount.derive_chain(chain).program
    report = chain_repeated_terms(chain, "cse")
    listed = {t.name: t.counts for t in report.terms}
    assert listed
    for qty in program.quantities:
        counts = tuple(_paths(program, tau, qty.symbol) for tau in program.outputs)
        repeats = sum(counts) >= 2 and count_ops(qty.expr).arith > 0
        assert (qty.name in listed) == repeats, qty.name
        if repeats:
            assert listed[qty.name] == counts, qty.name


def test_chain_terms_through_the_cli():
    res = run("analyze", "--urdf", str(PENDULUM), "--terms", "--format", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["terms"] and all(sum(t["counts"]) >= 2 for t in doc["terms"])
    bad = run("analyze", "--urdf", str(PENDULUM), "--terms", "--form", "paper")
    assert bad.exit_code == 2 and "planar arm only" in bad.output and len(bad.output.strip().splitlines()) == 1
