"""`run_controller`: a scheme's controllers as one process per node, in a loop with the plant.

    from opcount.runtime.runner import run_controller
    run = run_controller(3, "recursive", cycles=20)           # the paper's 3R arm, lock-step, ipc
    run.max_deviation          # max |tau - one-process generated C| over every cycle and joint
    run.messages               # per link: messages the Plan names, sent and received per cycle
    run.to_pandas()            # one row per cycle: latency, period, torques

The plan is `opcount.distributed.communication.communication_plan(arm, form, control_law=True)`
(the control law of Eq. 4, what the generated C computes); the nodes' actions are its projection
(`opcount.runtime.assignment`); the generated C is compiled once (`opcount.runtime.library`);
the plant is the simulation's (`opcount.simulation.plant` / `opcount.simulation.chain`, RK4 on
the same model) and the scenario `opcount.simulation.simulate.default_scenario` (kp = 100,
kv = 2 sqrt(kp), the default sinusoids). In lock-step the torques of every cycle are compared
with the same library's one-process function (``opc_recursive_control``,
``opc_central_control``, or every ``opc_joint_<i>_control``) on the same samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..distributed.communication import communication_plan
from ..distributed.workload import workload
from ..errors import InvalidInputError
from ..model.arm import PlanarArm, default_arm
from ..model.chain import Chain
from .assignment import link_name, node_programs, sample_names
from .library import ControllerLibrary, controller_library
from .loop import LoopRecord, lockstep, realtime
from .measure import Measurement, measure
from .supervisor import TRANSPORTS, supervise

__all__ = ["RUN_FORMS", "CLOCKS", "RunResult", "Prepared", "prepare", "calibrate_for", "run_controller", "resolve_arm",
           "check_run_options", "node_configs", "parameter_bytes", "reference_torques"]

#: Schemes the runtime runs: the paper's per-joint scheme (cse; tree runs the same C), central, recursive.
RUN_FORMS = ("cse", "tree", "central", "recursive")
CLOCKS = ("lockstep", "realtime")


@dataclass(frozen=True)
class RunResult:
    """What one distributed run did and measured.

    Attributes
    ----------
    form, transport, clock : str
    dof, cycles : int
    ts : float
        Sampling period (s).
    record : LoopRecord
        The plant's view: samples, torques, stamps.
    reports : list of dict
        Each node's report (pid, message counts per link, refused frames, stamps).
    reference : ndarray or None
        The one-process generated C on the same samples (lock-step only).
    messages : list of dict
        Per link direction: Plan messages per cycle, sent and received over the run.
    measurement : Measurement
    """

    form: str
    transport: str
    clock: str
    dof: int
    cycles: int
    ts: float
    arm_label: str
    record: LoopRecord
    reports: list
    reference: np.ndarray | None
    messages: list
    measurement: Measurement
    pids: dict = field(default_factory=dict)
    nodes: str = "python"  # "python": opcount.runtime.node; "c": the generated agent programs
    exit_codes: dict = field(default_factory=dict)  # node -> exit status (None: killed when reaped)

    @property
    def max_deviation(self) -> float:
        """max |tau_run - tau_one_process| (NaN without a reference, inf if a torque is NaN)."""
        if self.reference is None:
            return math.nan
        diff = np.abs(self.record.torques - self.reference)
        return float("inf") if np.isnan(diff).any() else float(diff.max())

    @property
    def refused(self) -> dict:
        """Frames refused per reason, over every node and the plant."""
        out = dict(self.record.errors)
        for r in self.reports:
            for reason, count in r["errors"].items():
                if count:
                    out[reason] = out.get(reason, 0) + count
        return out

    @property
    def losses(self) -> dict:
        """Per link, messages dropped by the sender (injected) and missed by the receiver (its last
        values used instead): the C agents' degraded rule (`opcount.runtime.agents.FAULT_SETTINGS`)."""
        out: dict = {"dropped": {}, "missed": {}}
        for r in self.reports:
            for key in out:
                for link, count in r.get(key, {}).items():
                    out[key][link] = out[key].get(link, 0) + count
        return out

    def to_pandas(self):
        import pandas as pd

        rec, n = self.record, self.dof
        lat = self.measurement.latency
        data = {"cycle": np.arange(self.cycles), "time": rec.times, "latency": lat,
                "period": np.append(np.diff(rec.sent) * 1e-9, np.nan)}
        for j in range(n):
            data[f"tau{j + 1}"] = rec.torques[:, j]
        for j in range(n):
            data[f"q{j + 1}"] = rec.states[:, j]
        return pd.DataFrame(data)

    def summary(self) -> dict:
        return {"form": self.form, "arm": self.arm_label, "dof": self.dof, "nodes": self.nodes,
                "transport": self.transport,
                "clock": self.clock, "cycles": self.cycles, "ts": self.ts,
                "node_pids": [r["pid"] for r in self.reports],
                "max_deviation": self.max_deviation, "deadline_misses": self.record.misses,
                "skipped_ticks": self.record.skipped, "overruns": self.record.overruns, "refused": self.refused,
                "lost": self.losses,
                **self.measurement.summary()}

    def to_dict(self) -> dict:
        return {**self.summary(), "messages": self.messages, "measurement": self.measurement.to_dict()}


