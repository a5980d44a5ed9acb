"""The simulated arm: its true dynamics qdd = M(q)^-1 (tau - C(q, qd) - G(q)), integrated by RK4.

Everything comes from the derived Newton-Euler program (`newton_euler.derive_program`),
the same one that is counted and turned into controllers::

    bias  b(q, qd) = C + G = ID(q, qd, 0)          (gravity on)
    M(q)[:, j]     = ID(q, 0, e_j) with g = 0       (unit acceleration of joint j)
    qdd            = M^-1 (tau - b)                 (Cholesky: M is symmetric positive definite)

so one evaluation costs N + 1 inverse-dynamics passes plus an N x N solve.

Two interchangeable back-ends, equal to rounding (tests check both against Pinocchio's `aba`):

* ``"c"``: the program printed as one C function (SymPy's C99 printer), with the solve and a
  fixed-step RK4 loop around it, compiled once per N with the system compiler into a cache
  folder and loaded with cffi. A whole control period is one call.
* ``"python"``: the program compiled to a Python function (`evaluate.compile_program`), the
  same RK4 in plain floats. Used when no C compiler is available; much slower.

Integration is classical fixed-step RK4 with the torque held constant over the call, which is
exactly the zero-order hold of a sampled controller. Its global error is O(h^4); the
simulation picks h (default at most 0.1 ms) and `benchmarks/bench_simulate.py` measures the
error by step halving.
"""

from __future__ import annotations

import atexit
import hashlib
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from sympy.printing.c import C99CodePrinter

from ..codegen.build import BuildError, CompilerNotFound, find_compiler, run_child
from ..dynamics.evaluate import compile_program, mass_matrix
from ..dynamics.newton_euler import ArmSymbols, derive_program
from ..errors import InvalidInputError, OpcountError
from ..model.arm import PlanarArm

__all__ = [
    "BACKENDS",
    "ArmPlant",
    "make_plant",
    "plant_c_source",
    "compile_shared",
    "cache_dir",
    "keep_in_cache",
    "check_mass_matrix",
    "solve_rk4_source",
]

BACKENDS = ("auto", "c", "python")


class _CPrinter(C99CodePrinter):
    """C99 with x**2 printed as x*x (what the count assumes, and no pow())."""

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp == 2:
            b = self._print(base)
            return f"{b}*{b}" if base.is_Atom else f"({b})*({b})"
        return super()._print_Pow(expr)


def cache_dir() -> Path:
    """Where the compiled plant libraries are kept: $OPCOUNT_CACHE, else $XDG_CACHE_HOME/opcount
    (~/.cache/opcount). The folder is made private (0700); a default folder that is not ours or
    that others can write is not trusted (a library loaded from it runs in this process), and a
    fresh private temporary folder is used instead. An $OPCOUNT_CACHE that cannot be made a folder
    raises `OpcountError` (the user chose it: no silent substitute)."""
    env = os.environ.get("OPCOUNT_CACHE")
    if env:
        base = Path(env)
        try:
            if base.exists() and not base.is_dir():
                raise NotADirectoryError(0, "not a folder")
            base.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OpcountError(f"cache folder OPCOUNT_CACHE={env} is unusable: {exc.strerror or exc}") from None
        return base
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = (Path(xdg) if xdg else Path.home() / ".cache") / "opcount"
    try:
        base.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = base.stat()
        if info.st_uid == os.getuid() and not info.st_mode & 0o022:
            return base
    except OSError:
        pass
    return _private_temp()


_PRIVATE_TEMP: list[Path] = []


def _private_temp() -> Path:
    if not _PRIVATE_TEMP:
        _PRIVATE_TEMP.append(Path(tempfile.mkdtemp(prefix="opcount-cache-")))
        atexit.register(shutil.rmtree, _PRIVATE_TEMP[0], True)
    return _PRIVATE_TEMP[0]


