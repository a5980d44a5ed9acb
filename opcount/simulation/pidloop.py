"""The PID closed loop in C: `simulate`'s event loop, the PID law and the plant's RK4 in one call.

The independent-joint PID samples at its own period (21 us on the paper's weights at 1 us per
cost unit: 476,191 samples in the default 10 s run). Stepped from Python, each sample costs a
Python iteration, a PID call and a plant call; here a chunk of 2048 samples is one C call.

The C function is the Python loop of `simulate._run` written out statement for statement, on
the plant's own RK4 (`plant.plant_c_source`, the same text, compiled into the same library), so
the runs are equal to the Python path to rounding (a test compares them; with the same compiler
flags they agree bit for bit):

* at each sample t_k = k T_s: the error check, then tau_i = kp_i e_i + kv_i ed_i + ki_i I_i with
  I_i += T_s e_i first, then the non-finite torque check;
* the torque is queued to arrive at t_k + T_d (a ring buffer: several may be in flight), the
  torque of the first sample is held until then;
* between events RK4 steps of at most `h_max`, every state kept, with its time and torque.

The desired motion is sampled by numpy in the same chunks as the Python loop, so both see the
same floats. The library is compiled once per N into the plant's cache (`plant.compile_shared`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..codegen.build import BuildError
from ..errors import OpcountError
from .plant import compile_shared, plant_c_source

__all__ = ["CHUNK", "pid_loop_source", "pid_loop_text", "pid_loop_cdef", "load_pid_loop", "run_pid_loop"]

#: Samples per C call; also the chunk in which the desired motion is sampled (as in `simulate._run`).
CHUNK = 2048

_CDEF = """
typedef struct {
    double t, when;
    long row, k, head, count;
    int started;
    double u[%(n)s], first[%(n)s], mem[%(n)s];
} opc_pid_state;

int opc_pid_run(%(decl)s,
                const double *kp, const double *kv, const double *ki,
                double ts, double td, double duration, double eps, double h_max, double limit,
                long samples, long k0, long k1, const double *q_des, const double *qd_des,
                double *x, double *trace, double *times, double *taus, long rows,
                double *pend_t, double *pend_u, long cap, opc_pid_state *st);
"""

_LOOP = r"""
/* --- the PID closed loop (opcount.simulation.pidloop) ------------------------------------- */
typedef struct {
    double t, when;
    long row, k, head, count;
    int started;
    double u[N], first[N], mem[N];
} opc_pid_state;

/* Samples k0 .. k1-1 of the loop (q_des, qd_des: (k1-k0) x N). Returns 0 (go on), 1 (error
   above limit at st->when), 2 (non-finite torque at st->when), 3 (state not finite at st->when),
   4 (a buffer too small: a bug). st->k counts the samples taken, the failing one included. */
int opc_pid_run(%(decl)s,
                const double *kp, const double *kv, const double *ki,
                double ts, double td, double duration, double eps, double h_max, double limit,
                long samples, long k0, long k1, const double *q_des, const double *qd_des,
                double *x, double *trace, double *times, double *taus, long rows,
                double *pend_t, double *pend_u, long cap, opc_pid_state *st)
{
    long k, s, steps;
    int i;
    for (k = k0; k < k1; ++k) {
        const double *qdes = q_des + (k - k0) * N, *qddes = qd_des + (k - k0) * N;
        double tk = (double)k * ts, worst, sum, t_end, tau[N];
        st->k = k + 1;
        worst = fabs(qdes[0] - x[0]);
        for (i = 1; i < N; ++i) { double d = fabs(qdes[i] - x[i]); if (d > worst) worst = d; }
        if (worst > limit) { st->when = tk; return 1; }
        sum = 0.0;
        for (i = 0; i < N; ++i) {
            double e = qdes[i] - x[i];
            double acc = st->mem[i] + ts * e;
            st->mem[i] = acc;
            tau[i] = kp[i] * e + kv[i] * (qddes[i] - x[N + i]) + ki[i] * acc;
            sum += tau[i];
        }
        if (!isfinite(sum)) { st->when = tk; return 2; }
        if (!st->started) {
            memcpy(st->u, tau, sizeof tau);
            memcpy(st->first, tau, sizeof tau);
            st->started = 1;
        }
        if (st->count == cap) return 4;
        {
            long slot = (st->head + st->count) %% cap;
            pend_t[slot] = tk + td;
            memcpy(pend_u + slot * N, tau, sizeof tau);
            st->count += 1;
        }
        t_end = k + 1 < samples ? (double)(k + 1) * ts : duration;
        while (st->t < t_end - eps) {
            double t = st->t, nxt, h;
            int bad;
            if (st->count && pend_t[st->head] <= t + eps) {
                memcpy(st->u, pend_u + st->head * N, sizeof tau);
                st->head = (st->head + 1) %% cap;
                st->count -= 1;
                continue;
            }
            nxt = st->count && pend_t[st->head] < t_end - eps ? pend_t[st->head] : t_end;
            steps = (long)ceil((nxt - t) / h_max - 1e-9);
            if (steps == 0) steps = 1;
            h = (nxt - t) / (double)steps;
            if (st->row + steps > rows) return 4;
            bad = opc_plant_rk4(%(args)s, x, st->u, h, (int)steps, trace + st->row * 2 * N);
            if (bad >= 0) steps = bad + 1;
            for (s = 0; s < steps; ++s) {
                times[st->row + s] = t + h * (double)(s + 1);
                memcpy(taus + (st->row + s) * N, st->u, sizeof tau);
            }
            st->row += steps;
            if (bad >= 0) { st->when = t + h * (double)steps; return 3; }
            st->t = nxt;
        }
        st->t = t_end;
    }
    return 0;
}
"""


_PLANAR = {"decl": "const double *m, const double *l, double g", "args": "m, l, g"}


def pid_loop_text(decl: str, args: str) -> str:
    """`opc_pid_run` for a plant whose ``opc_plant_rk4`` takes the parameters `decl` (passed on
    as `args`); appended to that plant's C (the planar arm's, or a chain's plant.c)."""
    return _LOOP % {"decl": decl, "args": args}


