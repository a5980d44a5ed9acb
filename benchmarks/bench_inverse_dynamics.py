"""Time the generated `opc_inverse_dynamics` against Pinocchio's `rnea` per call (run by hand).

    python benchmarks/bench_inverse_dynamics.py [N ...]        (default N = 3 6 12 24 48)
    python benchmarks/bench_inverse_dynamics.py --python [N ...]

C++ (default): both run natively in one process. Pinocchio's headers and library
come from the `pin` wheel, Eigen's headers from `cmeel-eigen` (pip install
'.[bench]'), all under site-packages/cmeel.prefix. By default the loop calls the
wheel's own compiled rnea (libpinocchio_default, explicit template instantiation);
--header-only compiles rnea from the headers at -O2 -DNDEBUG instead. The
generated C is compiled as `opcount generate` ships it (-std=c99 -O2) in its own
translation unit, so each of its calls is a real call. Both walk the same 1024
random states; each figure is the best of 7 repetitions of a loop of ~0.2 s.
Before timing, the two are checked to agree to 1e-9 relative.

--python: the same from Python (cffi call of the compiled library vs `pin.rnea`);
there, both figures include Python's call overhead (about a microsecond), which is
measured separately and printed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import sysconfig
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from opcount import PlanarArm
from opcount.codegen.build import find_compiler, load_generated
from opcount.codegen.perjoint import generate, write_generated

DOFS = (3, 6, 12, 24, 48)

PIN_PART = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <chrono>
#include <string>
#include "bench.hpp"

struct PinArm { pinocchio::Model model; pinocchio::Data data; };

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

void pin_rnea(PinArm *arm, int n, const double *q, const double *qd, const double *qdd, double *tau)
{
    Eigen::Map<const Eigen::VectorXd> Q(q, n), V(qd, n), A(qdd, n);
    pinocchio::rnea(arm->model, arm->data, Q, V, A);
    for (int k = 0; k < n; ++k) tau[k] = arm->data.tau[k];
}

double pin_time(PinArm *arm, int n, int states, const double *Q, const double *V, const double *A, long iters,
                double *sink)
{
    std::vector<Eigen::VectorXd> q(states), v(states), a(states);
    for (int s = 0; s < states; ++s) {
        q[s] = Eigen::Map<const Eigen::VectorXd>(Q + s * n, n);
        v[s] = Eigen::Map<const Eigen::VectorXd>(V + s * n, n);
        a[s] = Eigen::Map<const Eigen::VectorXd>(A + s * n, n);
    }
    double acc = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (long it = 0; it < iters; ++it) {
        int s = (int)(it % states);
        pinocchio::rnea(arm->model, arm->data, q[s], v[s], a[s]);
        acc += arm->data.tau[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    *sink += acc;
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / iters;
}
"""

BENCH_HPP = r"""
struct PinArm;
PinArm *pin_make(int n, const double *m, const double *l, double g);
void pin_rnea(PinArm *arm, int n, const double *q, const double *qd, const double *qdd, double *tau);
double pin_time(PinArm *arm, int n, int states, const double *Q, const double *V, const double *A, long iters,
                double *sink);
"""

MAIN = r"""
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>
#include "bench.hpp"
#include "opcount_arm.h"

static double opc_time(const opc_arm_params *p, int n, int states, const double *Q, const double *V,
                       const double *A, long iters, double *sink)
{
    std::vector<double> tau(n);
    double acc = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (long it = 0; it < iters; ++it) {
        int s = (int)(it % states);
        opc_inverse_dynamics(p, Q + s * n, V + s * n, A + s * n, tau.data());
        acc += tau[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    *sink += acc;
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / iters;
}

int main()
{
    const int n = OPC_DOF, states = 1024, reps = 7;
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> mass(0.5, 10.0), len(0.2, 2.0), ang(-3.14, 3.14), vel(-3, 3), acc(-5, 5);
    opc_arm_params p;
    for (int k = 0; k < n; ++k) { p.m[k] = mass(rng); p.l[k] = len(rng); }
    p.g = 9.81;
    std::vector<double> Q(states * n), V(states * n), A(states * n);
    for (int i = 0; i < states * n; ++i) { Q[i] = ang(rng); V[i] = vel(rng); A[i] = acc(rng); }
    PinArm *arm = pin_make(n, p.m, p.l, p.g);
    double worst = 0;
    for (int s = 0; s < 64; ++s) {
        std::vector<double> a(n), b(n);
        opc_inverse_dynamics(&p, &Q[s * n], &V[s * n], &A[s * n], a.data());
        pin_rnea(arm, n, &Q[s * n], &V[s * n], &A[s * n], b.data());
        double scale = 1;
        for (int k = 0; k < n; ++k) scale = std::fmax(scale, std::fabs(b[k]));
        for (int k = 0; k < n; ++k) worst = std::fmax(worst, std::fabs(a[k] - b[k]) / scale);
    }
    if (worst > 1e-9) { std::printf("MISMATCH %g\n", worst); return 1; }
    double sink = 0;
    long iters = 1000;
    while (opc_time(&p, n, states, Q.data(), V.data(), A.data(), iters, &sink) * iters < 2e8 && iters < (1L << 30))
        iters *= 2;
    long piters = 1000;
    while (pin_time(arm, n, states, Q.data(), V.data(), A.data(), piters, &sink) * piters < 2e8 && piters < (1L << 30))
        piters *= 2;
    double best_opc = 1e300, best_pin = 1e300;
    for (int r = 0; r < reps; ++r) {
        best_opc = std::fmin(best_opc, opc_time(&p, n, states, Q.data(), V.data(), A.data(), iters, &sink));
        best_pin = std::fmin(best_pin, pin_time(arm, n, states, Q.data(), V.data(), A.data(), piters, &sink));
    }
    std::printf("%d %.3f %.3f %g %g\n", n, best_opc, best_pin, worst, sink == 12345.678 ? 1.0 : 0.0);
    return 0;
}
"""


