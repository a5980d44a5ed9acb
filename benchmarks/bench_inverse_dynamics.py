"""Time the generated `opc_inverse_dynamics` against Pinocchio's `rnea` per call (run by hand).

    python benchmarks/bench_inverse_dynamics.py [N ...]        (default N = 3 6 12 24 48)
    python benchmarks/bench_inverse_dynamics.py --python [N ...]

C++ (default): both run natively in one process. Pinocchio's headers and library
come from the `pin` wheel, Eigen's headers from `cmeel-eigen` (pip install
'.[bench]'), all under site-packages/cmeel.prefix. By default the loop calls the
wheel's own compiled rnea (libpinocchio_default, explicit template instantiation);
--header-only compiles rnea from the headers at -O2 -DNDEBUG instead. The
generated C is compiled as `opcount generate` ships it (-std=c99 -O2) in its own
translation unit, so each of its calls is a real call. Next to it, the same C
with its trig unit built scalar (-DOPC_TRIG_SCALAR: libm per sine and cosine) and
with the sines and cosines precomputed (the batch call replaced by a copy from a
table: the arithmetic alone), and the batch opc_sincos_n of the N angles alone
(vector and scalar builds). All walk the same 1024 random states; each repetition
(--reps, default 11) times every column in turn with a loop of ~40 ms, and the
report gives medians with the range over repetitions and per-repetition ratios.
Before timing, all are checked to agree with Pinocchio to 1e-9 relative.

--python: the same from Python (cffi call of the compiled library vs `pin.rnea`);
there, both figures include Python's call overhead (about a microsecond), which is
measured separately and printed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from opcount import PlanarArm
from opcount.codegen.build import find_compiler, load_generated
from opcount.codegen.perjoint import generate, write_generated

sys.path.insert(0, str(Path(__file__).resolve().parent))  # harness.py, however this script is started
from harness import cmeel_prefix, compile_pinocchio, run  # noqa: E402

DOFS = (3, 6, 12, 24, 48)

# pin_make of the Pinocchio part (harness.PIN_HEAD before it, harness.PIN_EVAL_TIME after).
PIN_MAKE = r"""
PinArm *pin_make(int n, const double *m, const double *l, double g)
{
    pinocchio::Model model;
    pinocchio::JointIndex parent = 0;
    pinocchio::SE3 placement = pinocchio::SE3::Identity();
    for (int k = 0; k < n; ++k) {
        pinocchio::JointIndex j = model.addJoint(parent, pinocchio::JointModelRZ(), placement,
                                                 "joint" + std::to_string(k + 1));
        model.appendBodyToJoint(j, pinocchio::Inertia(m[k], Eigen::Vector3d(l[k], 0, 0), Eigen::Matrix3d::Zero()),
                                pinocchio::SE3::Identity());
        parent = j;
        placement = pinocchio::SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(l[k], 0, 0));
    }
    model.gravity.linear(Eigen::Vector3d(0, -g, 0));
    PinArm *arm = new PinArm{model, pinocchio::Data(model)};
    return arm;
}

"""

PIN_MAKE_DECL = "PinArm *pin_make(int n, const double *m, const double *l, double g);"

MAIN = r"""
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>
#include "bench.hpp"
#include "opcount_arm.h"
#include "opcount_trig.h"

typedef void (*id_fn)(const opc_arm_params *, const double *, const double *, const double *, double *);

extern "C" {
/* central.c compiled twice more: against the scalar trig unit, and against the stand-ins below */
void opc_id_scalar(const opc_arm_params *, const double *, const double *, const double *, double *);
void opc_id_pretrig(const opc_arm_params *, const double *, const double *, const double *, double *);
void scalar_sincos_n(int n, const double *x, double *s, double *c);

/* Precomputed trig: the sines and cosines of every state, copied out by the batch's stand-in. */
static const double *pre_q;
static std::vector<double> pre_s, pre_c;
void pre_sincos_n(int n, const double *x, double *s, double *c)
{
    std::memcpy(s, &pre_s[x - pre_q], n * sizeof *s);
    std::memcpy(c, &pre_c[x - pre_q], n * sizeof *c);
}
void pre_sin_n(int n, const double *x, double *s) { std::memcpy(s, &pre_s[x - pre_q], n * sizeof *s); }
void pre_cos_n(int n, const double *x, double *c) { std::memcpy(c, &pre_c[x - pre_q], n * sizeof *c); }
}

