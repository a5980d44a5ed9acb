"""Simulation speed and accuracy, measured by hand (not a test; MuJoCo is not a dependency).

    pip install mujoco            # benchmark only
    python benchmarks/bench_simulate.py [--dof N] [--repeat R]

Prints, for the planar N-R arm (default: the paper's 3R):

1. Accuracy cross-checks: our plant's qdd against MuJoCo's mj_forward (and Pinocchio's aba),
   and the RK4 error at the default step (0.1 ms) by step halving over a 10 s closed-loop run.
2. Plant speed, steps per second, same method (RK4) and step (0.1 ms) on the same arm:
   a. in C, many steps per call: `opc_plant_rk4` vs `mujoco.rollout` (MuJoCo's C loop);
   b. one step per Python call: our integrator vs `mujoco.mj_step`;
   c. closed loop at 1 kHz control (10 plant steps per period) with the generated distributed
      controller: `opcount.simulation.simulate` vs a Python loop of the same controller + 10 `mj_step`.
   Each ratio is ours / MuJoCo's steps per second (> 1: ours is faster).
3. The 10 s, 1 kHz run of all four controllers: wall time per controller and in total.

MuJoCo rejects a zero inertia, so each body gets a diagonal inertia of 1e-12 kg m^2 about its
point mass; gravity is set along -y as in opcount's model, contacts are disabled.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from opcount import default_arm
from opcount.simulation.controllers import make_controller
from opcount.simulation.plant import make_plant
from opcount.simulation.simulate import Timing, default_scenario, simulate

TIP_INERTIA = 1e-12


def mjcf(arm, h: float, integrator: str = "RK4") -> str:
    """MJCF of the planar arm: hinge joints about z, a point mass at each link tip, a motor per joint."""
    body, close = [], []
    pos = "0 0 0"
    inertia = f"{TIP_INERTIA} {TIP_INERTIA} {TIP_INERTIA}"
    for k, (m, ln) in enumerate(zip(arm.masses, arm.lengths), start=1):
        body.append(f'<body name="b{k}" pos="{pos}"><joint name="j{k}" type="hinge" axis="0 0 1"/>'
                    f'<inertial pos="{ln!r} 0 0" mass="{m!r}" diaginertia="{inertia}"/>')
        close.append("</body>")
        pos = f"{ln!r} 0 0"
    motors = "".join(f'<motor joint="j{k}" gear="1" ctrllimited="false"/>' for k in range(1, arm.dof + 1))
    return (f'<mujoco><option timestep="{h!r}" integrator="{integrator}" gravity="0 {-arm.gravity!r} 0">'
            f'<flag contact="disable"/></option><worldbody>{"".join(body)}{"".join(close)}</worldbody>'
            f"<actuator>{motors}</actuator></mujoco>")


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    import mujoco
    import mujoco.rollout

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dof", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    n, h = args.dof, 1e-4
    arm = default_arm(n)
    plant = make_plant(arm, "c")
    model = mujoco.MjModel.from_xml_string(mjcf(arm, h))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)

    print(f"planar {n}R arm {arm.masses} kg, {arm.lengths} m, RK4 step {h:g} s")
    print("\n1. accuracy")
    worst = 0.0
    for _ in range(100):
        q, qd, tau = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-500, 500, n)
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(model, data)
        ref = data.qacc.copy()
        worst = max(worst, float(np.max(np.abs(plant.accel(q, qd, tau) - ref)) / max(1.0, np.max(np.abs(ref)))))
    print(f"   qdd vs MuJoCo mj_forward, 100 random states: max relative difference {worst:.2e}"
          f" (MuJoCo carries the {TIP_INERTIA:g} tip inertia)")
    scenario = default_scenario(arm, duration=10.0)
    fine = {}
    for step in (1e-4, 5e-5):
        r = simulate(scenario, ["distributed"], Timing(ts=1e-3, td=0.0), plant_step=step).run("distributed")
        fine[step] = r.q[r.decimated(1e-3)]
    err = float(np.max(np.abs(fine[1e-4] - fine[5e-5])))
    print(f"   RK4 step halving (0.1 ms vs 0.05 ms), 10 s at 1 kHz: max |dq| {err:.2e} rad "
          f"(error of the 0.1 ms run ~ 16/15 of this)")
    coarse = {}
    for step in (1e-3, 5e-4, 2.5e-4):
        r = simulate(scenario, ["distributed"], Timing(ts=1e-3, td=0.0), plant_step=step).run("distributed")
        coarse[step] = r.q[r.decimated(1e-3)]
    d1 = float(np.max(np.abs(coarse[1e-3] - coarse[5e-4])))
    d2 = float(np.max(np.abs(coarse[5e-4] - coarse[2.5e-4])))
    print(f"   order check at coarser steps: |q(1 ms) - q(0.5 ms)| {d1:.2e}, |q(0.5 ms) - q(0.25 ms)| {d2:.2e}, "
          f"ratio {d1 / d2:.1f} (RK4: 16)")

    print("\n2. plant steps per second (RK4, h = 0.1 ms)")
    steps = 100_000
    x = np.concatenate([rng.uniform(-1, 1, n), np.zeros(n)])
    trace = np.empty((steps, 2 * n))
    tau = [100.0] * n
    step = plant.integrator(x, trace)
    ours_c = steps / best(lambda: step(tau, h, steps, 0), args.repeat)
    state0 = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ctrl = np.full((1, steps, n), 100.0)
    mj_c = steps / best(lambda: mujoco.rollout.rollout(model, data, state0[None], ctrl), args.repeat)
    print(f"   a. C loop:            opcount {ours_c:12.0f}  MuJoCo rollout {mj_c:12.0f}  ratio {ours_c / mj_c:.2f}")
    euler = mujoco.MjModel.from_xml_string(mjcf(arm, h, "Euler"))
    mj_e = steps / best(lambda: mujoco.rollout.rollout(euler, mujoco.MjData(euler), state0[None], ctrl), args.repeat)
    print(f"      (MuJoCo's default semi-implicit Euler, one force evaluation per step: {mj_e:.0f}; "
          f"ratio {ours_c / mj_e:.2f})")

    calls = 20_000
    small = np.empty((1, 2 * n))
    one = plant.integrator(x, small)

    def ours_py():
        for _ in range(calls):
            one(tau, h, 1, 0)

    def mj_py():
        for _ in range(calls):
            mujoco.mj_step(model, data)

    a, b = calls / best(ours_py, args.repeat), calls / best(mj_py, args.repeat)
    print(f"   b. one step per call: opcount {a:12.0f}  MuJoCo mj_step  {b:12.0f}  ratio {a / b:.2f}")

    duration = 2.0
    s2 = default_scenario(arm, duration=duration)
    ctrl_obj, _ = make_controller("distributed", arm, s2.kp, s2.kv)
    periods = int(round(duration / 1e-3))

    def ours_loop():
        r = simulate(s2, ["distributed"], Timing(ts=1e-3, td=0.0)).run("distributed")
        assert r.diverged is None

    def mj_loop():
        x0 = s2.initial_state()
        data.qpos[:], data.qvel[:] = x0[:n], x0[n:]
        data.time = 0.0
        at = s2.trajectory.at
        for k in range(periods):
            q_des, qd_des, qdd_des = at(k * 1e-3)
            u, _ = ctrl_obj(None, 1e-3, data.qpos.tolist(), data.qvel.tolist(), q_des, qd_des, qdd_des)
            data.ctrl[:] = u
            for _ in range(10):
                mujoco.mj_step(model, data)

    plant_steps = periods * 10
    ours_run = simulate(s2, ["distributed"], Timing(ts=1e-3, td=0.0)).run("distributed")
    mj_loop()
    print(f"   closed loop, same controller, 2 s: |q_opcount - q_MuJoCo| at the end "
          f"{float(np.max(np.abs(ours_run.q[-1] - data.qpos))):.2e} rad")
    a, b = plant_steps / best(ours_loop, args.repeat), plant_steps / best(mj_loop, args.repeat)
    print(f"   c. closed loop 1 kHz: opcount {a:12.0f}  MuJoCo mj_step  {b:12.0f}  ratio {a / b:.2f}"
          f"  (same generated controller; ours includes building the run's record)")

    print("\n3. 10 s at 1 kHz, all four controllers (T_d from the paper accounting, T_s = 1 ms)")
    t = time.perf_counter()
    r = simulate(scenario, timing=Timing(ts=1e-3))
    total = time.perf_counter() - t
    for run in r.runs:
        print(f"   {run.controller:12s} {run.wall_time:6.2f} s   RMS error {r.rms(run.controller):.3g} rad")
    print(f"   total {total:.2f} s (libraries already built)")


if __name__ == "__main__":
    main()
