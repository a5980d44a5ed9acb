"""Closed-loop simulation of the controllers in discrete time (the paper's section 5, Eqs. 7-8).

Each controller samples the arm's state at t_k = k T_s, computes its torques, and they
are applied from t_k + T_d until the next torque arrives (zero-order hold). Before the first
torque arrives the torque computed from the initial state is held, as if the controller had
been running. T_d defaults to the controller's cost (`controllers.controller_cost`) times
``time_per_unit`` and T_s to T_d; both can be given. T_d > T_s is allowed (a pipelined
controller: several computations in flight).

The plant (`plant.ArmPlant`) is integrated by fixed-step RK4 between events (sampling
instants and torque switches), with steps of at most ``plant_step`` (default 0.1 ms); the
state after every step is kept. Tracking error e = q_des - q; per joint, RMS error is
sqrt((1/T) integral e^2 dt) by the trapezoid rule over those steps, and max error max |e|.

Inputs are bounded so that every time and the desired motion stay finite: times (T_s, T_d, time
per unit, hop latency, plant step) and cost weights at most `opcount.analysis.MAX_WEIGHT` (1e12),
the trajectory as in `opcount.trajectory` (angles 1e3 rad, 1e6 Hz), |initial error| <=
`MAX_ANGLE` (1e3 rad) and |initial rate error| <= `MAX_RATE` (1e10 rad/s, above the fastest desired
rate 2 pi 1e6 x 1e3). The arm's mass matrix at the initial pose must be positive definite to double
precision (`plant.check_mass_matrix`).

A run whose state stops being finite, or whose error exceeds ``divergence_limit`` (rad) at a
sample, is stopped and reported as diverged, with when and why; it gets no error figures.

The amount of work is bounded before anything is built or allocated (`check_work`): a run of one
controller takes at most `MAX_SAMPLES` controller samples (each one a call from Python, except
PID's, whose whole loop runs in C: `pidloop`) and `max_plant_steps` (N) plant steps, counted after
the plant step is reduced for the fastest closed-loop rate (every step's state is kept). So is the
build (`check_build`): on the C backend the model-based controllers are generated and compiled only
up to N = `MAX_COMPILED_DOF`, and only the files a controller calls (``central``: central.c;
``distributed``, ``paper``: the joint files).
"""

from __future__ import annotations

import math
import operator
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from numbers import Real

import numpy as np
import pandas as pd

from ..analysis.analyze import check_cost_weight
from ..arguments import flag, items, naming, optional_callable
from ..distributed.timing import DEFAULT_TIME_PER_UNIT  # s per cost unit, as TimingModel() and compare
from ..errors import InvalidInputError, shown
from ..model.arm import PlanarArm
from ..model.chain import Chain
from .chain import CHAIN_CONTROLLERS
from .controllers import (
    ACCOUNTINGS,
    CONTROLLERS,
    EXTRA_CONTROLLERS,
    PIDController,
    controller_cost,
    default_pid_gains,
    joint_costs,
    make_controller,
)
from .plant import BACKENDS, check_mass_matrix, make_plant
from .trajectory import MAX_ANGLE, SinusoidalTrajectory, chain_trajectory, default_trajectory, per_joint

__all__ = [
    "DEFAULT_KP",
    "DEFAULT_TIME_PER_UNIT",
    "DEFAULT_PLANT_STEP",
    "DEFAULT_INITIAL_ERROR",
    "DEFAULT_DURATION",
    "DEFAULT_DIVERGENCE_LIMIT",
    "MAX_SAMPLES",
    "MAX_COMPILED_DOF",
    "MAX_COMPILED_CHAIN_DOF",
    "COMPILED_CONTROLLERS",
    "check_build",
    "MAX_PLANT_STEPS",
    "MAX_RATE",
    "max_plant_steps",
    "check_work",
    "Scenario",
    "Timing",
    "ControllerRun",
    "SimulationResult",
    "default_scenario",
    "simulate",
    "critically_damped_error",
    "SweepResult",
    "sweep_time_per_unit",
]

DEFAULT_KP = 100.0  # 1/s^2: w = 10 rad/s
DEFAULT_PLANT_STEP = 1e-4  # s
DEFAULT_INITIAL_ERROR = 0.0  # rad
DEFAULT_DURATION = 10.0  # s
DEFAULT_DIVERGENCE_LIMIT = 10.0  # rad
# Limits per controller run. A sample costs ~20 us of Python (2e6: ~40 s), a PID sample ~1 us in
# its C loop (the default pid run is 0.48e6); a kept plant step ~180 bytes on the 3R arm (1e7: ~2 GB),
# and the state grows with N.
MAX_SAMPLES = 2_000_000
#: The largest N whose generated controllers a simulation compiles: the joint files grow as N^2 in
#: all (N files of O(N) statements), and at N = 100 generating and compiling them takes minutes
#: (docs/build_times.md); beyond it `check_build` refuses the C backend.
MAX_COMPILED_DOF = 100
#: A chain's plant is generated C (M(q) and the bias, whatever the controller): spatial family,
#: generate + gcc -O2 of central.c: 6 + 5 s at 12 joints, 34 + 55 s at 24, 112 + 340 s at 48.
MAX_COMPILED_CHAIN_DOF = 24
#: The controllers that run generated C.
COMPILED_CONTROLLERS = ("distributed", "central", "paper", "recursive")
MAX_PLANT_STEPS = 10_000_000  # for N <= 3; 3e7 / N above (`max_plant_steps`)
MAX_RATE = 1e10  # rad/s: |initial rate error|; above the fastest desired rate, 2 pi 1e6 Hz x 1e3 rad


