"""Inverse dynamics per call on URDF arms: opcount's generated C vs Pinocchio vs CasADi's C (run by hand).

    python benchmarks/bench_chain_inverse_dynamics.py [--reps 11] [--seconds 0.05] [ROBOT ...]
                                                      (default robots: ur5 panda iiwa)

One native process times, for each robot and interleaved round by round:

  opc -O2        `opc_inverse_dynamics` of `opcount generate --urdf` (symbolic inertia, read from
                 opc_arm_params at run time), compiled as shipped: -std=c99 -O2
  opc -O3 native the same source at -O3 -march=native
  opc batch -O2  `opc_inverse_dynamics_batch` of the same folder (batch.c, -O2 as shipped) over all
                 1024 states in one call, ns per state (4 states per AVX2 vector where the
                 processor has AVX2, else a loop of single calls: the width is printed)
  pinocchio      Pinocchio's C++ rnea (libpinocchio_default of the `pin` wheel, as
                 bench_inverse_dynamics.py), on a model built joint by joint from the same chain
  casadi -O2     CasADi's C (CodeGenerator) of a spatial RNEA written here in SX over the same chain,
                 with the same run-time parameters as an input (m, m c, inertia about the joint origin)
  trig sin+cos   the floor: the sin and cos calls of opc_inverse_dynamics alone (-fno-builtin: no fusing)
  trig sincos    the same angles with one glibc sincos each
  trig batch     the same angles through the shipped opcount_trig.c batch (opc_sincos_n: libmvec
                 where GCC and glibc allow), what opc_inverse_dynamics itself calls

Each is a call into its own translation unit, walking the same 1024 random states; a loop
lasts about --seconds; --reps rounds. Printed: median [min, max] ns per call, and the ratios
pinocchio/opc and casadi/opc per round (median [min, max]), and the batch's throughput per state
against the single call (opc -O2 / opc batch) and against Pinocchio. Before timing, every implementation
is checked against Pinocchio to 1e-9 relative. Operation counts: opcount's header counts,
CasADi's SX instructions by kind (Pinocchio's are not countable here).

Needs pip install '.[bench]' (pin, cmeel-eigen, casadi) and g++.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from opcount.codegen.build import find_compiler
from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import write_generated
from opcount.dynamics.spatial import derive_chain
from opcount.model.chain import INERTIAL_NAMES
from opcount.model.urdf import chain_from_urdf

sys.path.insert(0, str(Path(__file__).resolve().parent))  # harness.py, however this script is started
from harness import cmeel_prefix, compile_pinocchio, run  # noqa: E402

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
TESTS = Path(__file__).resolve().parents[1] / "tests"
URDFS = {
    "ur5": (ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf", None, "tool0"),
    "panda": (ROBOTS / "panda_description" / "urdf" / "panda.urdf", None, "panda_link8"),
    "iiwa": (TESTS / "data" / "iiwa14.urdf", None, None),
}
STATES = 1024
TAGS = ("opc_O2", "opc_O3native", "opc_batch_O2", "pinocchio", "casadi_O2", "trig_sep", "trig_sincos",
        "trig_batch")
RENAMED = ("opc_inverse_dynamics", "opc_central_control", "opc_mass_matrix", "opc_bias", "opc_inverse_dynamics_batch",
           "opc_central_control_batch", "opc_batch_width")

# pin_make of the Pinocchio part (harness.PIN_HEAD before it, harness.PIN_EVAL_TIME after).
PIN_MAKE = r"""
static bool unit(const double *a, int k)
{
    for (int d = 0; d < 3; ++d) if (a[d] != (d == k ? 1.0 : 0.0)) return false;
    return true;
}