static double id_time(id_fn f, const opc_arm_params *p, int n, int states, const double *Q, const double *V,
                      const double *A, long iters, double *sink)
{
    std::vector<double> tau(n);
    double acc = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (long it = 0; it < iters; ++it) {
        int s = (int)(it % states);
        f(p, Q + s * n, V + s * n, A + s * n, tau.data());
        acc += tau[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    *sink += acc;
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / iters;
}

typedef void (*trig_fn)(int, const double *, double *, double *);

static double trig_time(trig_fn f, int n, int states, const double *Q, long iters, double *sink)
{
    std::vector<double> s(n), c(n);
    double acc = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (long it = 0; it < iters; ++it) {
        f(n, Q + (it % states) * n, s.data(), c.data());
        acc += s[0] + c[n - 1];
    }
    auto t1 = std::chrono::steady_clock::now();
    *sink += acc;
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / iters;
}

static long calibrate(double (*once)(long, void *), void *ctx)
{
    long iters = 1000;
    while (once(iters, ctx) * iters < TARGET_NS && iters < (1L << 30)) iters *= 2;
    return iters;
}

struct Ctx { id_fn f; trig_fn g; PinArm *arm; const opc_arm_params *p; int n, states; const double *Q, *V, *A;
             double *sink; };
static double run_id(long iters, void *c_) { Ctx *c = (Ctx *)c_;
    return id_time(c->f, c->p, c->n, c->states, c->Q, c->V, c->A, iters, c->sink); }
static double run_trig(long iters, void *c_) { Ctx *c = (Ctx *)c_;
    return trig_time(c->g, c->n, c->states, c->Q, iters, c->sink); }
static double run_pin(long iters, void *c_) { Ctx *c = (Ctx *)c_;
    return pin_time(c->arm, c->n, c->states, c->Q, c->V, c->A, iters, c->sink); }

int main()
{
    const int n = OPC_DOF, states = 1024, reps = REPS;
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> mass(0.5, 10.0), len(0.2, 2.0), ang(-3.14, 3.14), vel(-3, 3), acc(-5, 5);
    opc_arm_params p;
    for (int k = 0; k < n; ++k) { p.m[k] = mass(rng); p.l[k] = len(rng); }
    p.g = 9.81;
    std::vector<double> Q(states * n), V(states * n), A(states * n);
    for (int i = 0; i < states * n; ++i) { Q[i] = ang(rng); V[i] = vel(rng); A[i] = acc(rng); }
    pre_q = Q.data();
    pre_s.resize(states * n);
    pre_c.resize(states * n);
    for (int i = 0; i < states * n; ++i) { pre_s[i] = std::sin(Q[i]); pre_c[i] = std::cos(Q[i]); }
    PinArm *arm = pin_make(n, p.m, p.l, p.g);
    double worst = 0;
    for (int s = 0; s < 64; ++s) {
        std::vector<double> a(n), b(n), c(n), d(n);
        opc_inverse_dynamics(&p, &Q[s * n], &V[s * n], &A[s * n], a.data());
        opc_id_scalar(&p, &Q[s * n], &V[s * n], &A[s * n], c.data());
        opc_id_pretrig(&p, &Q[s * n], &V[s * n], &A[s * n], d.data());
        pin_eval(arm, n, &Q[s * n], &V[s * n], &A[s * n], b.data());
        double scale = 1;
        for (int k = 0; k < n; ++k) scale = std::fmax(scale, std::fabs(b[k]));
        for (int k = 0; k < n; ++k) {
            worst = std::fmax(worst, std::fabs(a[k] - b[k]) / scale);
            worst = std::fmax(worst, std::fabs(c[k] - b[k]) / scale);
            worst = std::fmax(worst, std::fabs(d[k] - b[k]) / scale);
        }
    }
    if (worst > 1e-9) { std::printf("MISMATCH %g\n", worst); return 1; }
    double sink = 0;
    /* columns: shipped, scalar trig, precomputed trig, batch alone (vector build), batch alone (scalar), pinocchio */
    Ctx ctx[6] = {
        {opc_inverse_dynamics, 0, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
        {opc_id_scalar, 0, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
        {opc_id_pretrig, 0, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
        {0, opc_sincos_n, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
        {0, scalar_sincos_n, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
        {0, 0, arm, &p, n, states, Q.data(), V.data(), A.data(), &sink},
    };
    double (*run[6])(long, void *) = {run_id, run_id, run_id, run_trig, run_trig, run_pin};
    long iters[6];
    for (int j = 0; j < 6; ++j) iters[j] = calibrate(run[j], &ctx[j]);
    /* each repetition times every column in turn (A B C ... A B C ...): drift hits them alike */
    std::printf("%d %g %d", n, worst, opc_trig_vectorised());
    std::vector<std::vector<double>> t(6, std::vector<double>(reps));
    for (int r = 0; r < reps; ++r)
        for (int j = 0; j < 6; ++j) t[j][r] = run[j](iters[j], &ctx[j]);
    for (int j = 0; j < 6; ++j)
        for (int r = 0; r < reps; ++r) std::printf(" %.3f", t[j][r]);
    std::printf(" %g\n", sink == 12345.678 ? 1.0 : 0.0);
    return 0;
}
"""

COLUMNS = ("shipped", "scalar_trig", "precomputed_trig", "trig_vector", "trig_scalar", "pinocchio")
RENAME_SCALAR = ["-Dopc_sincos_n=scalar_sincos_n", "-Dopc_sin_n=scalar_sin_n", "-Dopc_cos_n=scalar_cos_n",
                 "-Dopc_trig_vectorised=scalar_trig_vectorised"]
RENAME_PRE = ["-Dopc_sincos_n=pre_sincos_n", "-Dopc_sin_n=pre_sin_n", "-Dopc_cos_n=pre_cos_n"]


def bench_cpp(dofs: list[int], header_only: bool = False, reps: int = 11, target_ms: float = 40.0) -> list[dict]:
    prefix = cmeel_prefix()
    cxx = "g++"
    cc = find_compiler()
    work = Path(tempfile.mkdtemp(prefix="opcount-bench-"))
    compile_pinocchio(work, PIN_MAKE, PIN_MAKE_DECL, header_only, cxx)
    rows = []
    for n in dofs:
        src = write_generated(generate(n), work / f"gen{n}")
        objs = []

        def compile_c(source: str, stem: str, *flags: str, n=n, src=src, objs=objs) -> None:
            obj = work / f"gen{n}_{stem}.o"
            run([*cc, "-std=c99", "-O2", *flags, "-c", str(src / source), "-o", str(obj)])
            objs.append(str(obj))

        for c in sorted(src.glob("*.c")):  # as shipped
            compile_c(c.name, c.stem)
        # The same arithmetic on libm's scalar sin/cos (the unit built with OPC_TRIG_SCALAR) and on
        # precomputed sines and cosines (the batch replaced by a copy from a table).
        compile_c("opcount_trig.c", "trig_scalar", "-DOPC_TRIG_SCALAR", *RENAME_SCALAR)
        compile_c("central.c", "central_scalar", *RENAME_SCALAR, "-Dopc_inverse_dynamics=opc_id_scalar",
                  "-Dopc_central_control=opc_cc_scalar")
        compile_c("central.c", "central_pre", *RENAME_PRE, "-Dopc_inverse_dynamics=opc_id_pretrig",
                  "-Dopc_central_control=opc_cc_pretrig")
        (work / f"main{n}.cpp").write_text(MAIN)
        exe = work / f"bench{n}"
        run([cxx, "-std=c++17", "-O2", f"-DREPS={reps}", f"-DTARGET_NS={target_ms * 1e6:.0f}.0", "-I", str(work),
             "-I", str(src), str(work / f"main{n}.cpp"), str(work / "pin_part.o"), *objs, "-o", str(exe),
             "-L", str(prefix / "lib"), f"-Wl,-rpath,{prefix / 'lib'}",
             *([] if header_only else ["-lpinocchio_default"]), "-lm"])
        fields = run([str(exe)]).split()
        values = np.array([float(v) for v in fields[3:3 + 6 * reps]]).reshape(6, reps)
        rows.append({"dof": n, "worst": float(fields[1]), "vectorised": fields[2] == "1",
                     **{name: values[j] for j, name in enumerate(COLUMNS)}})
        print(f"N={n}: done (max rel. difference {fields[1]})", file=sys.stderr)
    return rows


def _spread(x: np.ndarray) -> str:
    return f"{np.median(x):.2f} [{x.min():.2f}-{x.max():.2f}]"


def report_cpp(rows: list[dict]) -> None:
    """Per N: median ns of each column [min-max over the repetitions], and the ratios taken
    repetition by repetition (each repetition timed every column in turn)."""
    print(f"{'N':>3} {'shipped':>9} {'scalar trig':>11} {'precomp. trig':>13} {'batch vec':>9} {'batch scal':>10}"
          f" {'rnea':>8} | {'rnea/shipped':>20} {'shipped/precomp':>20} {'trig share':>10}")
    for r in rows:
        med = {k: float(np.median(r[k])) for k in COLUMNS}
        share = 1 - med["precomputed_trig"] / med["shipped"]
        print(f"{r['dof']:>3} {med['shipped']:9.1f} {med['scalar_trig']:11.1f} {med['precomputed_trig']:13.1f}"
              f" {med['trig_vector']:9.1f} {med['trig_scalar']:10.1f} {med['pinocchio']:8.1f} |"
              f" {_spread(r['pinocchio'] / r['shipped']):>20} {_spread(r['shipped'] / r['precomputed_trig']):>20}"
              f" {share:10.0%}")
    print("ns per call, median over repetitions; ratios: median [min-max] of the per-repetition ratios. "
          "scalar trig: the same C with opcount_trig.c built -DOPC_TRIG_SCALAR (the old per-call libm sin/cos);"
          " precomp. trig: the batch replaced by a copy of precomputed values (the arithmetic alone);"
          " batch vec/scal: opc_sincos_n of the N angles alone; trig share: 1 - precomp./shipped.")


def bench_python(dofs: list[int]) -> tuple[list[tuple[int, float, float]], float]:
    import pinocchio as pin

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from oracles import pinocchio_arm

    def per_call(f, reps=7, number=20000) -> float:
        best = float("inf")
        for _ in range(reps):
            t0 = time.perf_counter()
            for _ in range(number):
                f()
            best = min(best, (time.perf_counter() - t0) / number)
        return best * 1e9

    rows = []
    rng = np.random.default_rng(1)
    for n in dofs:
        arm = PlanarArm(rng.uniform(0.5, 10, n), rng.uniform(0.2, 2, n), 9.81)
        lib = load_generated(generate(n))
        model, data = pinocchio_arm(arm.masses, arm.lengths, arm.gravity)
        q, qd, qdd = rng.uniform(-3, 3, (3, n))
        # Raw cffi call with preallocated buffers: the least Python can add.
        ffi, c = lib.ffi, lib.lib
        p = lib._params(arm)
        bq, bqd, bqdd = (ffi.from_buffer("double[]", np.ascontiguousarray(x)) for x in (q, qd, qdd))
        tau = ffi.new("double[]", n)
        rows.append((n, per_call(partial(c.opc_inverse_dynamics, p, bq, bqd, bqdd, tau)),
                     per_call(partial(pin.rnea, model, data, q, qd, qdd))))
    overhead = per_call(partial(abs, 0))
    return rows, overhead


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dofs", nargs="*", type=int, default=list(DOFS))
    parser.add_argument("--python", action="store_true", help="time from Python instead of C++")
    parser.add_argument("--header-only", action="store_true",
                        help="compile Pinocchio's rnea from its headers instead of calling libpinocchio_default")
    parser.add_argument("--reps", type=int, default=11, help="repetitions of every column (C++ only)")
    args = parser.parse_args(argv)
    if args.python:
        rows, overhead = bench_python(args.dofs)
        print(f"from Python (a call of abs(0) costs {overhead:.0f} ns and is included in both columns)")
        print(f"{'N':>4} {'opc_inverse_dynamics ns':>24} {'pinocchio rnea ns':>18} {'rnea / opc':>11}")
        for n, opc, pin_ns in rows:
            print(f"{n:>4} {opc:24.1f} {pin_ns:18.1f} {pin_ns / opc:11.2f}")
    else:
        rows = bench_cpp(args.dofs, args.header_only, args.reps)
        what = "rnea compiled here from headers, -O2 -DNDEBUG" if args.header_only else "rnea of libpinocchio_default"
        vec = "vector (libmvec)" if all(r["vectorised"] for r in rows) else "scalar"
        print(f"native C/C++, generated C at -O2 (trig batches: {vec}), {what}; {args.reps} repetitions")
        report_cpp(rows)


if __name__ == "__main__":
    main(sys.argv[1:])