def _time(name: str, value, positive: bool = False) -> float:
    """A time in s: a finite number >= 0 (> 0 if `positive`), at most MAX_WEIGHT (1e12 s) like
    every time of the tool, so T_d = cost x time per unit stays finite."""
    x = float(check_cost_weight(name, value))
    if positive and x == 0:
        raise InvalidInputError(f"{name} must be > 0, got {value!r}")
    return x


def max_plant_steps(dof: int) -> int:
    """The limit on plant steps per run for an N-joint arm: `MAX_PLANT_STEPS`, scaled down as
    3e7 / N beyond N = 3 so the kept states stay as large as the 3R arm's at most."""
    return min(MAX_PLANT_STEPS, 30_000_000 // max(1, dof))


def critically_damped_error(t, e0, ed0, kp):
    """The error of Eq. 5 with kv = 2 sqrt(kp): e(t) = (e0 + (ed0 + w e0) t) exp(-w t), w = sqrt(kp)."""
    w = math.sqrt(kp)
    t = np.asarray(t, dtype=float)
    return (e0 + (ed0 + w * e0) * t) * np.exp(-w * t)


@dataclass(frozen=True)
class Scenario:
    """What is simulated: the arm, the desired motion, the gains, the initial error.

    Parameters
    ----------
    arm : PlanarArm
    trajectory : SinusoidalTrajectory
    duration : float
        Seconds, > 0.
    kp, kv : sequence of float
        Gains of the model-based law (Eq. 4), per joint, >= 0.
    initial_error, initial_rate_error : sequence of float
        E(0) = q_des(0) - q(0) and its rate, per joint.
    pid_gains : (kp, kv, ki) or None
        PID gains per joint (N m/rad, N m s/rad, N m/(rad s)); None: `default_pid_gains`.
    """

    arm: PlanarArm
    trajectory: SinusoidalTrajectory
    duration: float
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    initial_error: tuple[float, ...]
    initial_rate_error: tuple[float, ...]
    pid_gains: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.arm, (PlanarArm, Chain)):
            raise InvalidInputError(f"arm must be a PlanarArm or a Chain, got {self.arm!r}")
        if not isinstance(self.trajectory, SinusoidalTrajectory):
            raise InvalidInputError(f"trajectory must be a SinusoidalTrajectory, got {self.trajectory!r}")
        n = self.arm.dof
        if self.trajectory.dof != n:
            raise InvalidInputError(f"trajectory has {self.trajectory.dof} joints, the arm {n}")
        object.__setattr__(self, "duration", _time("duration", self.duration, positive=True))
        for name, bound, unit in (("kp", None, ""), ("kv", None, ""), ("initial_error", MAX_ANGLE, " rad"),
                                  ("initial_rate_error", MAX_RATE, " rad/s")):
            object.__setattr__(self, name, per_joint(name.replace("_", " "), getattr(self, name), n, bound, unit))
        _check_gains("gains kp and kv", kp=self.kp, kv=self.kv)
        if self.pid_gains is not None:
            try:
                parts = () if isinstance(self.pid_gains, (str, bytes)) else tuple(self.pid_gains)
            except TypeError:
                parts = ()
            if len(parts) != 3:
                raise InvalidInputError(f"pid gains: need (kp, kv, ki), each one value or one per joint, "
                                        f"got {self.pid_gains!r}")
            gains = tuple(per_joint(f"pid {k}", g, n) for k, g in zip(("kp", "kv", "ki"), parts))
            _check_gains("PID gains", **dict(zip(("pid kp", "pid kv", "pid ki"), gains)))
            object.__setattr__(self, "pid_gains", gains)

    def initial_state(self) -> np.ndarray:
        q_des, qd_des, _ = self.trajectory.at(0.0)
        q = [a - e for a, e in zip(q_des, self.initial_error)]
        qd = [a - e for a, e in zip(qd_des, self.initial_rate_error)]
        return np.array(q + qd, dtype=float)

    def resolved_pid_gains(self):
        if self.pid_gains is not None:
            return self.pid_gains
        return default_pid_gains(self.arm, self.trajectory.at(0.0)[0], self.kp)


def _check_gains(what: str, **gains: Sequence[float]) -> None:
    """Every gain finite (per_joint saw to that) and >= 0: a negative one is a typo, not a law."""
    for name, values in gains.items():
        bad = [v for v in values if not v >= 0]
        if bad:
            raise InvalidInputError(f"{what} must be >= 0, got {name} = {bad[0]:g}")


def default_scenario(arm: PlanarArm | None = None, duration: float = DEFAULT_DURATION, kp=DEFAULT_KP,
                     kv=None, initial_error=DEFAULT_INITIAL_ERROR, initial_rate_error=0.0,
                     trajectory: SinusoidalTrajectory | None = None, pid_gains=None) -> Scenario:
    """The paper's scenario: its 3R arm (unless `arm`), the default sinusoids, kp = 100 and
    kv = 2 sqrt(kp) (critically damped error), starting on the desired trajectory."""
    from ..model.arm import default_arm

    arm = default_arm(3) if arm is None else arm
    if not isinstance(arm, (PlanarArm, Chain)):
        raise InvalidInputError(f"arm must be a PlanarArm or a Chain, got {arm!r}")
    kp = per_joint("kp", kp, arm.dof)
    _check_gains("gains kp and kv", kp=kp)  # before the square root below
    kv = tuple(2 * math.sqrt(k) for k in kp) if kv is None else per_joint("kv", kv, arm.dof)
    if trajectory is None:
        trajectory = chain_trajectory(arm.dof) if isinstance(arm, Chain) else default_trajectory(arm.dof)
    return Scenario(arm, trajectory, duration, kp, kv,
                    per_joint("initial error", initial_error, arm.dof),
                    per_joint("initial rate error", initial_rate_error, arm.dof), pid_gains)