def resolve_arm(arm) -> tuple[PlanarArm | Chain, int | Chain]:
    """(the arm the plant simulates, the key its generated C is built for)."""
    if isinstance(arm, Chain):
        return arm.check_serial("the agent runtime"), arm
    if isinstance(arm, PlanarArm):
        return arm, arm.dof
    arm = default_arm(arm)
    return arm, arm.dof


def check_run_options(form: str, transport: str, clock: str, ts: float, cycles: int | None,
                      duration: float | None) -> int | None:
    if form not in RUN_FORMS:
        raise InvalidInputError(f"form {form!r} is not run; choose from {', '.join(RUN_FORMS)}")
    if transport not in TRANSPORTS:
        raise InvalidInputError(f"unknown transport {transport!r}; choose from {', '.join(TRANSPORTS)}")
    if clock not in CLOCKS:
        raise InvalidInputError(f"unknown clock {clock!r}; choose from {', '.join(CLOCKS)}")
    if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
        raise InvalidInputError(f"T_s must be a positive number of seconds, got {ts!r}")
    if cycles is not None and duration is not None:
        raise InvalidInputError("give cycles or duration, not both")
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise InvalidInputError(f"duration must be positive, got {duration!r}")
        cycles = max(1, int(round(duration / ts)))
    if cycles is None:
        cycles = 100
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 1 <= cycles <= 10_000_000:
        raise InvalidInputError(f"cycles must be an integer from 1 to 10000000, got {cycles!r}")
    return cycles


def node_configs(plan, work, lib: ControllerLibrary, params: bytes, kp, kv) -> list[dict]:
    programs = node_programs(plan, work, lib)
    links_in = {j: [] for j in range(1, plan.dof + 1)}
    links_out = {j: [] for j in range(1, plan.dof + 1)}
    for m in plan.messages:
        name = link_name(m.node, m.dest)
        if name not in links_out[m.node]:
            links_out[m.node].append(name)
            links_in[m.dest].append(name)
    return [{"library": str(lib.path), "cdef": lib.cdef, "params": params.hex(),
             "gains": {"kp": [float(v) for v in kp], "kv": [float(v) for v in kv]}, "actions": programs[j - 1],
             "incoming": links_in[j], "outgoing": links_out[j], "sample_names": sample_names(j)}
            for j in range(1, plan.dof + 1)]


def parameter_bytes(lib: ControllerLibrary, arm) -> bytes:
    """``opc_arm_params`` of `arm` as bytes (what every node copies into its own struct)."""
    if isinstance(arm, Chain):
        from ..simulation.chain import _parameters  # the simulation's filling of a chain's struct

        params = _parameters(lib, arm)
    else:
        params = lib.ffi.new("opc_arm_params *", {"m": [float(v) for v in arm.masses],
                                                  "l": [float(v) for v in arm.lengths], "g": float(arm.gravity)})
    return bytes(lib.ffi.buffer(params))


