"""Model files are untrusted input (issue 18, parts 2 and 3): a URDF or DH table whose structure is
broken (cycles, missing or duplicate links and joints, two roots), whose vectors are malformed or
whose numbers are not finite or would overflow, or that is beyond a documented limit, is refused
with one line naming the file and the element: `InvalidInputError` from the Python API; from the
CLI one line on stderr, exit status 2, within 5 s, and no library warning. Real robots (every URDF
of example-robot-data that Pinocchio's urdfdom reads) pass the checks.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import sysconfig
import time
import warnings
from pathlib import Path

import pytest
from click.testing import CliRunner

from opcount.cli import cli
from opcount.errors import InvalidInputError
from opcount.model import limits
from opcount.model.chain import Chain, Joint
from opcount.model.dh import chain_from_dh, load_dh_toml
from opcount.model.urdf import chain_from_urdf
from opcount.model.urdftree import check_urdf_tree, read_urdf_tree

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
DATA = Path(__file__).resolve().parent / "data"
SECONDS = 5

# --- building URDF files ------------------------------------------------------------------------

INERTIAL = ('<inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{mass}"/>'
            '<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>')


def link(name, com="0 0 0.1", mass="1", ixx="0.1", inertial=None):
    body = INERTIAL.format(com=com, mass=mass, ixx=ixx) if inertial is None else inertial
    return f'<link name="{name}">{body}</link>\n'


def joint(name, parent, child, kind="revolute", xyz="0 0 0.1", rpy="0 0 0", axis="0 0 1", extra=""):
    head = f'<joint name="{name}"' + (f' type="{kind}"' if kind is not None else "") + ">"
    parts = [head]
    if parent is not None:
        parts.append(f'<parent link="{parent}"/>')
    if child is not None:
        parts.append(f'<child link="{child}"/>')
    parts.append(f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>')
    parts.append(f'<limit effort="1" velocity="1" lower="-1" upper="1"/>{extra}</joint>\n')
    return "".join(parts)


def robot(*parts, name="r", head=""):
    return f'<?xml version="1.0"?>\n{head}<robot name="{name}">\n' + "".join(parts) + "</robot>\n"


def arm(*joint_kwargs, **link_kwargs):
    """A serial arm l0 - j1 - l1 - ...; `joint_kwargs[k]` overrides joint k+1's keywords."""
    parts = [link("l0")]
    for k, kw in enumerate(joint_kwargs, start=1):
        parts.append(link(f"l{k}", **(link_kwargs if k == len(joint_kwargs) else {})))
        parts.append(joint(f"j{k}", f"l{k - 1}", f"l{k}", **kw))
    return robot(*parts)


def chain_of(n, kind="revolute"):
    return robot(link("l0"), *(link(f"l{k}") + joint(f"j{k}", f"l{k - 1}", f"l{k}", kind=kind)
                               for k in range(1, n + 1)))


def nested(depth):
    return robot(link("a"), link("b"), joint("j", "a", "b"),
                 "<gazebo>" + "<x>" * (depth - 2) + "</x>" * (depth - 2) + "</gazebo>")


CYCLE_NO_ROOT = robot(link("B"), link("C"), joint("j1", "B", "C"), joint("j2", "C", "B"))
CYCLE_BESIDE_ROOT = robot(link("A"), link("D"), link("B"), link("C"), joint("j0", "A", "D"),
                          joint("j1", "B", "C"), joint("j2", "C", "B"))