PinArm *pin_make(int n, const int *kind, const double *axis, const double *rot, const double *trans,
                 const double *mass, const double *com, const double *inertia, const double *g)
{
    using namespace pinocchio;
    Model model;
    JointIndex parent = 0;
    for (int k = 0; k < n; ++k) {
        const double *a = axis + 3 * k;
        Eigen::Vector3d ax(a[0], a[1], a[2]);
        Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rot + 9 * k);
        SE3 placement(R, Eigen::Vector3d(trans[3 * k], trans[3 * k + 1], trans[3 * k + 2]));
        std::string name = "joint" + std::to_string(k + 1);
        JointIndex j;
        if (kind[k] == 0) {
            if (unit(a, 0)) j = model.addJoint(parent, JointModelRX(), placement, name);
            else if (unit(a, 1)) j = model.addJoint(parent, JointModelRY(), placement, name);
            else if (unit(a, 2)) j = model.addJoint(parent, JointModelRZ(), placement, name);
            else j = model.addJoint(parent, JointModelRevoluteUnaligned(ax), placement, name);
        } else {
            if (unit(a, 0)) j = model.addJoint(parent, JointModelPX(), placement, name);
            else if (unit(a, 1)) j = model.addJoint(parent, JointModelPY(), placement, name);
            else if (unit(a, 2)) j = model.addJoint(parent, JointModelPZ(), placement, name);
            else j = model.addJoint(parent, JointModelPrismaticUnaligned(ax), placement, name);
        }
        Eigen::Matrix3d I = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(inertia + 9 * k);
        model.appendBodyToJoint(j, Inertia(mass[k], Eigen::Vector3d(com[3 * k], com[3 * k + 1], com[3 * k + 2]), I),
                                SE3::Identity());
        parent = j;
    }
    model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
    return new PinArm{model, Data(model)};
}

"""

PIN_MAKE_DECL = """
PinArm *pin_make(int n, const int *kind, const double *axis, const double *rot, const double *trans,
                 const double *mass, const double *com, const double *inertia, const double *g);
"""

# One timing translation unit per (robot, implementation), compiled -O2; CALL is the call per state.
LOOP_C = r"""
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <time.h>
{includes}

{prelude}

static void one(const double *params, const double *q, const double *qd, const double *qdd, double *tau)
{{
{call}
}}

void {name}_eval(const double *params, const double *q, const double *qd, const double *qdd, double *tau)
{{
{setup}
    one(params, q, qd, qdd, tau);
}}

double {name}_time(const double *params, int states, const double *Q, const double *V, const double *A,
                   long iters, double *sink)
{{
    double tau[{n}], acc = 0;
    struct timespec t0, t1;
    long it;
{setup}
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (it = 0; it < iters; ++it) {{
        int s = (int)(it % states);
        one(params, Q + s * {n}, V + s * {n}, A + s * {n}, tau);
        acc += tau[0];
    }}
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *sink += acc;
    return ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)iters;
}}
"""

# The batch: eval checks lane 0 of a block of 4 distinct states (main checks states 0..63 of 1024); time
# runs whole batches over every state, `iters` states in all, and returns ns per state.
BATCH_LOOP_C = r"""
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <time.h>
#include "opcount_arm.h"
{prelude}

void {name}_eval(const double *params, const double *q, const double *qd, const double *qdd, double *tau)
{{
    double out[4 * {n}];
    memcpy(&P, params, sizeof P);
    opc_inverse_dynamics_batch(&P, 4, q, qd, qdd, out);
    memcpy(tau, out, sizeof(double) * {n});
}}

int {name}_width(void)
{{
    return opc_batch_width();
}}

double {name}_time(const double *params, int states, const double *Q, const double *V, const double *A,
                   long iters, double *sink)
{{
    static double tau[1024 * {n}];
    double acc = 0;
    struct timespec t0, t1;
    long rounds = iters / states > 0 ? iters / states : 1, r;
    memcpy(&P, params, sizeof P);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (r = 0; r < rounds; ++r) {{
        opc_inverse_dynamics_batch(&P, states, Q, V, A, tau);
        acc += tau[r % (states * {n})];
    }}
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *sink += acc;
    return ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)(rounds * states);
}}
"""

TRIG_C = r"""
#define _GNU_SOURCE
#include <math.h>
void {name}(const double *q, double *s, double *c)
{{
{body}
}}
"""


def param_vector(chain) -> np.ndarray:
    """opc_arm_params as doubles: each stem (m, mx, .., ZZ) an OPC_DOF array, in the header's order."""
    n = chain.dof
    values = dict((s.name, v) for s, v in derive_chain(chain).parameters)
    return np.array([values[f"{stem}_{i}"] for stem in INERTIAL_NAMES for i in range(1, n + 1)])


