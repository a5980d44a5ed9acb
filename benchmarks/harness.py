"""What the native inverse-dynamics benchmarks share: Pinocchio's C++ part and how it is built.

Each benchmark supplies its own ``pin_make`` (how a Pinocchio model is built from its arm);
this module adds the rest of the Pinocchio translation unit (``pin_eval``: one rnea into a
torque array; ``pin_time``: a timed loop of rnea over a table of states), its header
``bench.hpp``, and compiles it against the `pin` wheel under site-packages/cmeel.prefix.
Imported by the bench_*.py scripts next to it (they put this directory on sys.path, so it
works however they are started).
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

__all__ = ["PIN_HEAD", "PIN_EVAL_TIME", "PIN_DECLS", "cmeel_prefix", "run", "compile_pinocchio"]

# The start of the Pinocchio translation unit (a benchmark's pin_make follows it).
PIN_HEAD = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <chrono>
#include <string>
#include "bench.hpp"

struct PinArm { pinocchio::Model model; pinocchio::Data data; };
"""

# The end of it: rnea once, and rnea timed over `states` states, `iters` calls (ns per call).
PIN_EVAL_TIME = r"""
void pin_eval(PinArm *arm, int n, const double *q, const double *qd, const double *qdd, double *tau)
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

# bench.hpp after the benchmark's pin_make declaration.
PIN_DECLS = r"""
void pin_eval(PinArm *arm, int n, const double *q, const double *qd, const double *qdd, double *tau);
double pin_time(PinArm *arm, int n, int states, const double *Q, const double *V, const double *A, long iters,
                double *sink);
"""

# Pinocchio's exported compile definitions (lib/cmake/pinocchio/pinocchioTargets.cmake).
_PIN_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]


def cmeel_prefix() -> Path:
    """site-packages/cmeel.prefix, where the `pin` and `cmeel-eigen` wheels put headers and libraries."""
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    if not (prefix / "include" / "pinocchio").is_dir():
        raise SystemExit("Pinocchio headers not found under site-packages/cmeel.prefix (pip install '.[bench]')")
    if not (prefix / "include" / "eigen3").is_dir():
        raise SystemExit("Eigen headers not found under site-packages/cmeel.prefix (pip install '.[bench]')")
    return prefix


def run(argv, **kw) -> str:
    """Run `argv`; its stdout, or exit with the end of its output if it fails."""
    done = subprocess.run(argv, capture_output=True, text=True, **kw)
    if done.returncode != 0:
        raise SystemExit(f"{argv[0]} failed:\n{done.stderr[-3000:]}{done.stdout[-2000:]}")
    return done.stdout


def compile_pinocchio(work: Path, pin_make: str, pin_make_decl: str, header_only: bool = False,
                      cxx: str = "g++") -> Path:
    """Write bench.hpp and pin_part.cpp (PIN_HEAD + `pin_make` + PIN_EVAL_TIME) into `work` and
    compile the object pin_part.o, returned. By default rnea is the wheel's own compiled one
    (explicit instantiation in libpinocchio_default: link with -lpinocchio_default);
    `header_only` compiles it from the headers at -O2 -DNDEBUG instead."""
    prefix = cmeel_prefix()
    (work / "bench.hpp").write_text("\nstruct PinArm;\n" + pin_make_decl.strip("\n") + "\n" + PIN_DECLS)
    (work / "pin_part.cpp").write_text(PIN_HEAD + pin_make + PIN_EVAL_TIME)
    incs = ["-I", str(prefix / "include"), "-I", str(prefix / "include" / "eigen3"), *_PIN_DEFINES]
    if not header_only:
        incs.append("-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION")
    print("compiling the Pinocchio part (once) ...", file=sys.stderr)
    obj = work / "pin_part.o"
    run([cxx, "-std=c++17", "-O2", "-DNDEBUG", *incs, "-I", str(work), "-c", str(work / "pin_part.cpp"),
         "-o", str(obj)])
    return obj