#: (case id, file text, CLI arguments after --urdf FILE, words the one line must hold)
URDF_CASES = [
    ("cycle-no-root", CYCLE_NO_ROOT, ["--base", "B"], ["joints", "form a cycle", "no root link"]),
    ("cycle-no-root-tip", CYCLE_NO_ROOT, ["--base", "B", "--tip", "C"], ["form a cycle through links B, C"]),
    ("cycle-no-root-default", CYCLE_NO_ROOT, [], ["form a cycle"]),
    ("cycle-beside-root-tip", CYCLE_BESIDE_ROOT, ["--tip", "C"], ["j2, j1 form a cycle through links B, C"]),
    ("cycle-beside-root", CYCLE_BESIDE_ROOT, [], ["form a cycle"]),
    ("cycle-beside-root-base", CYCLE_BESIDE_ROOT, ["--base", "B", "--tip", "C"], ["form a cycle"]),
    ("own-parent", robot(link("A"), link("B"), joint("j0", "A", "B"), joint("j1", "B", "B")), [],
     ["joint j1", "link B is its own parent"]),
    ("two-parents", robot(link("A"), link("B"), link("C"), joint("j0", "A", "C"), joint("j1", "B", "C")), [],
     ["link C has two parent joints, j0 and j1"]),
    ("no-parent-element", robot(link("A"), link("B"), joint("j0", None, "B")), [], ["joint j0", "no <parent"]),
    ("no-child-element", robot(link("A"), link("B"), joint("j0", "A", None)), [], ["joint j0", "no <child"]),
    ("unknown-parent", robot(link("A"), link("B"), joint("j0", "Z", "B")), [],
     ["joint j0", "<parent> names unknown link Z"]),
    ("unknown-child", robot(link("A"), link("B"), joint("j0", "A", "Z")), [],
     ["joint j0", "<child> names unknown link Z"]),
    ("duplicate-link", robot(link("A"), link("B"), link("B", mass="99"), joint("j0", "A", "B")), [],
     ["two links named B"]),
    ("duplicate-joint", robot(link("A"), link("B"), link("C"), joint("j", "A", "B"), joint("j", "B", "C")),
     ["--tip", "C"], ["two joints named j"]),
    ("two-roots", robot(link("A"), link("B"), link("C"), link("D"), joint("j0", "A", "B"), joint("j1", "C", "D")),
     ["--base", "A", "--tip", "B"], ["2 root links A, C", "one tree"]),
    ("origin-four", arm(dict(xyz="0 0 0.1 7")), [], ["joint j1", "<origin xyz>", "3 numbers, got 4"]),
    ("origin-two", arm(dict(xyz="0 0")), [], ["joint j1", "<origin xyz>", "3 numbers, got 2"]),
    ("origin-text", arm(dict(xyz="0 zero 0")), [], ["joint j1", "<origin xyz>", "'zero' is not a number"]),
    ("origin-nan", arm(dict(xyz="nan 0 0")), [], ["<origin xyz>", "'nan' is not a number"]),
    ("origin-inf", arm(dict(xyz="inf 0 0")), [], ["<origin xyz>", "'inf' is not a number"]),
    ("origin-underscore", arm(dict(xyz="1_0 0 0")), [], ["<origin xyz>", "'1_0' is not a number"]),
    ("origin-overflow", arm(dict(xyz="1e400 0 0")), [], ["<origin xyz>", "must be finite"]),
    ("origin-huge", arm(dict(xyz="1e300 0 0")), [], ["<origin xyz>", "beyond the limit of 1e+09"]),
    ("rpy-four", arm(dict(rpy="0 0 0 0")), [], ["<origin rpy>", "3 numbers, got 4"]),
    ("axis-zero", arm(dict(axis="0 0 0")), [], ["joint j1", "<axis xyz> is the zero vector"]),
    ("axis-huge", arm(dict(axis="1e300 0 0")), [], ["joint j1", "<axis xyz>", "beyond the limit"]),
    ("axis-huge-two", arm(dict(axis="1e300 1e300 0")), [], ["<axis xyz>", "beyond the limit"]),
    ("axis-inf", arm(dict(axis="inf 0 0")), [], ["<axis xyz>", "not a number"]),
    ("axis-two", arm(dict(axis="0 1")), [], ["<axis xyz>", "3 numbers, got 2"]),
    ("com-huge", arm({}, com="1e300 1e300 0"), [], ["link l1", "<inertial>", "<origin xyz>", "beyond the limit"]),
    ("com-short", arm({}, com="0 0"), [], ["link l1", "<inertial>", "<origin xyz>", "got 2"]),
    ("mass-huge", arm({}, mass="1e300"), [], ["link l1", "<mass value>", "beyond the limit"]),
    ("mass-inf", arm({}, mass="inf"), [], ["link l1", "<mass value>", "not a number"]),
    ("mass-negative", arm({}, mass="-1"), [], ["link l1", "<mass value> must be >= 0"]),
    ("mass-two", arm({}, mass="1 2"), [], ["link l1", "<mass value>", "one number"]),
    ("inertia-huge", arm({}, ixx="1e300"), [], ["link l1", "<inertia ixx>", "beyond the limit"]),
    ("inertia-missing", arm({}, inertial='<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/></inertial>'),
     [], ["link l1", "<inertia> has no ixy"]),
    ("mass-missing", arm({}, inertial='<inertial><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
                     "</inertial>"), [], ["link l1", "no <mass value"]),
    ("damping-nan", arm(dict(extra='<dynamics damping="nan"/>')), [], ["joint j1", "<dynamics damping>"]),
    ("limit-text", arm(dict(extra="")).replace('effort="1"', 'effort="lots"'), [],
     ["joint j1", "<limit effort>", "'lots' is not a number"]),
    ("two-origins", arm(dict(extra='<origin xyz="1 2 3"/>')), [], ["joint j1", "2 <origin> elements"]),
    ("two-inertials", arm({}, inertial=INERTIAL.format(com="0 0 0", mass=1, ixx=0.1) * 2), [],
     ["link l1", "2 <inertial> elements"]),
    ("unknown-type", arm(dict(kind="spherical")), [], ["joint j1", "type must be one of", "'spherical'"]),
    ("no-type", arm(dict(kind=None)), [], ["joint j1", "type must be one of", "None"]),
    ("no-link-name", robot('<link/>', link("B")), [], ["<link> on line", "no name given"]),
    ("no-joint-name", robot(link("A"), link("B"), joint("j0", "A", "B").replace(' name="j0"', "")), [],
     ["<joint> on line", "no name given"]),
    ("no-robot-name", robot(link("A")).replace(' name="r"', ""), [], ["<robot name>", "no name given"]),
    ("long-name", robot(link("A"), link("B" * 300), joint("j0", "A", "B" * 300)), [],
     ["name of 300 characters", "at most 256"]),
    ("newline-in-name", robot(link("A"), link("B"), joint("j&#10;0", "A", "B", kind="floating")), [],
     [r"joint 'j\n0' is floating"]),
    ("too-many-joints", chain_of(1001, "fixed"), [], ["1002 links and 1001 joints", "at most 1000"]),
    ("too-long-a-chain", chain_of(201), [], ["201 movable joints", "at most 200"]),
    ("too-deep", nested(40), [], ["nested more than 32 deep"]),
    ("doctype", robot(link("A"), head='<!DOCTYPE robot [<!ENTITY n "A">]>\n'), [], ["<!DOCTYPE>"]),
    ("billion-laughs", robot(link("&e;"), head='<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
                             + "".join(f'<!ENTITY {c} "{("&" + p + ";") * 10}">' for p, c in zip("abcd", "bcde"))
                             + "]>\n"), [], ["URDF file"]),
    ("external-entity", robot(link("&x;"), head='<!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/hostname">]>\n'),
     [], ["URDF file"]),
    ("not-xml", '<robot name="r"><link name="a">', [], ["not well-formed XML"]),
    ("not-a-robot", '<?xml version="1.0"?><sdf/>', [], ["root element is <'sdf'>"]),
]