# --- CasADi: a spatial RNEA over SX, written here from the textbook recursion --------------------


def casadi_rnea(chain, name: str):
    import casadi as ca

    n = chain.dof
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    p = ca.SX.sym("p", 10 * n)  # the opc_arm_params layout
    par = {stem: [p[k * n + i] for i in range(n)] for k, stem in enumerate(INERTIAL_NAMES)}

    def vec(x):
        return ca.vertcat(*[float(v) for v in x])

    def rodrigues(axis, s, c):
        k = np.array(axis, float)
        K = ca.SX(np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]))
        return c * ca.SX.eye(3) + s * K + (1 - c) * ca.SX(np.outer(k, k))

    Rs, ps, zs = [], [], []
    for k, j in enumerate(chain.joints):
        rf = ca.SX(np.array(j.rotation))
        z = vec(j.axis)
        if j.kind == "R":
            Rs.append(ca.mtimes(rf, rodrigues(j.axis, ca.sin(q[k]), ca.cos(q[k]))))
            ps.append(vec(j.translation))
        else:
            Rs.append(rf)
            ps.append(vec(j.translation) + ca.mtimes(rf, z) * q[k])
        zs.append(z)
    w, dw, a = ca.SX.zeros(3), ca.SX.zeros(3), -vec(chain.gravity)
    W, DW, A = [], [], []
    for k, j in enumerate(chain.joints):
        RT = Rs[k].T
        a = ca.mtimes(RT, a + ca.cross(dw, ps[k]) + ca.cross(w, ca.cross(w, ps[k])))
        w_in, dw_in = ca.mtimes(RT, w), ca.mtimes(RT, dw)
        if j.kind == "R":
            w = w_in + zs[k] * qd[k]
            dw = dw_in + zs[k] * qdd[k] + ca.cross(w, zs[k] * qd[k])
        else:
            w, dw = w_in, dw_in
            a = a + 2 * ca.cross(w, zs[k] * qd[k]) + zs[k] * qdd[k]
        W.append(w)
        DW.append(dw)
        A.append(a)
    tau = [None] * n
    f = nn = None
    for k in reversed(range(n)):
        m = par["m"][k]
        h = ca.vertcat(par["mx"][k], par["my"][k], par["mz"][k])
        I = ca.vertcat(ca.horzcat(par["XX"][k], par["XY"][k], par["XZ"][k]),
                       ca.horzcat(par["XY"][k], par["YY"][k], par["YZ"][k]),
                       ca.horzcat(par["XZ"][k], par["YZ"][k], par["ZZ"][k]))
        F = m * A[k] + ca.cross(DW[k], h) + ca.cross(W[k], ca.cross(W[k], h))
        N = ca.mtimes(I, DW[k]) + ca.cross(W[k], ca.mtimes(I, W[k])) + ca.cross(h, A[k])
        if f is None:
            f, nn = F, N
        else:
            rf, rn = ca.mtimes(Rs[k + 1], f), ca.mtimes(Rs[k + 1], nn)
            f, nn = F + rf, N + rn + ca.cross(ps[k + 1], rf)
        tau[k] = ca.dot(zs[k], nn if chain.joints[k].kind == "R" else f)
    return ca.Function(name, [q, qd, qdd, p], [ca.vertcat(*tau)])


def casadi_counts(fn) -> dict:
    import casadi as ca

    kinds = {ca.OP_ADD: "adds", ca.OP_SUB: "adds", ca.OP_TWICE: "adds", ca.OP_MUL: "mults", ca.OP_SQ: "mults",
             ca.OP_DIV: "divs", ca.OP_SIN: "trig", ca.OP_COS: "trig", ca.OP_NEG: "negs"}
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}
    out = {"adds": 0, "mults": 0, "divs": 0, "trig": 0, "negs": 0, "other": 0}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op not in skip:
            out[kinds.get(op, "other")] += 1
    return out