def pid_loop_cdef(decl: str, n) -> str:
    """The cffi declarations of `pid_loop_text` (`n`: the joint count, or ``OPC_DOF`` resolved)."""
    return _CDEF % {"decl": decl, "n": n}


def pid_loop_source(dof: int) -> str:
    """C source of the PID loop of the `dof`-R arm: the plant's source plus `opc_pid_run`."""
    return plant_c_source(dof) + pid_loop_text(**_PLANAR)


@lru_cache(maxsize=32)
def load_pid_loop(dof: int):
    """(ffi, lib) of the compiled loop for `dof` joints, built once per process (and cached on
    disk). Raises `OpcountError` (`CompilerNotFound`, `BuildError`, an unusable cache folder)."""
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(pid_loop_cdef(_PLANAR["decl"], dof))
    path = compile_shared(pid_loop_source(dof), f"opcount-pidloop-{dof}")
    try:
        lib = ffi.dlopen(str(path))
    except OSError as exc:
        raise BuildError(f"cannot load the compiled PID loop {path}: {exc}") from None
    return ffi, lib


_FAILURES = {
    1: "error above {limit:g} rad at t = {when:.4g} s",
    2: "non-finite torque at t = {when:.4g} s",
    3: "state not finite at t = {when:.4g} s",
}


def run_pid_loop(controller, arm, trajectory, x0: np.ndarray, duration: float, ts: float, td: float,
                 h_max: float, limit: float, samples: int, capacity: int, progress=None, loop=None) -> tuple:
    """The loop of `simulate._run` for a `PIDController`, in C: returns (times, x, tau, diverged,
    samples), exactly what `_run` returns. `progress(iterable, total)` wraps the chunks.
    `loop`: ``(ffi, lib, parameters)`` of another plant's compiled loop (a chain's,
    `chain.ChainPlant.pid_loop`), its ``opc_pid_run`` taking `parameters` first; default: the
    planar `arm`'s."""
    n = len(controller.kp)
    if loop is None:
        ffi, lib = load_pid_loop(n)
        plant_args = (np.array(arm.masses, dtype=float), np.array(arm.lengths, dtype=float), float(arm.gravity))
        plant_args = (ffi.from_buffer("double[]", plant_args[0]), ffi.from_buffer("double[]", plant_args[1]),
                      plant_args[2], plant_args)
    else:
        ffi, lib, params = loop
        plant_args = (*params, None)
    eps = 1e-9 * min(ts, duration)
    xs = np.empty((capacity, 2 * n))
    times = np.empty(capacity)
    taus = np.empty((capacity, n))
    x = np.array(x0, dtype=float)
    xs[0] = x
    # Torques in flight: those sampled in (t - T_d, t], at most T_d / T_s + 1 of them (+ rounding).
    cap = int(min(samples, math.ceil(td / ts) + 3)) if ts > 0 else samples
    pend_t = np.empty(cap)
    pend_u = np.empty((cap, n))
    st = ffi.new("opc_pid_state *")
    st.row = 1
    buf = ffi.from_buffer
    gains = [np.array(v, dtype=float) for v in (controller.kp, controller.kv, controller.ki)]
    keep = plant_args[-1]  # noqa: F841  (the arrays behind the planar parameters' buffers)
    fixed = (*plant_args[:-1], *(buf("double[]", v) for v in gains), ts, td, duration, eps, h_max, limit, samples)
    outs = (buf("double[]", x), buf("double[]", xs), buf("double[]", times), buf("double[]", taus), capacity,
            buf("double[]", pend_t), buf("double[]", pend_u), cap, st)
    chunks = math.ceil(samples / CHUNK)
    status = 0
    for c in range(chunks) if progress is None else progress(range(chunks), chunks):
        k0, k1 = c * CHUNK, min((c + 1) * CHUNK, samples)
        q_des, qd_des, _ = trajectory.sample(ts * np.arange(k0, k1))
        q_des, qd_des = np.ascontiguousarray(q_des), np.ascontiguousarray(qd_des)
        status = lib.opc_pid_run(*fixed, k0, k1, buf("double[]", q_des), buf("double[]", qd_des), *outs)
        if status:
            break
    if status == 4:
        raise OpcountError("internal error: a buffer of the PID loop was too small")
    diverged = _FAILURES[status].format(limit=limit, when=st.when) if status else None
    rows = int(st.row)
    times[0] = 0.0
    taus[0] = list(st.first) if st.started else np.nan
    return times[:rows].copy(), xs[:rows].copy(), taus[:rows].copy(), diverged, int(st.k)