#: (case id, TOML text, words)
DH_ROW = 'type = "R"\nalpha = 0.1\na = 0.2\nd = 0.3\ntheta = 0.0\n'
DH_CASES = [
    ("rows-5000", "[[joint]]\n" + ("\n[[joint]]\n".join([DH_ROW] * 5000)), ["5000 rows", "at most 200"]),
    ("rows-201", "[[joint]]\n" + ("\n[[joint]]\n".join([DH_ROW] * 201)), ["201 rows", "at most 200"]),
    ("a-huge", "[[joint]]\n" + DH_ROW.replace("a = 0.2", "a = 1e300"), ["DH row 1", "'a'", "beyond the limit"]),
    ("d-inf", "[[joint]]\n" + DH_ROW.replace("d = 0.3", "d = inf"), ["DH row 1", "'d' must be finite"]),
    ("theta-nan", "[[joint]]\n" + DH_ROW.replace("theta = 0.0", "theta = nan"), ["DH row 1", "'theta'"]),
    ("com-huge", "[[joint]]\n" + DH_ROW + "mass = 1.0\ncom = [1e300, 1e300, 0]\n", ["DH row 1", "'com'", "beyond"]),
    ("com-two", "[[joint]]\n" + DH_ROW + "com = [0, 0]\n", ["DH row 1", "'com' must be 3 numbers"]),
    ("mass-huge", "[[joint]]\n" + DH_ROW + "mass = 1e300\n", ["DH row 1", "'mass'", "beyond"]),
    ("inertia-huge", "[[joint]]\n" + DH_ROW + "inertia = [1e300, 0, 0, 1, 0, 1]\n", ["'inertia'", "beyond"]),
    ("gravity-huge", "gravity = [0, 0, -1e300]\n[[joint]]\n" + DH_ROW, ["'gravity'", "beyond"]),
    ("duplicate-names", "[[joint]]\n" + DH_ROW + 'name = "j"\n[[joint]]\n' + DH_ROW + 'name = "j"\n',
     ["DH row 2", "name j is also row 1's"]),
    ("name-not-text", "[[joint]]\n" + DH_ROW + "name = 5\n", ["DH row 1", "'name'", "must be text"]),
    ("name-too-long", f'name = "{"x" * 300}"\n[[joint]]\n' + DH_ROW, ["'name'", "at most 256"]),
    ("convention-not-text", "convention = [1]\n[[joint]]\n" + DH_ROW, ["'convention' must be text"]),
]