def cmeel_prefix() -> Path:
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    if not (prefix / "include" / "pinocchio").is_dir():
        raise SystemExit("Pinocchio headers not found under site-packages/cmeel.prefix (pip install pin)")
    if not (prefix / "include" / "eigen3").is_dir():
        raise SystemExit("Eigen headers not found under site-packages/cmeel.prefix (pip install cmeel-eigen)")
    return prefix


def run(argv: list[str], **kw) -> str:
    done = subprocess.run(argv, capture_output=True, text=True, **kw)
    if done.returncode != 0:
        raise SystemExit(f"{argv[0]} failed:\n{done.stderr[-3000:]}{done.stdout[-2000:]}")
    return done.stdout


def bench_cpp(dofs: list[int], header_only: bool = False) -> list[tuple[int, float, float]]:
    prefix = cmeel_prefix()
    cxx = "g++"
    cc = find_compiler()
    work = Path(tempfile.mkdtemp(prefix="opcount-bench-"))
    (work / "bench.hpp").write_text(BENCH_HPP)
    (work / "pin_part.cpp").write_text(PIN_PART)
    incs = ["-I", str(prefix / "include"), "-I", str(prefix / "include" / "eigen3"),
            # Pinocchio's exported compile definitions (lib/cmake/pinocchio/pinocchioTargets.cmake).
            "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
    if not header_only:
        # Call the wheel's own compiled rnea (explicit instantiation in libpinocchio_default).
        incs.append("-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION")
    print("compiling the Pinocchio part (once) ...", file=sys.stderr)
    run([cxx, "-std=c++17", "-O2", "-DNDEBUG", *incs, "-I", str(work), "-c", str(work / "pin_part.cpp"),
         "-o", str(work / "pin_part.o")])
    rows = []
    for n in dofs:
        src = write_generated(generate(n), work / f"gen{n}")
        objs = []
        for c in sorted(src.glob("*.c")):
            obj = work / f"gen{n}_{c.stem}.o"
            run([*cc, "-std=c99", "-O2", "-c", str(c), "-o", str(obj)])
            objs.append(str(obj))
        (work / f"main{n}.cpp").write_text(MAIN)
        exe = work / f"bench{n}"
        run([cxx, "-std=c++17", "-O2", "-I", str(work), "-I", str(src), str(work / f"main{n}.cpp"),
             str(work / "pin_part.o"), *objs, "-o", str(exe), "-L", str(prefix / "lib"),
             f"-Wl,-rpath,{prefix / 'lib'}", *([] if header_only else ["-lpinocchio_default"]), "-lm"])
        fields = run([str(exe)]).split()
        rows.append((n, float(fields[1]), float(fields[2])))
        print(f"N={n}: done (max rel. difference {fields[3]})", file=sys.stderr)
    return rows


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
    args = parser.parse_args(argv)
    if args.python:
        rows, overhead = bench_python(args.dofs)
        print(f"from Python (a call of abs(0) costs {overhead:.0f} ns and is included in both columns)")
    else:
        rows = bench_cpp(args.dofs, args.header_only)
        what = "rnea compiled here from headers, -O2 -DNDEBUG" if args.header_only else "rnea of libpinocchio_default"
        print(f"native C/C++, generated C at -O2, {what}; best of 7")
    print(f"{'N':>4} {'opc_inverse_dynamics ns':>24} {'pinocchio rnea ns':>18} {'rnea / opc':>11}")
    for n, opc, pin_ns in rows:
        print(f"{n:>4} {opc:24.1f} {pin_ns:18.1f} {pin_ns / opc:11.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