@dataclass(frozen=True)
class Timing:
    """How sampling period and delay are chosen.

    Parameters
    ----------
    accounting : {"paper", "honest"}
        Which cost sets the delay (see `opcount.controllers`).
    time_per_unit : float
        Seconds per cost unit: T_d = cost x time_per_unit unless `td` is given.
    ts, td : float or None
        Sampling period (> 0) and delay (>= 0) for every controller; None: from the cost.
    add_cost, mul_cost : number
        Weights of an addition and a multiplication.

    Every time here is at most `opcount.analysis.MAX_WEIGHT` (1e12 s), and the weights too
    (`check_cost_weight`), so T_d and T_s are always finite.
    hop_latency : float
        Seconds per message hop, for the ``recursive`` controller only: its T_d is the latency
        of `opcount.timing` (both sweeps in sequence plus 2(N-1) hops); the others' T_d stays
        their compute time.
    """

    accounting: str = "paper"
    time_per_unit: float = DEFAULT_TIME_PER_UNIT
    ts: float | None = None
    td: float | None = None
    add_cost: float | int = 1
    mul_cost: float | int = 4
    hop_latency: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.accounting, str) or self.accounting not in ACCOUNTINGS:
            raise InvalidInputError(f"accounting must be one of {', '.join(ACCOUNTINGS)}, got {self.accounting!r}")
        fields = {"time_per_unit": _time("time per unit", self.time_per_unit),
                  "hop_latency": _time("hop latency", self.hop_latency),
                  # each weight alone: both 0 is fine with td given, and `resolve` names it otherwise
                  "add_cost": check_cost_weight("add cost", self.add_cost),
                  "mul_cost": check_cost_weight("mul cost", self.mul_cost)}
        if self.ts is not None:
            fields["ts"] = _time("ts (sampling period T_s)", self.ts, positive=True)
        if self.td is not None:
            fields["td"] = _time("td (delay T_d)", self.td)
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    def resolve(self, controller: str, dof) -> tuple[float, float, float | int, str]:
        """(T_s, T_d, cost, basis of the cost) for `controller` on the `dof`-R arm or a `Chain`."""
        c = controller_cost(controller, dof, self.accounting, self.add_cost, self.mul_cost)
        td = c.cost * self.time_per_unit if self.td is None else self.td
        if controller == "recursive" and self.td is None:  # the planar arm's N or a Chain alike
            from ..distributed.timing import TimingModel, time_form

            model = TimingModel(self.time_per_unit, self.hop_latency, 0, self.add_cost, self.mul_cost)
            r = time_form(dof, "recursive", model, "chain", control_law=True)
            # the critical path: its compute (the cost above) plus its messages' time
            tasks = r.plan.by_name
            td = r.critical_compute * self.time_per_unit + sum(
                model.duration(tasks[n]) for n in r.critical_path if tasks[n].kind == "message")
            c = replace(c, basis=f"{c.basis}, {r.rounds} hops of {self.hop_latency:g} s "
                                 f"(timing model; pipelined period {r.period:g} s)")
        ts = td if self.ts is None else self.ts
        if not ts > 0:
            # Only T_s = T_d = 0 gets here; say which of the inputs made T_d zero.
            if self.td is not None:
                why, fix = "--td 0", "a positive --td"
            elif c.cost == 0:
                why = f"a cost of 0 units: add cost {self.add_cost:g}, mul cost {self.mul_cost:g}"
                fix = "positive cost weights, or --td"
            elif controller == "recursive":
                why = "a time per unit and a hop latency of 0"
                fix = "a positive --time-per-unit or --hop-latency, or --td"
            else:
                why, fix = "a time per unit of 0", "a positive --time-per-unit, or --td"
            raise InvalidInputError(f"{controller}: sampling period T_s = T_d = 0 s (from {why}); give --ts, {fix}")
        return ts, td, c.cost, c.basis


@dataclass(frozen=True)
class ControllerRun:
    """One controller's closed-loop run.

    `times` (K,), `q`, `qd`, `tau` (K, N): the state after every plant step (row 0: t = 0)
    and the torque applied during the step that led to it (row 0: the first held torque).
    `diverged` is None, or why and when the run was stopped.
    """

    controller: str
    backend: str
    ts: float
    td: float
    cost: float | int
    cost_basis: str
    times: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    qd: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    q_des: np.ndarray = field(repr=False)
    diverged: str | None
    samples: int
    wall_time: float
    plant_step: float = DEFAULT_PLANT_STEP

    @property
    def error(self) -> np.ndarray:
        return self.q_des - self.q

    def rms_error(self) -> np.ndarray | None:
        """Per joint sqrt(mean of e^2 over time) (trapezoid rule); None if diverged."""
        if self.diverged:
            return None
        e2 = self.error ** 2
        dt = np.diff(self.times)[:, None]
        span = self.times[-1] - self.times[0]
        return np.sqrt(np.sum(0.5 * (e2[1:] + e2[:-1]) * dt, axis=0) / span)

    def max_error(self) -> np.ndarray | None:
        if self.diverged:
            return None
        return np.max(np.abs(self.error), axis=0)

    def decimated(self, step: float) -> np.ndarray:
        """Indices of the recorded rows first at or after each multiple of `step` (exact states,
        no interpolation), plus the last row."""
        if step <= 0:
            return np.arange(len(self.times))
        bins = np.floor(self.times / step + 1e-9)
        keep = np.flatnonzero(np.diff(bins, prepend=-1.0) > 0)
        if keep[-1] != len(self.times) - 1:
            keep = np.append(keep, len(self.times) - 1)
        return keep


