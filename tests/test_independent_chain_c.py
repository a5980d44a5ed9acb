"""Independent check of the C that `opcount generate --urdf/--dh` writes for serial chains.

Written from the documentation only (README.md, `opcount generate --help`, the generated
headers and their comments), without reading opcount's source. The reference is Pinocchio:

* URDF robots: `pin.buildModelFromUrdf`; the Panda's fingers are locked at the neutral
  configuration with `pin.buildReducedModel` (the README: joints off the chain are locked at
  q = 0 and their links ride on the chain link they hang from).
* DH tables (tests/data/dh_random_*.toml): the Pinocchio model is built here from the rows with
  the textbook transforms (standard: Rz(theta) Tz(d) Tx(a) Rx(alpha), modified / Craig:
  Rx(alpha) Tx(a) Rz(theta) Tz(d)), the joint variable added to theta (R) or d (P), the centre of
  mass and the inertia (about the centre of mass) given in the convention's link frame i.

`opc_arm_params` is filled from the Pinocchio model: per link the mass, the first moments m*c and
the inertia tensor about the *joint frame's origin* (Pinocchio's joint frame: the frame in which
joint i turns about / slides along its own axis), viscous friction from the URDF's `damping`
(DH: `viscous`), Coulomb friction from `friction` (DH: `coulomb`), armature from the DH
`armature`. Compared: opc_inverse_dynamics with rnea (+ friction), opc_mass_matrix with crba,
opc_bias with nonLinearEffects (+ friction), opc_central_control, every opc_joint_<i>_control
and (form recursive) opc_recursive_control with rnea at the commanded acceleration of Eq. 4,
u = qdd_des + kv (qd_des - qd) + kp (q_des - q) (+ friction at the measured qd).
"""

from __future__ import annotations

import atexit
import glob
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
cffi = pytest.importorskip("cffi")

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python < 3.11
    tomllib = pytest.importorskip("tomli")

DATA = Path(__file__).parent / "data"
RTOL = 1e-9
N_STATES = 3


def _compiler():
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


CC = _compiler()
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (CC, cc, gcc, clang)")


def _robots_dir():
    roots = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    for root in roots:
        for hit in glob.glob(os.path.join(root, "cmeel.prefix", "share", "example-robot-data", "robots")):
            return Path(hit)
    return None


ROBOTS = _robots_dir()


# ----------------------------------------------------------------------------------------------
# Pinocchio reference models


def _urdf_model(path, locked=()):
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        ids = [model.getJointId(name) for name in locked]
        assert all(i < model.njoints for i in ids), locked
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    friction = {"fv": np.array(model.damping), "fc": np.array(model.friction)}
    return model, friction


def _se3(R=None, p=None):
    R = np.eye(3) if R is None else np.asarray(R, dtype=float)
    p = np.zeros(3) if p is None else np.asarray(p, dtype=float)
    return pin.SE3(R, p)


def _rx(a):
    return _se3(pin.utils.rotate("x", a))


def _rz(a):
    return _se3(pin.utils.rotate("z", a))


def _tx(a):
    return _se3(p=[a, 0.0, 0.0])


def _tz(d):
    return _se3(p=[0.0, 0.0, d])


def _sym(v):
    xx, xy, xz, yy, yz, zz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