# --- the build ---------------------------------------------------------------------------------------


def build(robots, work: Path):
    prefix = cmeel_prefix()
    cc = find_compiler()
    cxx = "g++"
    objs, blocks, info = [], [], {}
    objs.append(str(compile_pinocchio(work, PIN_MAKE, PIN_MAKE_DECL, cxx=cxx)))

    def compile_c(src: Path, flags, extra=()):
        obj = src.with_suffix(".o")
        run([*cc, *flags, *extra, "-c", str(src), "-o", str(obj)])
        objs.append(str(obj))

    decls = []
    for robot in robots:
        path, base, tip = URDFS[robot]
        chain = chain_from_urdf(path, base, tip, friction=False)
        n = chain.dof
        print(f"{robot}: generating and compiling ...", file=sys.stderr)
        code = generate_chain(chain)
        src = write_generated(code, work / f"{robot}_opc")
        if not any(o.endswith("opcount_trig.o") for o in objs):
            # The sin/cos batches (opc_sincos_n, ...) take N as an argument: one build serves every robot.
            run([*cc, "-std=c99", "-O2", "-I", str(src), "-c", str(src / "opcount_trig.c"),
                 "-o", str(work / "opcount_trig.o")])
            objs.append(str(work / "opcount_trig.o"))
        params = param_vector(chain)
        cas = casadi_rnea(chain, f"cas_{robot}")
        info[robot] = dict(n=n, opc=code.count("inverse_dynamics"), casadi=casadi_counts(cas))
        # opcount at two optimisation levels, functions renamed per build so one process holds all.
        for tag, opt in (("opc_O2", ["-O2"]), ("opc_O3native", ["-O3", "-march=native"])):
            name = f"{robot}_{tag}"
            ren = [f"-D{f}={name}_{f}" for f in RENAMED]
            obj = work / f"{name}_central.o"
            run([*cc, "-std=c99", *opt, *ren, "-I", str(src), "-c", str(src / "central.c"), "-o", str(obj)])
            objs.append(str(obj))
            if tag == "opc_O2":  # the batch as shipped, over this build's opc_inverse_dynamics
                batch = f"{robot}_opc_batch_O2"
                run([*cc, "-std=c99", *opt, *ren, "-I", str(src), "-c", str(src / "batch.c"),
                     "-o", str(work / f"{batch}_batch.o")])
                objs.append(str(work / f"{batch}_batch.o"))
                loop = work / f"{batch}_loop.c"
                loop.write_text(BATCH_LOOP_C.format(name=batch, n=n, prelude=(
                    f"typedef char size_check[sizeof(opc_arm_params) == {8 * len(params)} ? 1 : -1];\n"
                    "static opc_arm_params P;")))
                compile_c(loop, ["-std=c99", "-O2", *ren, "-I", str(src)])
            loop = work / f"{name}_loop.c"
            loop.write_text(LOOP_C.format(
                includes='#include "opcount_arm.h"', name=name, n=n,
                prelude=f"typedef char size_check[sizeof(opc_arm_params) == {8 * len(params)} ? 1 : -1];\n"
                        "static opc_arm_params P; /* filled once per loop, not per call */",
                setup="    memcpy(&P, params, sizeof P);",
                call="    (void)params;\n    opc_inverse_dynamics(&P, q, qd, qdd, tau);"))
            compile_c(loop, ["-std=c99", "-O2", *ren, "-I", str(src)])
        # CasADi's C of the same inverse dynamics.
        cas_dir = work / f"{robot}_casadi"
        cas_dir.mkdir()
        cg_name = f"cas_{robot}.c"
        import casadi as ca

        gen = ca.CodeGenerator(cg_name, {"with_header": True})
        gen.add(cas)
        gen.generate(str(cas_dir) + "/")
        compile_c(cas_dir / cg_name, ["-O2"])
        name = f"{robot}_casadi_O2"
        sz = dict(arg=cas.sz_arg(), res=cas.sz_res(), iw=max(1, cas.sz_iw()), w=max(1, cas.sz_w()))
        loop = work / f"{name}_loop.c"
        loop.write_text(LOOP_C.format(
            includes=f'#include "cas_{robot}.h"', name=name, n=n, setup="",
            prelude=f"static const casadi_real *arg[{sz['arg']}]; static casadi_real *res[{sz['res']}];\n"
                    f"static casadi_int iw[{sz['iw']}]; static casadi_real w[{sz['w']}];",
            call=f"    arg[0] = q; arg[1] = qd; arg[2] = qdd; arg[3] = params; res[0] = tau;\n"
                 f"    cas_{robot}(arg, res, iw, w, 0);"))
        compile_c(loop, ["-std=c99", "-O2", "-I", str(cas_dir)])
        # The floor: sin and cos of the revolute angles, in their own translation unit.
        # Exactly the sines and cosines opc_inverse_dynamics calls (e.g. not joint 1's when its axis is gravity's).
        prog = derive_chain(chain).program
        used = {s.name for s in prog.input_leaves(prog.outputs) if s in prog.trig_inputs}
        sep = [f"    {t}[{k}] = {fn}(q[{k}]);" for k in range(n) for t, fn in (("s", "sin"), ("c", "cos"))
               if f"{t}{k + 1}" in used]
        both = [f"    sincos(q[{k}], &s[{k}], &c[{k}]);" for k in range(n) if {f"s{k + 1}", f"c{k + 1}"} & used]
        assert len(sep) == code.count("inverse_dynamics").trig
        for tag, body, flags in (("trig_sep", "\n".join(sep), ["-fno-builtin"]),
                                 ("trig_sincos", "\n".join(both), [])):
            name = f"{robot}_{tag}"
            trig = work / f"{name}_fn.c"
            trig.write_text(TRIG_C.format(name=f"{name}_fn", body=body))
            compile_c(trig, ["-std=c99", "-O2", *flags])
            loop = work / f"{name}_loop.c"
            loop.write_text(LOOP_C.format(
                includes="", name=name, n=n, setup="",
                prelude=f"void {name}_fn(const double *q, double *s, double *c);",
                call=f"    double c[{n}] = {{0}};\n    (void)params; (void)qd; (void)qdd;\n"
                     f"    tau[0] = 0.0;\n    {name}_fn(q, tau, c);\n    tau[0] += c[0];"))
            compile_c(loop, ["-std=c99", "-O2"])
        # The floor as shipped: the same angles through opcount_trig.c's batch (vectorised where it can be).
        angles = [k for k in range(n) if {f"s{k + 1}", f"c{k + 1}"} & used]
        name = f"{robot}_trig_batch"
        loop = work / f"{name}_loop.c"
        loop.write_text(LOOP_C.format(
            includes='#include "opcount_trig.h"', name=name, n=n, setup="", prelude="",
            call=f"    double x[{len(angles)}], s[{len(angles)}], c[{len(angles)}];\n"
                 "    (void)params; (void)qd; (void)qdd;\n"
                 + "".join(f"    x[{j}] = q[{k}];\n" for j, k in enumerate(angles))
                 + f"    opc_sincos_n({len(angles)}, x, s, c);\n    tau[0] = s[0] + c[0];"))
        compile_c(loop, ["-std=c99", "-O2", "-I", str(src)])
        decls.append(f'extern "C" int {robot}_opc_batch_O2_width(void);')
        for tag in TAGS:
            if tag != "pinocchio":
                decls.append(f'extern "C" void {robot}_{tag}_eval(const double *, const double *, const double *, '
                             f'const double *, double *);\n'
                             f'extern "C" double {robot}_{tag}_time(const double *, int, const double *, '
                             f'const double *, const double *, long, double *);')
        blocks.append(robot_block(robot, chain, params))
    main = work / "main.cpp"
    main.write_text(MAIN_HEAD + "\n".join(decls) + "\n" + MAIN_BODY.replace("@BLOCKS@", "\n".join(blocks)))
    exe = work / "bench"
    run([cxx, "-std=c++17", "-O2", "-I", str(work), str(main), *objs, "-o", str(exe), "-L", str(prefix / "lib"),
         f"-Wl,-rpath,{prefix / 'lib'}", "-lpinocchio_default", "-lm"])
    return exe, info