@dataclass(frozen=True)
class SimulationResult:
    """All controllers' runs of one scenario, and how their timing was chosen."""

    scenario: Scenario
    timing: Timing
    plant_backend: str
    plant_step: float
    runs: tuple[ControllerRun, ...]
    notes: tuple[str, ...] = ()

    def run(self, controller: str) -> ControllerRun:
        for r in self.runs:
            if r.controller == controller:
                return r
        raise KeyError(controller)

    def rms(self, controller: str) -> float | None:
        """RMS error over all joints (sqrt of the mean of the per-joint mean squares)."""
        r = self.run(controller).rms_error()
        return None if r is None else float(np.sqrt(np.mean(r ** 2)))

    def to_pandas(self) -> pd.DataFrame:
        """Metrics: one row per controller and joint, then a row ``all`` per controller (RMS over
        all joints, largest error). T_s and T_d in ms, errors in rad. A joint row's cost is that
        joint processor's own cost (a one-processor controller: its whole cost); the ``all`` row
        has the cost that sets T_d (the largest). A diverged run has the text
        "diverged" in place of its error figures (why and when: `to_dict`, the notes)."""
        rows = []
        t = self.timing
        for r in self.runs:
            rms, mx = r.rms_error(), r.max_error()
            own = joint_costs(r.controller, _model(self.scenario), t.accounting, t.add_cost, t.mul_cost)
            base = dict(controller=r.controller, ts_ms=round(r.ts * 1e3, 12), td_ms=round(r.td * 1e3, 12),
                        cost=r.cost)
            status = "ok" if r.diverged is None else "diverged"
            n = self.scenario.arm.dof
            for j in range(n):
                rows.append(dict(base, cost=r.cost if own is None else own[j], joint=str(j + 1),
                                 rms_error="diverged" if rms is None else float(rms[j]),
                                 max_error="diverged" if mx is None else float(mx[j]), status=status))
            rows.append(dict(base, joint="all",
                             rms_error="diverged" if rms is None else float(np.sqrt(np.mean(rms ** 2))),
                             max_error="diverged" if mx is None else float(np.max(mx)), status=status))
        return pd.DataFrame(rows, columns=["controller", "joint", "ts_ms", "td_ms", "cost",
                                           "rms_error", "max_error", "status"])

    def summary(self) -> dict:
        s = self.scenario
        laws = sorted({r.backend for r in self.runs if r.controller != "pid"})
        return {
            "dof": s.arm.dof, "duration": s.duration, "accounting": self.timing.accounting,
            "time_per_unit": self.timing.time_per_unit, "add_cost": self.timing.add_cost,
            "mul_cost": self.timing.mul_cost, "plant": f"RK4 ({self.plant_backend}), step <= {self.plant_step:g} s",
            "controllers_run_as": ", ".join("generated C" if b == "c" else "Python" for b in laws) or "-",
        }

    def time_series(self, step: float = 1e-3) -> pd.DataFrame:
        """Long table: controller, t, and per joint q_des, q, error, tau; rows of the recorded
        states first at or after each multiple of `step` (0: every plant step)."""
        frames = []
        n = self.scenario.arm.dof
        for r in self.runs:
            k = r.decimated(step)
            data = {"controller": r.controller, "t": r.times[k]}
            for j in range(n):
                data[f"q_des{j + 1}"] = r.q_des[k, j]
                data[f"q{j + 1}"] = r.q[k, j]
                data[f"error{j + 1}"] = r.q_des[k, j] - r.q[k, j]
                data[f"tau{j + 1}"] = r.tau[k, j]
            frames.append(pd.DataFrame(data))
        return pd.concat(frames, ignore_index=True)

    def to_dict(self) -> dict:
        s = self.scenario
        runs = []
        for r in self.runs:
            rms, mx = r.rms_error(), r.max_error()
            runs.append({
                "controller": r.controller, "backend": r.backend, "ts": r.ts, "td": r.td, "cost": r.cost,
                "cost_basis": r.cost_basis, "samples": r.samples, "status": "ok" if r.diverged is None else "diverged",
                "diverged": r.diverged,
                "rms_error": None if rms is None else [float(v) for v in rms],
                "max_error": None if mx is None else [float(v) for v in mx],
                "rms_error_all": self.rms(r.controller),
                "wall_time": r.wall_time, "plant_step": r.plant_step,
            })
        t = s.trajectory
        if isinstance(s.arm, Chain):
            arm = {"chain": s.arm.name, "joints": [j.name for j in s.arm.joints], "gravity": list(s.arm.gravity)}
        else:
            arm = {"masses": list(s.arm.masses), "lengths": list(s.arm.lengths), "gravity": s.arm.gravity}
        return {
            **self.summary(),
            "arm": arm,
            "trajectory": {"amplitude": list(t.amplitude), "frequency": list(t.frequency),
                           "phase": list(t.phase), "offset": list(t.offset)},
            "kp": list(s.kp), "kv": list(s.kv), "initial_error": list(s.initial_error),
            "initial_rate_error": list(s.initial_rate_error),
            "pid_gains": _pid_gains_or_none(s),
            "runs": runs, "notes": list(self.notes),
        }


def _pid_gains_or_none(scenario: Scenario):
    try:
        return [list(g) for g in scenario.resolved_pid_gains()]
    except InvalidInputError:  # default gains that overflow (huge kp) are reported only if pid runs
        return None