def _dh_model(path):
    """A Pinocchio model built from the DH rows, textbook transforms."""
    spec = tomllib.loads(Path(path).read_text())
    conv = spec["convention"]
    model = pin.Model()
    model.gravity = pin.Motion(np.array(spec["gravity"], dtype=float), np.zeros(3))
    parent, before = 0, _se3()  # `before`: fixed transform from the parent joint frame
    fv, fc, ia = [], [], []
    for i, row in enumerate(spec["joint"]):
        a, alpha, d, theta = (float(row[k]) for k in ("a", "alpha", "d", "theta"))
        if conv == "modified":
            placement = _rx(alpha) * _tx(a) * _rz(theta) * _tz(d)
            link = _se3()  # frame i is the joint frame
        else:
            placement = before * _rz(theta) * _tz(d)
            link = _tx(a) * _rx(alpha)  # frame i (distal) in the joint frame
            before = link
        jm = pin.JointModelRZ() if row["type"] == "R" else pin.JointModelPZ()
        jid = model.addJoint(parent, jm, placement, f"j{i + 1}")
        com = link.rotation @ np.array(row["com"], dtype=float) + link.translation
        ic = np.array(row["inertia"], dtype=float)
        ic = _sym(ic) if ic.shape == (6,) else ic
        ic = link.rotation @ ic @ link.rotation.T
        model.appendBodyToJoint(jid, pin.Inertia(float(row["mass"]), com, ic), _se3())
        parent = jid
        fv.append(float(row.get("viscous", 0.0)))
        fc.append(float(row.get("coulomb", 0.0)))
        ia.append(float(row.get("armature", 0.0)))
    model.armature = np.array(ia)
    return model, {"fv": np.array(fv), "fc": np.array(fc), "Ia": np.array(ia)}