# --- helpers --------------------------------------------------------------------------------------


def one_line(text: str) -> str:
    assert text and "\n" not in text.strip(), text
    return text.strip()


class _Overdue(Exception):
    pass


def _alarm(signum, frame):
    raise _Overdue(f"no answer within {SECONDS} s")


def invoke(args):
    """`opcount ARGS` in-process: (result, seconds, warnings raised); overdue after SECONDS."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, SECONDS)
    start = time.monotonic()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = CliRunner().invoke(cli, args)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    return result, time.monotonic() - start, caught


@pytest.fixture(scope="module", autouse=True)
def _imports_done():
    # The 5 s bound is for the work a file causes, not for importing the CLI's modules (SymPy,
    # yourdfpy: seconds on a loaded machine), which the first invocation of a process pays.
    from opcount.model.urdf import _yourdfpy

    _yourdfpy()
    CliRunner().invoke(cli, ["analyze", "--help"])


def refused_by_cli(args, words):
    result, seconds, caught = invoke(args)
    assert not isinstance(result.exception, _Overdue), f"hung: {args}"
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert seconds < SECONDS
    assert result.stdout == ""
    line = one_line(result.stderr)
    assert line.startswith("opcount: error: ")
    assert "Warning" not in line and "site-packages" not in line
    assert [str(w.message) for w in caught] == []
    for word in words:
        assert word in line, (word, line)
    return line


def refused_by_api(load, path, words):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a library warning would be an exception here, not the one message
        with pytest.raises(InvalidInputError) as exc:
            load(path)
    line = one_line(str(exc.value))
    assert str(path) in line  # names the file ...
    for word in words:  # ... and the element
        assert word in line, (word, line)
    return line


# --- URDF -----------------------------------------------------------------------------------------


def _urdf_api_kwargs(args):
    options = dict(zip(args[::2], args[1::2]))
    return {key.lstrip("-"): value for key, value in options.items()}


@pytest.mark.parametrize("case, text, args, words", URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_broken_urdf_is_one_error_from_the_api(tmp_path, case, text, args, words):
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    refused_by_api(lambda p: chain_from_urdf(p, **_urdf_api_kwargs(args)), path, words)


@pytest.mark.parametrize("case, text, args, words", URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_broken_urdf_is_one_line_exit_2_from_the_cli(tmp_path, case, text, args, words):
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    line = refused_by_cli(["analyze", "--urdf", str(path), *args], words)
    assert str(path) in line


def test_a_urdf_larger_than_the_limit_is_refused_unread(tmp_path):
    path = tmp_path / "big.urdf"
    with path.open("wb") as f:
        f.write(b'<robot name="r">')
        f.truncate(limits.MAX_URDF_BYTES + 1)  # sparse: no 16 MB written
    refused_by_api(chain_from_urdf, path, ["larger than 16777216 bytes"])
    refused_by_cli(["analyze", "--urdf", str(path)], ["larger than 16777216 bytes"])


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.urdf"
    os.mkfifo(fifo)
    refused_by_api(chain_from_urdf, fifo, ["is not a regular file"])
    refused_by_cli(["analyze", "--urdf", str(fifo)], ["is not a regular file"])
    toml = tmp_path / "pipe.toml"
    os.mkfifo(toml)
    refused_by_api(load_dh_toml, toml, ["is not a regular file"])


@pytest.mark.parametrize("case, args", [
    ("cycle-no-root", ["--base", "B"]),  # hung (no answer in 30 s)
    ("cycle-beside-root-tip", ["--tip", "C"]),  # hung
    ("cycle-no-root-tip", ["--base", "B", "--tip", "C"]),  # answered as if nothing were wrong
    ("axis-huge-two", []),  # numpy's RuntimeWarning with its path, then the error line
    ("com-huge", []),  # RuntimeWarnings from opcount's own numpy code, then a traceback (exit 1)
    ("origin-inf", []),  # trimesh's RuntimeWarnings, then the error line
])
def test_the_audit_cases_as_a_real_process(tmp_path, case, args):
    # stderr of a real process: what numpy or trimesh would print there (warnings once per place,
    # C-level writes) cannot hide in an in-process run.
    text = {c[0]: c[1] for c in URDF_CASES}[case]
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    run = subprocess.run([sys.executable, "-m", "opcount", "analyze", "--urdf", str(path), *args],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert run.stdout == ""
    line = one_line(run.stderr)
    assert line.startswith("opcount: error: URDF file") and "Warning" not in line


def test_a_deep_fixed_subtree_off_the_chain_loads(tmp_path):
    # 999 links hang off the chain through fixed joints: merged by a walk (a recursion would
    # exceed Python's limit), their mass carried by the chain's link.
    parts = [link("base"), link("arm"), joint("j", "base", "arm"), link("f0"), joint("g0", "arm", "f0", "fixed")]
    for k in range(1, 999):
        parts += [link(f"f{k}"), joint(f"g{k}", f"f{k - 1}", f"f{k}", kind="fixed")]
    path = tmp_path / "deep.urdf"
    path.write_text(robot(*parts))
    chain = chain_from_urdf(path, tip="arm")
    assert chain.dof == 1 and chain.joints[0].mass == pytest.approx(1000.0)


def test_a_chain_at_the_limit_loads(tmp_path):
    path = tmp_path / "two_hundred.urdf"
    path.write_text(chain_of(limits.MAX_CHAIN_JOINTS))
    assert chain_from_urdf(path).dof == limits.MAX_CHAIN_JOINTS


def test_unused_joint_limits_may_be_infinite(tmp_path):
    # opcount ignores <limit>; urdfdom reads "inf" there, so the checks do too.
    path = tmp_path / "limits.urdf"
    path.write_text(arm(dict(extra="")).replace('lower="-1" upper="1"', 'lower="-inf" upper="inf"'))
    assert chain_from_urdf(path).dof == 1


def test_names_at_the_limit_and_odd_names_load(tmp_path):
    # Limits refuse only size; what a name holds is for the outputs to escape (issue 18 part 1).
    long = "L" * limits.MAX_NAME_LENGTH
    odd = "j*/ $(x) &lt;&amp;"
    path = tmp_path / "names.urdf"
    path.write_text(robot(link("A"), link(long), joint(odd, "A", long)))
    chain = chain_from_urdf(path)
    assert chain.joints[0].name == "j*/ $(x) <&"


# --- real robots ----------------------------------------------------------------------------------


def _example_urdfs():
    return sorted(ROBOTS.rglob("*.urdf"))


def test_every_example_robot_urdf_that_urdfdom_reads_passes_the_checks():
    # The oracle is urdfdom (Pinocchio's URDF parser): what it reads, the checks must not refuse.
    pin = pytest.importorskip("pinocchio")
    files = _example_urdfs() + [DATA / "iiwa14.urdf"]
    assert len(files) > 50
    passed = 0
    for path in files:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                pin.buildModelFromUrdf(str(path))
        except Exception:  # noqa: BLE001 - urdfdom refuses it: nothing to compare
            continue
        check_urdf_tree(path, read_urdf_tree(path))
        passed += 1
    assert passed > 50


@pytest.mark.parametrize("path, tip, dof", [
    (ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf", "tool0", 6),
    (ROBOTS / "panda_description" / "urdf" / "panda.urdf", "panda_hand", 7),
    (DATA / "iiwa14.urdf", None, 7),
], ids=["ur5", "panda", "iiwa14"])
def test_real_arms_load_with_pinocchios_masses(path, tip, dof):
    pin = pytest.importorskip("pinocchio")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        chain = chain_from_urdf(path, tip=tip)
    assert chain.dof == dof
    model = pin.buildModelFromUrdf(str(path))
    # Pinocchio's total mass (every body, fingers included) is what the chain carries.
    assert sum(j.mass for j in chain.joints) == pytest.approx(sum(i.mass for i in model.inertias[1:]))


# --- DH tables ------------------------------------------------------------------------------------


@pytest.mark.parametrize("case, text, words", DH_CASES, ids=[c[0] for c in DH_CASES])
def test_broken_dh_table_is_one_error_from_the_api(tmp_path, case, text, words):
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    refused_by_api(load_dh_toml, path, words)


@pytest.mark.parametrize("case, text, words", DH_CASES, ids=[c[0] for c in DH_CASES])
def test_broken_dh_table_is_one_line_exit_2_from_the_cli(tmp_path, case, text, words):
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    line = refused_by_cli(["analyze", "--dh", str(path)], words)
    assert str(path) in line


def test_chain_from_dh_refuses_too_many_rows_before_reading_them():
    rows = [dict(type="R", alpha=0.1, a=0.2, d=0.3, theta=0.0)] * 5000
    start = time.monotonic()
    with pytest.raises(InvalidInputError, match="5000 rows"):
        chain_from_dh(rows)
    assert time.monotonic() - start < 1
    assert chain_from_dh(rows[: limits.MAX_CHAIN_JOINTS]).dof == limits.MAX_CHAIN_JOINTS


def test_a_toml_file_growing_past_the_limit_is_read_only_to_the_limit(tmp_path):
    path = tmp_path / "big.toml"
    with path.open("wb") as f:
        f.truncate(2 * (1 << 20))
    refused_by_api(load_dh_toml, path, ["larger than 1048576 bytes"])


# --- the model types themselves -------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, words", [
    (dict(com=(1e300, 1e300, 0.0)), "centre of mass): 1e+300 is beyond the limit"),
    (dict(mass=1e300), "mass: 1e+300 is beyond"),
    (dict(axis=(1e300, 0.0, 0.0)), "axis: 1e+300 is beyond"),
    (dict(translation=(0.0, float("inf"), 0.0)), "translation has a NaN or infinite entry"),
    (dict(inertia=((1e300, 0, 0), (0, 1, 0), (0, 0, 1))), "inertia: 1e+300 is beyond"),
])
def test_joint_refuses_values_whose_products_overflow(kwargs, words):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInputError) as exc:
            Joint("j", "R", **kwargs)
    assert words in one_line(str(exc.value))


def test_chain_refuses_huge_gravity():
    with pytest.raises(InvalidInputError, match="gravity: -1e"):
        Chain((Joint("j", "R"),), gravity=(0.0, 0.0, -1e200))


@pytest.mark.parametrize("name, shown", [
    ("panda_joint1", "panda_joint1"),
    ("LFoot/FSR/CenterFront_sensor", "LFoot/FSR/CenterFront_sensor"),
    ("a\nb", r"'a\nb'"),
    ("\x1b]0;title\x07", r"'\x1b]0;title\x07'"),
    ("evil\u202eexe", r"'evil\u202eexe'"),
    (" padded", "' padded'"),
])
def test_names_in_messages_stay_on_one_line(name, shown):
    assert limits.named(name) == shown


def test_the_limits_are_documented_in_the_readme():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for value in ("200", "1000", "16 MiB", "1 MiB", "256", "32", "1e9"):
        assert value in readme.split("#### Model files")[1].split("####")[0], value