def _run(controller, plant, scenario: Scenario, ts: float, td: float, h_max: float,
         limit: float, progress) -> tuple:
    """The event loop of one controller: returns (times, x, tau, diverged, samples)."""
    n = scenario.arm.dof
    duration = scenario.duration
    eps = 1e-9 * min(ts, duration)
    samples, capacity = (math.ceil(v) for v in _work(duration, ts, h_max))  # finite: check_work
    if isinstance(controller, PIDController) and controller.backend == "c" and plant.backend == "c":
        from .pidloop import run_pid_loop  # this loop, the PID law and the plant in one C call per chunk

        loop = plant.pid_loop() if isinstance(scenario.arm, Chain) else None  # a chain's: in its plant.c
        return run_pid_loop(controller, scenario.arm, scenario.trajectory, scenario.initial_state(), duration,
                            ts, td, h_max, limit, samples, capacity, progress, loop)
    xs = np.empty((capacity, 2 * n))
    x = scenario.initial_state()
    xs[0] = x
    step = plant.integrator(x, xs)
    # Per segment (start time, step, steps, torque); times and torques of the rows are built
    # from them at the end, which keeps numpy out of the per-segment work.
    seg_t: list[float] = []
    seg_h: list[float] = []
    seg_n: list[int] = []
    seg_u: list = []
    row = 1
    memory = controller.initial_memory()
    pending: deque = deque()
    u = first = None
    t = 0.0
    diverged = None
    isfinite, ceil, sub = math.isfinite, math.ceil, operator.sub
    ks = range(samples) if progress is None else progress(range(samples), samples)
    k = -1
    chunk = 2048  # desired states come from numpy, a chunk of samples at a time
    for k in ks:
        j = k % chunk
        if j == 0:
            block = [a.tolist() for a in scenario.trajectory.sample(ts * np.arange(k, min(k + chunk, samples)))]
        tk = k * ts
        xl = x.tolist()
        q, qd = xl[:n], xl[n:]
        q_des, qd_des, qdd_des = block[0][j], block[1][j], block[2][j]
        if max(map(abs, map(sub, q_des, q))) > limit:
            diverged = f"error above {limit:g} rad at t = {tk:.4g} s"
            break
        tau, memory = controller(memory, ts, q, qd, q_des, qd_des, qdd_des)
        if not isfinite(sum(tau)):
            diverged = f"non-finite torque at t = {tk:.4g} s"
            break
        if u is None:
            u = first = tau  # held until the first computed torque arrives
        pending.append((tk + td, tau))
        t_end = (k + 1) * ts if k + 1 < samples else duration
        while t < t_end - eps:
            if pending and pending[0][0] <= t + eps:
                u = pending.popleft()[1]
                continue
            nxt = pending[0][0] if pending and pending[0][0] < t_end - eps else t_end
            steps = ceil((nxt - t) / h_max - 1e-9) or 1
            h = (nxt - t) / steps
            bad = step(u, h, steps, row)
            if bad >= 0:
                steps = bad + 1
                diverged = f"state not finite at t = {t + h * steps:.4g} s"
            seg_t.append(t)
            seg_h.append(h)
            seg_n.append(steps)
            seg_u.append(u)
            row += steps
            if diverged:
                break
            t = nxt
        if diverged:
            break
        t = t_end
    counts = np.asarray(seg_n, dtype=np.intp)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    times = np.empty(row)
    times[0] = 0.0
    times[1:] = np.repeat(seg_t, counts) + np.repeat(seg_h, counts) * (np.arange(row - 1) - starts + 1)
    taus = np.empty((row, n))
    taus[0] = first if first is not None else np.nan
    if seg_u:
        taus[1:] = np.repeat(np.asarray(seg_u, dtype=float).reshape(-1, n), counts, axis=0)
    return times, xs[:row].copy(), taus, diverged, k + 1


def _work(duration: float, ts: float, h: float) -> tuple[float, float]:
    """(controller samples, plant steps) of a run, as floats (inf when a step is below float
    resolution); steps are an upper bound, the rows `_run` allocates."""
    with np.errstate(over="ignore", divide="ignore"):
        samples = max(1.0, float(np.ceil(np.float64(duration) / ts - 1e-9)))
        # Rows: one per RK4 step; a segment of length L takes ceil(L/h) <= L/h + 1 steps and there
        # are at most two segments per period (one torque switch).
        steps = 2.0 + float(np.ceil(np.float64(duration) / h)) + 2.0 * samples
    return samples, steps