def _arr(kind: str, values) -> str:
    return "{" + ", ".join(repr(float(v)) if kind == "double" else str(int(v)) for v in values) + "}"


def robot_block(robot: str, chain, params) -> str:
    j = chain.joints
    n = chain.dof
    fields = dict(
        kind=("int", [0 if x.kind == "R" else 1 for x in j]),
        axis=("double", np.concatenate([x.axis for x in j])),
        rot=("double", np.concatenate([np.array(x.rotation).ravel() for x in j])),
        trans=("double", np.concatenate([x.translation for x in j])),
        mass=("double", [x.mass for x in j]),
        com=("double", np.concatenate([x.com for x in j])),
        inertia=("double", np.concatenate([np.array(x.inertia).ravel() for x in j])),
        grav=("double", chain.gravity),
        params=("double", params),
    )
    decl = "\n".join(f"        static const {t} {k}[] = {_arr(t, v)};" for k, (t, v) in fields.items())
    impls = ", ".join(f"{{\"{tag}\", {robot}_{tag}_eval, {robot}_{tag}_time}}" for tag in TAGS if tag != "pinocchio")
    return f"""    {{
{decl}
        Impl impls[] = {{{impls}}};
        std::printf("width {robot} %d\\n", {robot}_opc_batch_O2_width());
        bench_robot("{robot}", {n}, kind, axis, rot, trans, mass, com, inertia, grav, params, impls,
                    sizeof impls / sizeof impls[0], reps, seconds);
    }}"""