def compile_shared(source: str, stem: str) -> Path:
    """Compile one C translation unit to a shared library, cached by the hash of its text and
    the compiler command (so each N is built once, not once per run).

    Raises `cbuild.CompilerNotFound`, `cbuild.BuildError` (also for a compiler that writes no
    library) or `OpcountError` (a cache folder that cannot be written).
    """
    cc = find_compiler()
    flags = ["-std=c99", "-O2", "-fPIC", "-shared"]
    digest = hashlib.sha256(" ".join([*cc, *flags, source]).encode()).hexdigest()[:16]
    folder = cache_dir()
    lib = folder / f"{stem}-{digest}.so"
    if lib.is_file():
        return lib
    try:
        work = Path(tempfile.mkdtemp(dir=folder, prefix=f".{stem}-"))
    except OSError as exc:  # read-only, not ours, /proc...
        raise OpcountError(f"cache folder {folder} is unusable: {exc.strerror or exc}") from None
    try:
        src = work / f"{stem}.c"
        src.write_text(source)
        out = work / lib.name
        try:
            proc = run_child([*cc, *flags, str(src), "-o", str(out), "-lm"])  # ended with us on Ctrl-C
        except OSError as exc:  # the compiler, not the folder
            raise CompilerNotFound(f"C compiler {cc[0]!r} cannot be run: {exc.strerror or exc}") from None
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["(no message)"])[0]
            raise BuildError(f"compiling the plant failed: {first}")
        if not out.is_file():  # e.g. CC="gcc -fsyntax-only": exit 0, nothing written
            raise BuildError(f"the C compiler ({' '.join(cc)}) exited 0 but produced no library")
        os.replace(out, lib)  # atomic: a concurrent build of the same text is harmless
    except OSError as exc:
        raise OpcountError(f"cache folder {folder} is unusable: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return lib


def keep_in_cache(library: Path, cdef: str, target: Path, declarations: Path) -> None:
    """Copy a fresh build (`library` and its cffi `cdef`) into the cache folder, atomically: the
    declarations last, since they mark the entry complete. Best effort: a cache that cannot be
    written only makes the next run slower."""
    try:
        for dest, write in ((target, lambda p: shutil.copyfile(library, p)),
                            (declarations, lambda p: p.write_text(cdef))):
            tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
            try:
                write(tmp)
                os.replace(tmp, dest)
            finally:
                tmp.unlink(missing_ok=True)
    except OSError:
        pass


_CDEF = """
int opc_plant_accel(const double *m, const double *l, double g,
                    const double *x, const double *tau, double *qdd);
int opc_plant_rk4(const double *m, const double *l, double g,
                  double *x, const double *tau, double h, int nsteps, double *trace);
"""


_PLANAR_FILL = """    double s[N], c[N], zero[N], unit[N], col[N], L[N][N], b[N];
    int i, j, k;
    for (i = 0; i < N; ++i) { s[i] = sin(x[i]); c[i] = cos(x[i]); zero[i] = 0.0; unit[i] = 0.0; }
    rnea(m, l, g, s, c, x + N, zero, b);
    for (j = 0; j < N; ++j) {
        unit[j] = 1.0;
        rnea(m, l, 0.0, s, c, zero, unit, col);
        unit[j] = 0.0;
        for (i = j; i < N; ++i) L[i][j] = col[i];   /* lower triangle of M */
    }
"""


@lru_cache(maxsize=32)
def plant_c_source(dof: int) -> str:
    """C source of the plant of the `dof`-R arm (inverse dynamics, Cholesky solve, RK4)."""
    program = derive_program(dof, "correct", control_law=False)
    S = ArmSymbols(dof)
    printer = _CPrinter()
    n = dof
    body = []
    for k in range(n):
        body.append(f"    const double m{k + 1} = m[{k}], l{k + 1} = l[{k}];")
        body.append(f"    const double s{k + 1} = s[{k}], c{k + 1} = c[{k}];")
        body.append(f"    const double qd{k + 1} = qd[{k}], qdd{k + 1} = qdd[{k}];")
    for qty in program.quantities:
        body.append(f"    const double {qty.name} = {printer.doprint(qty.expr)};")
    for k, out in enumerate(program.outputs):
        body.append(f"    tau[{k}] = {out.name};")
    assert {s.name for s in program.inputs} <= {
        x.name for x in (*S.q, *S.qd, *S.qdd, *S.m, *S.l, *S.s, *S.c, S.g)
    }
    rnea = "\n".join(body)
    solve = solve_rk4_source("const double *m, const double *l, double g", "m, l, g", _PLANAR_FILL)
    return f"""/* Plant of the planar {n}-R arm, generated by opcount.plant from the Newton-Euler program. */
#include <math.h>
#include <string.h>
#define N {n}

/* tau = ID(q, qd, qdd) with sines and cosines of q given. */
static void rnea(const double *m, const double *l, double g, const double *s, const double *c,
                 const double *qd, const double *qdd, double *tau)
{{
{rnea}
}}

{solve}"""


def solve_rk4_source(decl: str, args: str, fill: str) -> str:
    """The C shared by every plant: ``opc_plant_accel`` (qdd = M^-1 (tau - b) by a Cholesky
    solve) and ``opc_plant_rk4`` (fixed-step RK4, torque held, trace of the states). `decl` and
    `args` are the parameter declaration and the argument list passed along; `fill` is C that
    declares ``double L[N][N], b[N]; int i, j, k;`` and sets L's lower triangle to M(q) and b to
    the bias at x = (q, qd)."""
    return f"""/* qdd = M^-1 (tau - bias); x = (q, qd). Returns 0, or 1 if M is not positive definite. */
int opc_plant_accel({decl}, const double *x, const double *tau, double *qdd)
{{
{fill}    for (j = 0; j < N; ++j) {{                      /* Cholesky M = L L^T, in place */
        double d = L[j][j];
        for (k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
        if (!(d > 0.0)) return 1;
        d = sqrt(d);
        L[j][j] = d;
        for (i = j + 1; i < N; ++i) {{
            double v = L[i][j];
            for (k = 0; k < j; ++k) v -= L[i][k] * L[j][k];
            L[i][j] = v / d;
        }}
    }}
    for (i = 0; i < N; ++i) {{                      /* L y = tau - b */
        double v = tau[i] - b[i];
        for (k = 0; k < i; ++k) v -= L[i][k] * qdd[k];
        qdd[i] = v / L[i][i];
    }}
    for (i = N - 1; i >= 0; --i) {{                 /* L^T qdd = y */
        double v = qdd[i];
        for (k = i + 1; k < N; ++k) v -= L[k][i] * qdd[k];
        qdd[i] = v / L[i][i];
    }}
    return 0;
}}

static int deriv({decl}, const double *x, const double *tau, double *dx)
{{
    memcpy(dx, x + N, N * sizeof(double));
    return opc_plant_accel({args}, x, tau, dx + N);
}}

/* nsteps RK4 steps of size h with tau held; the state after each step goes to trace
   (nsteps rows of 2N) when it is not NULL. Returns -1, or the index of the first step
   whose state is not finite (or whose M is singular). */
int opc_plant_rk4({decl}, double *x, const double *tau, double h, int nsteps, double *trace)
{{
    double k1[2 * N], k2[2 * N], k3[2 * N], k4[2 * N], y[2 * N];
    int step, i;
    for (step = 0; step < nsteps; ++step) {{
        int bad = deriv({args}, x, tau, k1);
        for (i = 0; i < 2 * N; ++i) y[i] = x[i] + 0.5 * h * k1[i];
        bad |= deriv({args}, y, tau, k2);
        for (i = 0; i < 2 * N; ++i) y[i] = x[i] + 0.5 * h * k2[i];
        bad |= deriv({args}, y, tau, k3);
        for (i = 0; i < 2 * N; ++i) y[i] = x[i] + h * k3[i];
        bad |= deriv({args}, y, tau, k4);
        for (i = 0; i < 2 * N; ++i) {{
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            if (!isfinite(x[i])) bad = 1;
        }}
        if (trace) memcpy(trace + (size_t)step * 2 * N, x, 2 * N * sizeof(double));
        if (bad) return step;
    }}
    return -1;
}}
"""



@lru_cache(maxsize=32)
def _c_library(dof: int):
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(_CDEF)
    path = compile_shared(plant_c_source(dof), f"opcount-plant-{dof}")
    try:
        lib = ffi.dlopen(str(path))
    except OSError as exc:  # a damaged cached library, or not one for this machine
        raise BuildError(f"cannot load the compiled plant {path}: {exc}") from None
    return ffi, lib


def check_mass_matrix(arm: PlanarArm | None, q, M=None) -> None:
    """Raise `InvalidInputError` unless M(q) is finite and positive definite to double precision.

    Judged on M scaled to a unit diagonal (the plant's Cholesky solve is exact to scaling, so one
    huge mass is harmless): its smallest eigenvalue must exceed N eps times its largest (numpy's
    rank tolerance), and the diagonal must be normal. Otherwise the solve (and the PID rates'
    M^-1) would fail or return noise. `M` given (a chain's): that matrix is judged."""
    with np.errstate(all="ignore"):
        M = mass_matrix(arm, q) if M is None else np.asarray(M, dtype=float)
        if not np.isfinite(M).all():
            raise InvalidInputError("the mass matrix of this arm overflows double precision: "
                                    "masses/lengths too large")
        d = np.sqrt(np.diag(M))
        ok = bool(np.all(d * d >= np.finfo(float).tiny))
        if ok:
            eig = np.linalg.eigvalsh(M / np.outer(d, d))
            ok = eig[0] > len(eig) * np.finfo(float).eps * eig[-1]
    if not ok:
        raise InvalidInputError("the mass matrix of this arm is singular to double precision: "
                                "masses/lengths too disparate")


def _cholesky_solve(M: list[list[float]], r: list[float]) -> list[float] | None:
    """Solve M x = r for a small symmetric positive definite M (plain floats: faster than
    numpy below N of about 10). None if M is not positive definite."""
    n = len(r)
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        Lj = L[j]
        d = M[j][j] - sum(v * v for v in Lj[:j])
        if not d > 0.0:
            return None
        d = math.sqrt(d)
        Lj[j] = d
        for i in range(j + 1, n):
            Li = L[i]
            Li[j] = (M[i][j] - sum(Li[k] * Lj[k] for k in range(j))) / d
    y = [0.0] * n
    for i in range(n):
        y[i] = (r[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i]
    for i in range(n - 1, -1, -1):
        y[i] = (y[i] - sum(L[k][i] * y[k] for k in range(i + 1, n))) / L[i][i]
    return y


@dataclass(frozen=True)
class ArmPlant:
    """The true dynamics of `arm`, ready to integrate.

    Attributes
    ----------
    arm : PlanarArm
    backend : str
        ``"c"`` (compiled, cached) or ``"python"``.
    fallback : str or None
        Why ``backend="auto"`` could not use C (no compiler, an unusable cache folder...).
    """

    arm: PlanarArm
    backend: str
    _handle: Any = field(default=None, repr=False, compare=False)
    fallback: str | None = field(default=None, compare=False)  # why "auto" ended on Python

    @property
    def dof(self) -> int:
        return self.arm.dof

    def accel(self, q, qd, tau) -> np.ndarray:
        """Joint accelerations qdd = M(q)^-1 (tau - C(q, qd) - G(q)).

        Raises `OpcountError` if M is not positive definite (non-finite input).
        """
        n = self.dof
        x = np.concatenate([np.asarray(q, float).reshape(n), np.asarray(qd, float).reshape(n)])
        tau = np.asarray(tau, float).reshape(n)
        if self.backend == "c":
            ffi, lib = self._handle
            out = np.empty(n)
            bad = lib.opc_plant_accel(*self._c_params(), ffi.from_buffer("double[]", x),
                                      ffi.from_buffer("double[]", tau), ffi.from_buffer("double[]", out))
            if bad:
                raise OpcountError("mass matrix is not positive definite (state not finite?)")
            return out
        res = self._py_accel(x.tolist(), tau.tolist())
        if res is None:
            raise OpcountError("mass matrix is not positive definite (state not finite?)")
        return np.array(res)

    def _c_params(self):
        ffi, _ = self._handle
        return (ffi.new("double[]", list(self.arm.masses)), ffi.new("double[]", list(self.arm.lengths)),
                self.arm.gravity)

    def _py_accel(self, x: list[float], tau: list[float]) -> list[float] | None:
        n = self.dof
        f = self._handle
        m, ln, g = list(self.arm.masses), list(self.arm.lengths), self.arm.gravity
        q, qd = x[:n], x[n:]
        zero = [0.0] * n
        b = f(q, qd, zero, m, ln, g)
        cols = []
        for j in range(n):
            unit = [0.0] * n
            unit[j] = 1.0
            cols.append(f(q, zero, unit, m, ln, 0.0))
        M = [[cols[j][i] for j in range(n)] for i in range(n)]
        r = [t - bi for t, bi in zip(tau, b)]
        if n > 10:
            try:
                return np.linalg.solve(np.array(M), np.array(r)).tolist()
            except np.linalg.LinAlgError:
                return None
        if not all(math.isfinite(v) for v in r):
            return None
        return _cholesky_solve(M, r)

    def integrator(self, x: np.ndarray, trace: np.ndarray):
        """A function ``step(tau, h, nsteps, row) -> bad`` advancing the state `x` in place.

        `x` is a float64 numpy array (q, qd) of length 2N; `trace` a C-contiguous float64
        array of shape (rows, 2N) whose rows ``row .. row + nsteps - 1`` receive the state
        after each step. `tau` (N torques) is held over all steps. Returns -1, or the index
        of the first step whose state is not finite. Built once per run so that a call costs
        little (one C call per segment on the ``"c"`` back-end).
        """
        n = self.dof
        if x.dtype != np.float64 or x.shape != (2 * n,) or not x.flags.c_contiguous:
            raise ValueError("x must be a contiguous float64 array of length 2N")
        if trace.dtype != np.float64 or trace.ndim != 2 or trace.shape[1] != 2 * n or not trace.flags.c_contiguous:
            raise ValueError("trace must be a contiguous float64 array of shape (rows, 2N)")
        if self.backend == "c":
            ffi, lib = self._handle
            m, ln, g = self._c_params()
            tau_buf = ffi.new("double[]", n)
            x_ptr = ffi.from_buffer("double[]", x)
            base = ffi.cast("double *", ffi.from_buffer("double[]", trace))
            rk4 = lib.opc_plant_rk4
            width = 2 * n
            rows = trace.shape[0]
            keep = (m, ln, x, trace)  # the buffers must outlive the closure

            def step(tau, h, nsteps, row, _keep=keep):
                if row + nsteps > rows:
                    raise IndexError("trace is full")
                tau_buf[0:n] = tau
                return rk4(m, ln, g, x_ptr, tau_buf, h, nsteps, base + row * width)

            return step

        accel = self._py_accel
        rng = range(2 * n)

        def deriv(y, tau):
            a = accel(y, tau)
            return None if a is None else y[n:] + a

        def step(tau, h, nsteps, row):
            tau = list(tau)
            y0 = x.tolist()
            for s in range(nsteps):
                k1 = deriv(y0, tau)
                k2 = k1 and deriv([y0[i] + 0.5 * h * k1[i] for i in rng], tau)
                k3 = k2 and deriv([y0[i] + 0.5 * h * k2[i] for i in rng], tau)
                k4 = k3 and deriv([y0[i] + h * k3[i] for i in rng], tau)
                if k4 is None:
                    y0 = [math.nan] * (2 * n)
                else:
                    y0 = [y0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in rng]
                trace[row + s] = y0
                if not all(math.isfinite(v) for v in y0):
                    x[:] = y0
                    return s
            x[:] = y0
            return -1

        return step


def make_plant(arm: PlanarArm, backend: str = "auto") -> ArmPlant:
    """The plant of `arm` on `backend` (``"auto"``: C if a compiler works, else Python).

    Raises `OpcountError` (`cbuild.CompilerNotFound`, `cbuild.BuildError`, an unusable cache
    folder) for ``backend="c"`` when C cannot be used.
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InvalidInputError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if not isinstance(arm, PlanarArm):
        raise InvalidInputError(f"arm must be a PlanarArm, got {arm!r}")
    reason = None
    if backend in ("auto", "c"):
        try:
            return ArmPlant(arm, "c", _c_library(arm.dof))
        except OpcountError as exc:
            if backend == "c":
                raise
            reason = str(exc)
    return ArmPlant(arm, "python", compile_program(derive_program(arm.dof, "correct")), reason)