def _count(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "more than 1e308"  # a step below float resolution


def check_work(name: str, scenario: Scenario, ts: float, h: float, plant_step: float) -> None:
    """Raise `InvalidInputError` if a run of `name` (sampled every `ts`, plant step `h`, reduced
    from `plant_step` or not) needs more than `MAX_SAMPLES` samples or `max_plant_steps` steps."""
    duration, dof = scenario.duration, scenario.arm.dof
    samples, steps = _work(duration, ts, h)
    if not samples <= MAX_SAMPLES:
        raise InvalidInputError(
            f"{name}: the run needs {_count(samples)} controller samples (T_s = {ts:.3g} s over {duration:g} s; "
            f"limit {MAX_SAMPLES:,}): give a longer --ts or shorten --duration")
    limit = max_plant_steps(dof)
    if not steps <= limit:
        # name what dominates: the steps between samples (2 per period at most) or the step itself
        if 2 * samples > steps / 2:
            fix = f"T_s = {ts:.3g} s: give a longer --ts or shorten --duration"
        elif h < plant_step:
            fix = (f"its plant step is {h:.3g} s, reduced from --plant-step for its fastest closed-loop rate: "
                   f"lower the gains or shorten --duration")
        else:
            fix = "raise --plant-step or shorten --duration"
        raise InvalidInputError(f"{name}: the run needs up to {_count(steps)} plant steps "
                                f"(limit {limit:,} for N = {dof}); {fix}")


def simulate(scenario: Scenario, controllers: Sequence[str] = CONTROLLERS, timing: Timing = Timing(),
             plant_step: float = DEFAULT_PLANT_STEP, backend: str = "auto",
             divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
             progress: Callable[[Iterable, int, str], Iterable] | None = None,
             comparisons: bool = True) -> SimulationResult:
    """Run every controller of `controllers` on `scenario` in discrete time.

    Parameters
    ----------
    scenario : Scenario
    controllers : sequence of str
        Names from `opcount.controllers.CONTROLLERS`.
    timing : Timing
        Accounting, time per unit, optional fixed T_s and T_d.
    plant_step : float
        Longest RK4 step in seconds (> 0).
    backend : {"auto", "c", "python"}
        For the plant and the model-based controllers; ``auto`` falls back to Python without a
        C compiler and adds a note saying so.
    divergence_limit : float
        An error above this (rad) at a sample stops the run as diverged.
    progress : callable or None
        ``progress(iterable, total, description)`` wrapping the sample loop (a progress bar).
    comparisons : bool
        Add notes stating delays and errors side by side (distributed vs central, pid, paper)
        and any divergence.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InvalidInputError
        On a bad timing or a run over the work limits (`check_work`), before anything is compiled or run.
    """
    import time

    comparisons = flag("comparisons", comparisons)
    controllers, plant_step, divergence_limit = _check_inputs(scenario, controllers, timing, plant_step, backend,
                                                              divergence_limit, progress)
    arm = scenario.arm
    timings, steps, pid_gains = _check_all(scenario, controllers, timing, plant_step)
    if isinstance(arm, Chain):
        from .chain import make_chain_plant

        plant = make_chain_plant(arm, backend)
    else:
        plant = make_plant(arm, backend)
    notes = list(_unit_notes(scenario.arm))
    if plant.backend != "c" and backend == "auto":
        notes.append(f"the plant's C could not be used ({plant.fallback or 'no working C compiler'}); "
                     f"it is integrated in Python (slower)")
    runs = []
    for name, (ts, td, cost, basis) in timings.items():
        ctrl, reason = make_controller(name, arm, scenario.kp, scenario.kv, pid_gains, backend, progress)
        if isinstance(ctrl, PIDController) and plant.backend != "c":
            ctrl = replace(ctrl, backend="python")  # its C loop carries the C plant: not on a Python plant
        if reason:
            notes.append(f"{name}: the generated C could not be used ({reason}); the same program ran in Python")
        # one bar per controller, named by it (the caller's `progress` may relabel: the sweep does)
        wrap = None if progress is None else (
            lambda it, total, _d=f"{name} (T_s {ts:.3g} s)": progress(it, total, _d))
        h = steps[name]
        if h < plant_step:
            notes.append(f"{name}: plant step reduced to {h:.3g} s to resolve its fastest closed-loop rate "
                         f"(RK4 at h x rate <= 0.5)")
        start = time.perf_counter()
        times, xs, taus, diverged, samples = _run(ctrl, plant, scenario, ts, td, h, divergence_limit, wrap)
        wall = time.perf_counter() - start
        q_des = scenario.trajectory.sample(times)[0]
        runs.append(ControllerRun(name, ctrl.backend, ts, td, cost, basis, times, xs[:, :arm.dof],
                                  xs[:, arm.dof:], taus, q_des, diverged, samples, wall, h))
    result = SimulationResult(scenario, timing, plant.backend, plant_step, tuple(runs), tuple(notes))
    return replace(result, notes=tuple(notes) + _comparison_notes(result)) if comparisons else result


def _check_inputs(scenario, controllers, timing, plant_step, backend, divergence_limit, progress=None) -> tuple:
    """The arguments of `simulate` and the sweep, checked: returns the controllers' names as a
    tuple (a single name may be a string), the plant step and the divergence limit as floats."""
    if not isinstance(scenario, Scenario):
        raise InvalidInputError(f"scenario must be a Scenario (see default_scenario), got {scenario!r}")
    if not isinstance(timing, Timing):
        raise InvalidInputError(f"timing must be a Timing, got {timing!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InvalidInputError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    # a number > 0; infinity is allowed (never stop a run as diverged)
    limit = float(divergence_limit) if isinstance(divergence_limit, Real) else math.nan
    if isinstance(divergence_limit, bool) or not limit > 0:
        raise InvalidInputError(f"divergence_limit must be a number > 0, got {shown(divergence_limit)}")
    optional_callable("progress", progress)
    try:
        names = (controllers,) if isinstance(controllers, str) else tuple(controllers)
    except TypeError:
        raise InvalidInputError(f"controllers must be a sequence of names, got {controllers!r}") from None
    if isinstance(scenario.arm, Chain):
        from .chain import check_chain_backend

        check_chain_backend(backend)
    check_build(names, scenario.arm.dof, backend, isinstance(scenario.arm, Chain))
    return names, _time("plant step", plant_step, positive=True), limit


def check_build(controllers: Sequence[str], dof: int, backend: str, chain: bool = False) -> None:
    """Refuse, before anything is generated, a run whose C would take gcc too long: for the
    planar arm an N above `MAX_COMPILED_DOF` with a model-based controller on the C backend
    (``auto`` or ``c``); for a chain, whose plant is generated C too, an N above
    `MAX_COMPILED_CHAIN_DOF` whatever the controllers."""
    if chain:
        if dof <= MAX_COMPILED_CHAIN_DOF:
            return
        raise InvalidInputError(
            f"a chain of {dof} joints is above {MAX_COMPILED_CHAIN_DOF}, the largest whose generated plant "
            f"(M(q), bias) and controllers are compiled for a simulation: at 48 joints generating takes "
            f"about 2 minutes and gcc about 6 on central.c alone; use fewer joints")
    compiled = [name for name in controllers if name in COMPILED_CONTROLLERS]
    if backend == "python" or not compiled or dof <= MAX_COMPILED_DOF:
        return
    raise InvalidInputError(
        f"N = {dof} is above {MAX_COMPILED_DOF}, the largest arm whose generated controllers "
        f"({', '.join(compiled)}) are compiled for a simulation: the C grows as N^2 and its build takes "
        f"minutes at N = {MAX_COMPILED_DOF} (docs/build_times.md); use --backend python (slow), "
        f"fewer joints, or only -c pid")


def _check_all(scenario: Scenario, controllers: Sequence[str], timing: Timing, plant_step: float):
    """Every controller's timing and amount of work, checked before anything is compiled,
    allocated or run: ({name: (T_s, T_d, cost, basis)}, {name: plant step}, PID gains or None)."""
    if not controllers:
        raise InvalidInputError("no controller to simulate")
    chain = isinstance(scenario.arm, Chain)
    for name in controllers:
        if chain and name not in CHAIN_CONTROLLERS:
            raise InvalidInputError(f"controller {name!r} is not available for a chain (the planar arm's only); "
                                    f"choose from {', '.join(CHAIN_CONTROLLERS)}")
        if name not in CONTROLLERS + EXTRA_CONTROLLERS:
            raise InvalidInputError(f"controllers: unknown controller {shown(name)}; choose from "
                                    f"{', '.join(CONTROLLERS + EXTRA_CONTROLLERS)}")
    plant_step = _time("plant step", plant_step, positive=True)
    q0 = scenario.initial_state()[:scenario.arm.dof]
    if isinstance(scenario.arm, Chain):  # its generated opc_mass_matrix (this compiles central.c once)
        from .chain import chain_mass_matrix

        check_mass_matrix(None, q0, chain_mass_matrix(scenario.arm, q0))
    else:
        check_mass_matrix(scenario.arm, q0)  # before M^-1 below
    pid_gains = scenario.resolved_pid_gains() if "pid" in controllers else None
    timings = {name: timing.resolve(name, _model(scenario)) for name in dict.fromkeys(controllers)}
    steps = {name: _plant_step(name, scenario, pid_gains, plant_step) for name in timings}
    for name, (ts, *_) in timings.items():
        check_work(name, scenario, ts, steps[name], plant_step)
    return timings, steps, pid_gains


def _model(scenario: Scenario):
    """What the costs are counted on: the chain, or the planar arm's N."""
    return scenario.arm if isinstance(scenario.arm, Chain) else scenario.arm.dof


def _plant_step(name: str, scenario: Scenario, pid_gains, plant_step: float) -> float:
    """`plant_step`, lowered so that h x (fastest closed-loop rate) <= 0.5 (0 if the rate overflows)."""
    rate = _fastest_rate(name, scenario, pid_gains)
    return min(plant_step, 0.5 / rate) if math.isfinite(rate) else 0.0


def _fastest_rate(name: str, scenario: Scenario, pid_gains) -> float:
    """An estimate (1/s) of the fastest closed-loop mode, so that RK4 resolves it.

    Model-based laws make the error dynamics linear with rates about kv and sqrt(kp). A PID joint
    acts on the effective inertia 1/(M^-1)_ii, which on a long arm is far below the M_ii its
    default gains are sized on: its rates are kv_i (M^-1)_ii and sqrt(kp_i (M^-1)_ii), taken at the
    initial pose."""
    if name != "pid":
        return max(1.0, *scenario.kv, *(math.sqrt(k) for k in scenario.kp))
    from ..dynamics.evaluate import mass_matrix

    q0 = scenario.initial_state()[:scenario.arm.dof]
    if isinstance(scenario.arm, Chain):
        from .chain import chain_mass_matrix

        inv = np.diag(np.linalg.inv(chain_mass_matrix(scenario.arm, q0)))
    else:
        inv = np.diag(np.linalg.inv(mass_matrix(scenario.arm, q0)))
    kp, kv, _ = pid_gains
    return max(1.0, *(v * m for v, m in zip(kv, inv)), *(math.sqrt(k * m) for k, m in zip(kp, inv)))


def _divergence_hint(result: SimulationResult, run: ControllerRun) -> str:
    """Why a run diverged and what to try, when the delay is what did it."""
    s, t = result.scenario, result.timing
    if run.controller == "pid":
        return ""
    tau = 1 / math.sqrt(max(s.kp))  # closed-loop time constant of the error dynamics, s
    if run.td < 0.1 * tau:
        return ""
    tries = []
    if t.td is None and t.accounting == "paper" and run.controller in ("distributed", "central", "paper"):
        tries.append("--accounting honest (each quantity computed once: smaller costs)")
    if t.td is None:
        tries.append(f"a smaller --time-per-unit (now {t.time_per_unit:g} s: a faster processor)")
    else:
        tries.append("a smaller --td")
    tries.append("a lower --kp (a slower loop tolerates more delay)")
    return (f" (T_d = {run.td * 1e3:.4g} ms is {run.td / tau:.2g} x the closed-loop time constant "
            f"1/sqrt(kp) = {tau * 1e3:.3g} ms: the torque acts on a state too old; try " + ", ".join(tries) + ")")


def _unit_notes(arm) -> tuple[str, ...]:
    """Angles, errors and gains are stated in rad and N m; a prismatic joint's read in m and N."""
    if not isinstance(arm, Chain):
        return ()
    sliding = [str(k) for k, j in enumerate(arm.joints, start=1) if j.kind == "P"]
    if not sliding:
        return ()
    return (f"joint{'s' if len(sliding) > 1 else ''} {', '.join(sliding)} prismatic: positions and errors "
            "there are in m (not rad), rates in m/s, forces in N, PID gains in N/m, N s/m, N/(m s)",)


def _comparison_notes(result: SimulationResult) -> tuple[str, ...]:
    """One line per claim the run bears on: delays and errors side by side, whatever they show."""
    names = [r.controller for r in result.runs]
    out = []

    arm = result.scenario.arm
    unit = "rad or m" if isinstance(arm, Chain) and any(j.kind == "P" for j in arm.joints) else "rad"

    def fig(name):
        r = result.run(name)
        rms = result.rms(name)
        return f"{name} T_d = {r.td * 1e3:.4g} ms, RMS error {'diverged' if rms is None else f'{rms:.4g} {unit}'}"

    dof = result.scenario.arm.dof
    model = _model(result.scenario)
    t = result.timing
    for r in result.runs:
        if r.diverged:
            out.append(f"{r.controller} diverged: {r.diverged}" + _divergence_hint(result, r))
        own = joint_costs(r.controller, model, t.accounting, t.add_cost, t.mul_cost)
        if own is not None and len(set(own)) > 1 and t.td is None:
            k = max(range(dof), key=own.__getitem__)
            out.append(f"{r.controller}: joint {k + 1} (cost {own[k]}, the largest) sets T_d = {r.td * 1e3:.4g} ms "
                       f"for every joint; the joint rows show each joint's own cost")
        if r.td >= result.scenario.duration:
            out.append(f"{r.controller}: T_d = {r.td:.4g} s is not shorter than the run: only the torque of the "
                       f"initial state is ever applied")
    if "distributed" in names and "central" in names:
        out.append(f"accounting '{result.timing.accounting}': {fig('distributed')}; {fig('central')}")
    if "pid" in names:
        source = "its own cost" if result.timing.td is None else "--td, not its cost"
        out.append(f"pid: T_d from {source} ({result.run('pid').cost} units per joint: 5 adds, 4 mults); "
                   f"{fig('pid')}")
    if "recursive" in names:
        # its count has no inlined-tree version: say whether the others' delays are on its basis
        r, t = result.run("recursive"), result.timing
        own = f"its own count ({r.cost} units in sequence, every quantity once, under either accounting)"
        hops = f"hops of {t.hop_latency:g} s"
        if t.td is not None:
            source = "--td, not its cost"
        elif t.accounting == "paper":
            central = controller_cost("central", _model(result.scenario), "paper", t.add_cost, t.mul_cost).cost
            source = (f"{own} plus {hops}: not the paper accounting's inlined trees that distributed and "
                      f"central pay (central: {central} units)")
        else:
            source = f"{own} plus {hops}: the basis of honest central"
        out.append(f"recursive: T_d from {source}; {fig('recursive')}")
    if "paper" in names and result.scenario.arm.dof >= 3:
        out.append(f"paper: the paper's moment balance (wrong for N >= 3); {fig('paper')}")
    return tuple(out)


@dataclass(frozen=True)
class SweepResult:
    """RMS and max error of every controller for each time per cost unit (hence each delay)."""

    scenario: Scenario
    timing: Timing
    values: tuple[float, ...]
    rows: tuple[dict, ...]
    notes: tuple[str, ...] = ()

    def to_pandas(self) -> pd.DataFrame:
        """One row per time per unit and controller; a diverged run has "diverged" for its errors."""
        return pd.DataFrame(list(self.rows), columns=["time_per_unit", "controller", "ts_ms", "td_ms", "cost",
                                                      "rms_error", "max_error", "status"])

    def summary(self) -> dict:
        s = self.scenario
        return {"dof": s.arm.dof, "duration": s.duration, "accounting": self.timing.accounting,
                "add_cost": self.timing.add_cost, "mul_cost": self.timing.mul_cost,
                "ts": "T_d" if self.timing.ts is None else self.timing.ts}

    def to_dict(self) -> dict:
        rows = [{k: (None if v == "diverged" else v) for k, v in r.items()} for r in self.rows]
        return {**self.summary(), "values": list(self.values), "rows": rows, "notes": list(self.notes)}


def sweep_time_per_unit(scenario: Scenario, values: Sequence[float], controllers: Sequence[str] = CONTROLLERS,
                        timing: Timing = Timing(), plant_step: float = DEFAULT_PLANT_STEP,
                        backend: str = "auto", divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
                        progress: Callable[[Iterable, int, str], Iterable] | None = None) -> SweepResult:
    """`simulate` once per time per unit in `values` (> 0 each; `timing.td` must be None, since
    the delay is what is swept), keeping only the error figures (all joints together). Every value's
    timing and work is checked before the first run; `progress` gets one bar per run."""
    controllers, plant_step, divergence_limit = _check_inputs(scenario, controllers, timing, plant_step, backend,
                                                              divergence_limit, progress)
    if timing.td is not None:
        raise InvalidInputError("a time-per-unit sweep varies T_d: do not fix T_d as well")
    with naming("values"):  # time per unit values
        values = tuple(_time("time per unit", v, positive=True)
                       for v in items("values", values, "a sequence of numbers"))
    if not values:
        raise InvalidInputError("time per unit values: none given")
    rows, notes = [], []
    pairs = [(v, c) for v in values for c in dict.fromkeys(controllers)]
    for value in values:  # every run's timing and work, before the first one
        try:
            _check_all(scenario, list(dict.fromkeys(controllers)), replace(timing, time_per_unit=value), plant_step)
        except InvalidInputError as exc:
            raise InvalidInputError(f"at {value:g} s per unit: {exc}") from None
    for i, (value, name) in enumerate(pairs, 1):
        # one bar per run, named by its controller and value, and where it is in the sweep
        label = f"sweep {i}/{len(pairs)}: {name}, {value:g} s per unit"
        wrap = None if progress is None else (lambda it, total, _desc, _d=label: progress(it, total, _d))
        result = simulate(scenario, [name], replace(timing, time_per_unit=value), plant_step, backend,
                          divergence_limit, progress=wrap, comparisons=False)
        run = result.runs[0]
        rms, mx = run.rms_error(), run.max_error()
        rows.append({
            "time_per_unit": value, "controller": name, "ts_ms": round(run.ts * 1e3, 12),
            "td_ms": round(run.td * 1e3, 12),
            "cost": run.cost,
            "rms_error": "diverged" if rms is None else float(np.sqrt(np.mean(rms ** 2))),
            "max_error": "diverged" if mx is None else float(np.max(mx)),
            "status": "ok" if run.diverged is None else "diverged",
        })
        if run.diverged:
            notes.append(f"{name} at {value:g} s per unit diverged: {run.diverged}")
        notes.extend(n for n in result.notes if n not in notes)
    return SweepResult(scenario, timing, values, tuple(rows), tuple(notes))