MAIN_HEAD = r"""
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>
#include "bench.hpp"
"""

MAIN_BODY = r"""
typedef void (*EvalFn)(const double *, const double *, const double *, const double *, double *);
typedef double (*TimeFn)(const double *, int, const double *, const double *, const double *, long, double *);
struct Impl { const char *tag; EvalFn eval; TimeFn time; };
static double sink = 0;

static void bench_robot(const char *robot, int n, const int *kind, const double *axis, const double *rot,
                        const double *trans, const double *mass, const double *com, const double *inertia,
                        const double *grav, const double *params, Impl *impls, int nimpl, int reps, double seconds)
{
    const int states = 1024;
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> ang(-3.14, 3.14), vel(-3, 3), acc(-5, 5);
    std::vector<double> Q(states * n), V(states * n), A(states * n);
    for (int i = 0; i < states * n; ++i) { Q[i] = ang(rng); V[i] = vel(rng); A[i] = acc(rng); }
    PinArm *arm = pin_make(n, kind, axis, rot, trans, mass, com, inertia, grav);
    for (int k = 0; k < nimpl; ++k) {
        if (impls[k].tag[0] == 't') continue;  /* the trig floor computes no torques */
        double worst = 0;
        for (int s = 0; s < 64; ++s) {
            std::vector<double> a(n), b(n);
            impls[k].eval(params, &Q[s * n], &V[s * n], &A[s * n], a.data());
            pin_eval(arm, n, &Q[s * n], &V[s * n], &A[s * n], b.data());
            double scale = 1;
            for (int i = 0; i < n; ++i) scale = std::fmax(scale, std::fabs(b[i]));
            for (int i = 0; i < n; ++i) worst = std::fmax(worst, std::fabs(a[i] - b[i]) / scale);
        }
        std::printf("check %s %s %g\n", robot, impls[k].tag, worst);
        if (worst > 1e-9) { std::printf("MISMATCH %s %s %g\n", robot, impls[k].tag, worst); std::exit(1); }
    }
    std::vector<long> iters(nimpl + 1, 1000);
    for (int k = 0; k <= nimpl; ++k) {
        for (;;) {
            double ns = k < nimpl ? impls[k].time(params, states, Q.data(), V.data(), A.data(), iters[k], &sink)
                                  : pin_time(arm, n, states, Q.data(), V.data(), A.data(), iters[k], &sink);
            if (ns * iters[k] >= seconds * 1e9 || iters[k] >= (1L << 30)) break;
            iters[k] *= 2;
        }
    }
    for (int r = 0; r < reps; ++r) {
        for (int k = 0; k <= nimpl; ++k) {
            double ns = k < nimpl ? impls[k].time(params, states, Q.data(), V.data(), A.data(), iters[k], &sink)
                                  : pin_time(arm, n, states, Q.data(), V.data(), A.data(), iters[k], &sink);
            std::printf("time %s %s %d %.4f\n", robot, k < nimpl ? impls[k].tag : "pinocchio", r, ns);
        }
    }
}

int main(int argc, char **argv)
{
    int reps = argc > 1 ? std::atoi(argv[1]) : 11;
    double seconds = argc > 2 ? std::atof(argv[2]) : 0.05;
@BLOCKS@
    std::printf("sink %g\n", sink == 12345.678 ? 1.0 : 0.0);
    return 0;
}
"""