ROBOT_SPECS = {
    "ur5": dict(urdf=("ur_description/urdf/ur5_robot.urdf",), tip="tool0"),
    "panda": dict(
        urdf=("panda_description/urdf/panda.urdf",),
        tip="panda_link8",
        locked=("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "iiwa": dict(urdf=DATA / "iiwa14.urdf"),
    "pendulum": dict(urdf=("double_pendulum_description/urdf/double_pendulum_simple.urdf",)),
    # the same with <dynamics friction="0.2">: URDF Coulomb friction -> opc_arm_params.fc
    "pendulum_coulomb": dict(
        urdf=("double_pendulum_description/urdf/double_pendulum_simple.urdf",),
        patch=('damping="0.05"', 'damping="0.05" friction="0.2"'),
    ),
    "dh_standard": dict(dh=DATA / "dh_random_standard_rprr.toml"),
    "dh_modified": dict(dh=DATA / "dh_random_modified_rrpr.toml"),
}


_PATCHED = {}


def _urdf_path(name):
    spec = ROBOT_SPECS[name]
    urdf = spec["urdf"]
    if isinstance(urdf, tuple):
        if ROBOTS is None:
            pytest.skip("example-robot-data (from the `pin` wheel) not found")
        urdf = ROBOTS / urdf[0]
    if not Path(urdf).exists():
        pytest.skip(f"{urdf} not found")
    if "patch" in spec:
        if name not in _PATCHED:
            old, new = spec["patch"]
            text = Path(urdf).read_text()
            assert old in text, f"{urdf} no longer has {old}"
            folder = Path(tempfile.mkdtemp(prefix="opc_indep_"))
            atexit.register(shutil.rmtree, folder, True)
            (folder / Path(urdf).name).write_text(text.replace(old, new))
            _PATCHED[name] = folder / Path(urdf).name
        urdf = _PATCHED[name]
    return Path(urdf)


def _source(name):
    spec = ROBOT_SPECS[name]
    if "dh" in spec:
        return ["--dh", str(spec["dh"])]
    args = ["--urdf", str(_urdf_path(name))]
    if "tip" in spec:
        args += ["--tip", spec["tip"]]
    return args


def _reference(name):
    spec = ROBOT_SPECS[name]
    if "dh" in spec:
        return _dh_model(spec["dh"])
    return _urdf_model(_urdf_path(name), spec.get("locked", ()))


# ----------------------------------------------------------------------------------------------
# Generating, compiling and loading


class Built:
    def __init__(self, folder, ffi, lib, form):
        self.folder, self.ffi, self.lib, self.form = folder, ffi, lib, form
        self.n = int(ffi.sizeof("opc_gains") // (2 * ffi.sizeof("double")))
        self.param_fields = [f for f, _ in ffi.typeof("opc_arm_params").fields]


def _build(folder: Path, form: str, source_args) -> Built:
    cmd = [sys.executable, "-m", "opcount", "generate", *source_args, "--out", str(folder)]
    if form == "numeric":
        cmd += ["--numeric-inertia"]  # the file's inertial parameters (and friction) baked in
    elif form != "cse":
        cmd += ["--form", form]
    # PYTHONSAFEPATH: run the installed opcount, not the source tree in the working directory.
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONSAFEPATH": "1"})
    assert run.returncode == 0, f"{' '.join(cmd)}\n{run.stdout}\n{run.stderr}"
    sources = sorted(str(p) for p in folder.glob("*.c"))
    lib_path = folder / "libopc_test.so"
    cc = subprocess.run(
        [
            CC,
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-shared",
            "-fPIC",
            "-o",
            str(lib_path),
            *sources,
            "-lm",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert cc.returncode == 0, cc.stderr
    assert cc.stderr.strip() == "", f"compiler warnings:\n{cc.stderr}"
    header = subprocess.run(
        [CC, "-E", "-P", str(folder / "opcount_arm.h")], capture_output=True, text=True, check=True
    ).stdout
    ffi = cffi.FFI()
    ffi.cdef(header)
    return Built(folder, ffi, ffi.dlopen(str(lib_path)), form)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    cache = {}

    def get(name, form):
        if (name, form) not in cache:
            args = _source(name)
            folder = tmp_path_factory.mktemp(f"{name}_{form}") / "gen"
            cache[name, form] = _build(folder, form, args)
        return cache[name, form]

    return get


@pytest.fixture(scope="module")
def reference():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = _reference(name)
        return cache[name]

    return get


# ----------------------------------------------------------------------------------------------
# Filling the structs


def _inertial(model):
    """Per link: mass, first moments m*c and the inertia about the joint frame's origin."""
    rows = []
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        m, c, ic = Y.mass, np.array(Y.lever), np.array(Y.inertia)
        io = ic + m * (c @ c * np.eye(3) - np.outer(c, c))
        rows.append(
            dict(
                m=m,
                mx=m * c[0],
                my=m * c[1],
                mz=m * c[2],
                XX=io[0, 0],
                XY=io[0, 1],
                XZ=io[0, 2],
                YY=io[1, 1],
                YZ=io[1, 2],
                ZZ=io[2, 2],
            )
        )
    return rows


def _params(b: Built, model, friction):
    p = b.ffi.new("opc_arm_params *")
    rows = _inertial(model)
    assert len(rows) == b.n
    for i, row in enumerate(rows):
        for key, value in row.items():
            getattr(p, key)[i] = value
    for key in ("fv", "fc", "Ia"):
        if key in b.param_fields:
            for i in range(b.n):
                getattr(p, key)[i] = float(friction.get(key, np.zeros(b.n))[i])
    unknown = set(b.param_fields) - {"m", "mx", "my", "mz", "XX", "XY", "XZ", "YY", "YZ", "ZZ", "fv", "fc", "Ia"}
    assert not unknown, f"opc_arm_params has fields the documentation does not explain: {unknown}"
    return p


def _friction_torque(b: Built, friction, qd):
    tau = np.zeros(b.n)
    if "fv" in b.param_fields:
        tau += friction["fv"] * qd
    if "fc" in b.param_fields:
        tau += friction["fc"] * np.sign(qd)
    return tau


def _dbl(b, values):
    return b.ffi.new("double[]", [float(x) for x in values])


def _arr(b, cdata, n):
    return np.array(b.ffi.unpack(cdata, n))


def _states(model, seed, count=N_STATES):
    rng = np.random.default_rng(seed)
    prismatic = np.array([j.shortname() == "JointModelPZ" for j in model.joints[1:]])
    for _ in range(count):
        q = np.where(prismatic, rng.uniform(-0.5, 0.5, model.nq), rng.uniform(-math.pi, math.pi, model.nq))
        yield q, rng.normal(0, 1.5, model.nv), rng.normal(0, 3.0, model.nv)


def _close(actual, expected, what):
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(np.asarray(actual) - np.asarray(expected))))
    assert err <= RTOL * scale, f"{what}: max |diff| {err:.3e}, scale {scale:.3e} ({err / scale:.3e} relative)"


NAMES = list(ROBOT_SPECS)


# ----------------------------------------------------------------------------------------------
# Tests


@pytest.mark.parametrize("name", NAMES)
def test_inverse_dynamics_mass_matrix_bias(name, build, reference):
    b = build(name, "cse")
    model, friction = reference(name)
    assert model.nv == b.n
    data = model.createData()
    p = _params(b, model, friction)
    M = b.ffi.new("double[]", b.n * b.n)
    tau = b.ffi.new("double[]", b.n)
    h = b.ffi.new("double[]", b.n)
    for k, (q, qd, qdd) in enumerate(_states(model, seed=zlib.crc32(name.encode()))):
        fr = _friction_torque(b, friction, qd)
        b.lib.opc_inverse_dynamics(p, _dbl(b, q), _dbl(b, qd), _dbl(b, qdd), tau)
        _close(_arr(b, tau, b.n), pin.rnea(model, data, q, qd, qdd) + fr, f"{name} tau state {k}")
        b.lib.opc_mass_matrix(p, _dbl(b, q), M)
        Mref = pin.crba(model, data, q).copy()
        Mref = np.triu(Mref) + np.triu(Mref, 1).T
        _close(_arr(b, M, b.n * b.n).reshape(b.n, b.n), Mref, f"{name} M state {k}")
        b.lib.opc_bias(p, _dbl(b, q), _dbl(b, qd), h)
        _close(_arr(b, h, b.n), pin.nonLinearEffects(model, data, q, qd) + fr, f"{name} h state {k}")


def _control_case(model, rng):
    n = model.nv
    q, qd, _ = next(_states(model, seed=int(rng.integers(2**31)), count=1))
    q_des = q + rng.normal(0, 0.1, n)
    qd_des = qd + rng.normal(0, 0.3, n)
    qdd_des = rng.normal(0, 2.0, n)
    kp, kv = rng.uniform(10, 200, n), rng.uniform(2, 30, n)
    u = qdd_des + kv * (qd_des - qd) + kp * (q_des - q)
    return q, qd, q_des, qd_des, qdd_des, kp, kv, u


@pytest.mark.parametrize("name", NAMES)
def test_central_and_joint_controllers(name, build, reference):
    b = build(name, "cse")
    model, friction = reference(name)
    data = model.createData()
    p = _params(b, model, friction)
    rng = np.random.default_rng(7)
    for k in range(N_STATES):
        q, qd, q_des, qd_des, qdd_des, kp, kv, u = _control_case(model, rng)
        gains = b.ffi.new("opc_gains *", {"kp": list(kp), "kv": list(kv)})
        inputs = b.ffi.new(
            "opc_inputs *",
            {"q": list(q), "qd": list(qd), "q_des": list(q_des), "qd_des": list(qd_des), "qdd_des": list(qdd_des)},
        )
        ref = pin.rnea(model, data, q, qd, u) + _friction_torque(b, friction, qd)
        tau = b.ffi.new("double[]", b.n)
        b.lib.opc_central_control(p, gains, inputs, tau)
        _close(_arr(b, tau, b.n), ref, f"{name} central control state {k}")
        joints = [getattr(b.lib, f"opc_joint_{i + 1}_control")(p, gains, inputs) for i in range(b.n)]
        _close(joints, ref, f"{name} joint controllers state {k}")


@pytest.mark.parametrize("name", NAMES)
def test_recursive_control(name, build, reference):
    b = build(name, "recursive")
    model, friction = reference(name)
    data = model.createData()
    p = _params(b, model, friction)
    rng = np.random.default_rng(11)
    for k in range(N_STATES):
        q, qd, q_des, qd_des, qdd_des, kp, kv, u = _control_case(model, rng)
        gains = b.ffi.new("opc_gains *", {"kp": list(kp), "kv": list(kv)})
        state = b.ffi.new(
            "opc_joint_state[]",
            [
                {"q": q[i], "qd": qd[i], "q_des": q_des[i], "qd_des": qd_des[i], "qdd_des": qdd_des[i]}
                for i in range(b.n)
            ],
        )
        tau = b.ffi.new("double[]", b.n)
        b.lib.opc_recursive_control(p, gains, state, tau)
        ref = pin.rnea(model, data, q, qd, u) + _friction_torque(b, friction, qd)
        _close(_arr(b, tau, b.n), ref, f"{name} recursive control state {k}")
        # with zero gains and the desired acceleration as qdd: plain inverse dynamics
        zero = b.ffi.new("opc_gains *")
        b.lib.opc_recursive_control(p, zero, state, tau)
        ref = pin.rnea(model, data, q, qd, qdd_des) + _friction_torque(b, friction, qd)
        _close(_arr(b, tau, b.n), ref, f"{name} recursive inverse dynamics state {k}")


@pytest.mark.parametrize("name", ["ur5", "dh_modified"])
def test_random_inertial_parameters(name, build, reference):
    """The parameters are read at run time: random full inertias (nonzero products) too."""
    b = build(name, "cse")
    model, friction = reference(name)
    model = model.copy()
    rng = np.random.default_rng(3)
    for j in range(1, model.njoints):
        A = rng.normal(0, 0.3, (3, 3))
        model.inertias[j] = pin.Inertia(float(rng.uniform(0.5, 5)), rng.normal(0, 0.2, 3), A @ A.T + 0.01 * np.eye(3))
    data = model.createData()
    p = _params(b, model, friction)
    tau = b.ffi.new("double[]", b.n)
    M = b.ffi.new("double[]", b.n * b.n)
    q, qd, qdd = next(_states(model, seed=int(rng.integers(2**31)), count=1))
    b.lib.opc_inverse_dynamics(p, _dbl(b, q), _dbl(b, qd), _dbl(b, qdd), tau)
    _close(
        _arr(b, tau, b.n),
        pin.rnea(model, data, q, qd, qdd) + _friction_torque(b, friction, qd),
        f"{name} tau, random inertias",
    )
    b.lib.opc_mass_matrix(p, _dbl(b, q), M)
    Mref = pin.crba(model, data, q).copy()
    _close(_arr(b, M, b.n * b.n).reshape(b.n, b.n), np.triu(Mref) + np.triu(Mref, 1).T, f"{name} M, random inertias")


@pytest.mark.parametrize("name", ["panda", "dh_standard", "dh_modified"])
def test_numeric_inertia_reads_the_file_like_pinocchio(name, build, reference):
    """--numeric-inertia bakes the file's values: checks how opcount reads the TOML's com and
    inertia (frame i of the convention, about the com) and the Panda's locked fingers."""
    b = build(name, "numeric")
    assert b.param_fields == ["unused"], b.param_fields
    model, friction = reference(name)
    data = model.createData()
    p = b.ffi.new("opc_arm_params *")
    fields = [f for f in ("fv", "fc") if np.any(friction.get(f, 0.0))]
    tau = b.ffi.new("double[]", b.n)
    for k, (q, qd, qdd) in enumerate(_states(model, seed=5)):
        fr = friction["fv"] * qd + friction["fc"] * np.sign(qd) if fields else 0.0
        b.lib.opc_inverse_dynamics(p, _dbl(b, q), _dbl(b, qd), _dbl(b, qdd), tau)
        _close(_arr(b, tau, b.n), pin.rnea(model, data, q, qd, qdd) + fr, f"{name} baked tau state {k}")