def reference_torques(lib: ControllerLibrary, form: str, params: bytes, kp, kv, samples: np.ndarray) -> np.ndarray:
    """The one-process generated C of `form` on every cycle's samples (cycles, 5, N)."""
    ffi, c = lib.ffi, lib.lib
    n = lib.dof
    p = ffi.new("opc_arm_params *")
    ffi.memmove(p, params, len(params))
    k = ffi.new("opc_gains *", {"kp": [float(v) for v in kp], "kv": [float(v) for v in kv]})
    tau = ffi.new("double[]", n)
    out = np.zeros((len(samples), n))
    if form == "recursive":
        state = ffi.new("opc_joint_state[]", n)
        for row, s in enumerate(samples):
            for j in range(n):
                st = state[j]
                st.q, st.qd, st.q_des, st.qd_des, st.qdd_des = (float(v) for v in s[:, j])
            c.opc_recursive_control(p, k, state, tau)
            out[row] = ffi.unpack(tau, n)
        return out
    inputs = ffi.new("opc_inputs *")
    joints = [getattr(c, f"opc_joint_{i}_control") for i in range(1, n + 1)]
    for row, s in enumerate(samples):
        for stem, values in zip(("q", "qd", "q_des", "qd_des", "qdd_des"), s):
            getattr(inputs, stem)[0:n] = [float(v) for v in values]
        if form == "central":
            c.opc_central_control(p, k, inputs, tau)
            out[row] = ffi.unpack(tau, n)
        else:
            out[row] = [f(p, k, inputs) for f in joints]
    return out


@dataclass(frozen=True)
class Prepared:
    """Everything a run of `form` on an arm needs before any process starts."""

    plant_arm: PlanarArm | Chain
    work: object
    plan: object
    lib: ControllerLibrary
    params: bytes
    scenario: object
    configs: list


def prepare(arm, form: str) -> Prepared:
    """Derive, plan, compile (once) and assign `form` on `arm` (see `run_controller`)."""
    from ..simulation.simulate import default_scenario

    if form not in RUN_FORMS:
        raise InvalidInputError(f"form {form!r} is not run; choose from {', '.join(RUN_FORMS)}")
    plant_arm, key = resolve_arm(arm)
    work = workload(plant_arm if isinstance(plant_arm, Chain) else key, control_law=True)
    plan = communication_plan(work, form, control_law=True)
    lib = controller_library(key, form)
    params = parameter_bytes(lib, plant_arm)
    scenario = default_scenario(plant_arm)
    configs = node_configs(plan, work, lib, params, scenario.kp, scenario.kv)
    return Prepared(plant_arm, work, plan, lib, params, scenario, configs)


def calibrate_for(arm, form: str, transport: str = "ipc"):
    """The calibration (`opcount.runtime.calibrate.calibrate`) of `form` on `arm` over `transport`."""
    from .calibrate import calibrate

    p = prepare(arm, form)
    return calibrate(p.plan, p.configs, p.lib, p.params, transport)