def spread(xs) -> str:
    return f"{statistics.median(xs):8.1f} [{min(xs):.1f}, {max(xs):.1f}]"


def ratio(xs) -> str:
    return f"{statistics.median(xs):5.2f} [{min(xs):.2f}, {max(xs):.2f}]"


def main(argv) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", help=f"any of {', '.join(URDFS)} (default: all)")
    parser.add_argument("--reps", type=int, default=11)
    parser.add_argument("--seconds", type=float, default=0.05, help="length of one timed loop")
    args = parser.parse_args(argv)
    args.robots = args.robots or list(URDFS)
    unknown = [r for r in args.robots if r not in URDFS]
    if unknown:
        parser.error(f"unknown robot {unknown[0]!r}; choose from {', '.join(URDFS)}")
    work = Path(tempfile.mkdtemp(prefix="opcount-chain-bench-"))
    exe, info = build(args.robots, work)
    print("timing ...", file=sys.stderr)
    out = run([str(exe), str(args.reps), str(args.seconds)])
    times: dict = {}
    for line in out.splitlines():
        f = line.split()
        if f[0] == "check":
            print(f"check {f[1]:6} {f[2]:13} max rel. difference to pinocchio rnea {float(f[3]):.1e}")
        elif f[0] == "width":
            info[f[1]]["width"] = int(f[2])
        elif f[0] == "time":
            times.setdefault(f[1], {}).setdefault(f[2], []).append(float(f[4]))
    print(f"\nns per call, median [min, max] of {args.reps} rounds; one process, one run")
    for robot in args.robots:
        t = times[robot]
        n = info[robot]["n"]
        print(f"\n{robot} ({n} joints)")
        for tag in TAGS:
            print(f"  {tag:14} {spread(t[tag])}")
        for base in ("opc_O2", "opc_O3native"):
            pin_r = [p / o for p, o in zip(t["pinocchio"], t[base])]
            cas_r = [c / o for c, o in zip(t["casadi_O2"], t[base])]
            share = [s / o for s, o in zip(t["trig_sep"], t[base])]
            share2 = [s / o for s, o in zip(t["trig_sincos"], t[base])]
            share3 = [s / o for s, o in zip(t["trig_batch"], t[base])]
            print(f"  {base:14} pinocchio/opc {ratio(pin_r)}  casadi/opc {ratio(cas_r)}  "
                  f"trig share sin+cos {ratio(share)}  sincos {ratio(share2)}  batch {ratio(share3)}")
        per_state = [o / b for o, b in zip(t["opc_O2"], t["opc_batch_O2"])]
        pin_b = [p / b for p, b in zip(t["pinocchio"], t["opc_batch_O2"])]
        print(f"  opc_batch_O2   {info[robot]['width']} states a vector step; per state: single/batch "
              f"{ratio(per_state)}  pinocchio/batch {ratio(pin_b)}")
        o, c = info[robot]["opc"], info[robot]["casadi"]
        print(f"  operations: opcount adds {o.ops.adds} mults {o.ops.mults} sin/cos {o.trig}; "
              f"casadi adds {c['adds']} mults {c['mults']} negs {c['negs']} divs {c['divs']} "
              f"sin/cos {c['trig']} other {c['other']}; pinocchio: not counted")


if __name__ == "__main__":
    main(sys.argv[1:])