def run_controller(arm, form: str = "recursive", transport: str = "ipc", ts: float = 1e-3,
                   cycles: int | None = None, duration: float | None = None, clock: str = "lockstep",
                   timeout: float = 5.0, calibration=None, progress=None, probe=None, agents=None,
                   agent_nodes=None, agent_settings=None) -> RunResult:
    """Run `form` on `arm` (the planar arm's N, a `PlanarArm` or a `Chain`), one process per node.

    Parameters
    ----------
    transport : {"ipc", "tcp"}
        ZeroMQ transport between every pair of processes (tcp: 127.0.0.1, ports chosen free).
    ts : float
        Sampling period T_s (s).
    cycles, duration : int or float, optional
        How long (default 100 cycles).
    clock : {"lockstep", "realtime"}
        See `opcount.runtime.loop`.
    timeout : float
        Deadline of every receive (s).
    calibration : opcount.runtime.calibrate.Calibration or "auto", optional
        Makes `measurement` carry the timing model's prediction beside what was measured;
        ``"auto"`` calibrates first (`opcount.runtime.calibrate.calibrate`).
    progress : callable, optional
        Wraps the cycles (a progress bar).
    probe : callable, optional
        ``probe(nodes)`` once every node is ready (tests look at the process table there).
    agents : opcount.runtime.agents.AgentPrograms, optional
        Run these generated C agent programs (`opcount.runtime.agents.build_agents` of the same arm
        and form) instead of the Python-hosted nodes: same wire, supervisor, plant and checks.
    agent_nodes : set of int, optional
        With `agents`: only these nodes run as C agents, the others as Python-hosted nodes.
    agent_settings : dict, optional
        With `agents`: node (or ``"all"``) -> extra settings of its configuration
        (`opcount.runtime.agents.FAULT_SETTINGS`: ``misses``, ``deadline``, ``drop``).
    """
    cycles = check_run_options(form, transport, clock, ts, cycles, duration)
    p = prepare(arm, form)
    plant_arm, work, plan, lib, params, scenario, configs = (p.plant_arm, p.work, p.plan, p.lib, p.params,
                                                              p.scenario, p.configs)
    if isinstance(plant_arm, Chain):
        from ..simulation.chain import make_chain_plant

        plant = make_chain_plant(plant_arm)
    else:
        from ..simulation.plant import make_plant

        plant = make_plant(plant_arm)
    loop = lockstep if clock == "lockstep" else realtime

    def body(nodes):
        return loop(nodes, plant, scenario.initial_state(), scenario.trajectory, float(ts), cycles, progress)

    if calibration == "auto":
        from .calibrate import calibrate

        calibration = calibrate(plan, configs, lib, params, transport)
    launch, kind = None, "python"
    if agents is not None:
        from .agents import AgentPrograms, agent_launcher

        if not isinstance(agents, AgentPrograms):
            raise InvalidInputError(f"agents must be AgentPrograms (build_agents), got {type(agents).__name__}")
        if agents.form != form or len(agents.programs) != plan.dof:
            raise InvalidInputError(f"the agents run {agents.form!r} on {len(agents.programs)} nodes, "
                                    f"this run is {form!r} on {plan.dof}")
        if agent_nodes is not None:
            agent_nodes = set(agent_nodes)
            if not agent_nodes or not agent_nodes <= set(range(1, plan.dof + 1)):
                raise InvalidInputError(f"agent_nodes must be nodes among 1..{plan.dof}, got {sorted(agent_nodes)}")
        launch = agent_launcher(agents, float(ts), agent_nodes, agent_settings)
        kind = "c" if agent_nodes is None or len(agent_nodes) == plan.dof else \
            "c at " + ", ".join(f"K{j}" for j in sorted(agent_nodes))
    exits: dict = {}
    record, reports, pids = supervise(configs, transport, body, timeout=timeout, probe=probe, exits=exits,
                                      **({"launch": launch} if launch else {}))
    cycles = len(record.sent)  # in real time, ticks at which a cycle was still in flight sampled nothing
    reference = reference_torques(lib, form, params, scenario.kp, scenario.kv, record.samples) \
        if clock == "lockstep" else None
    messages = []
    for ch in plan.channels():
        name = link_name(ch[1], ch[2])
        messages.append({"link": name, "plan_per_cycle": plan.messages_on(ch),
                         "plan_scalars_per_cycle": plan.scalars_on(ch),
                         "sent": reports[ch[1] - 1]["sent"].get(name, 0),
                         "received": reports[ch[2] - 1]["received"].get(name, 0)})
    label = work.name
    measurement = measure(plan, configs, record, reports, calibration)
    return RunResult(form, transport, clock, plan.dof, cycles, float(ts), label, record, reports, reference,
                     messages, measurement, pids, kind, exits)
