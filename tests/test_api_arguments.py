"""The Python API refuses bad arguments with one `InvalidInputError` naming the argument.

Every public function and constructor of the API (`opcount.__init__`'s names, the modules the
README documents) is called with arguments a user could plausibly pass by mistake: None, text
where a number belongs (``mul_cost="4"``), a list where a name belongs, NaN, infinity, numbers
too large, the wrong object. Each must raise `InvalidInputError` (a `ValueError` and a
`TypeError`), in one line that names the argument, never a raw `TypeError`, `AttributeError`,
`OverflowError` or `LinAlgError`, and never return a result. Finite inputs whose products
overflow a float are refused too, never answered with NaN or infinite torques.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import opcount
from opcount import InvalidInputError
from opcount.analysis.analyze import AnalysisResult, ModelInfo
from opcount.analysis.costfit import FitComparison, ModelFit
from opcount.codegen.build import ControlInputs, Gains, load_folder, load_generated
from opcount.codegen.chain import generate_chain
from opcount.codegen.perjoint import generate
from opcount.codegen.recursive import generate_recursive
from opcount.counting.forms import program_counts
from opcount.counting.ops import ControllerCount, OpCount
from opcount.counting.recursive import recursive_scheme, recursive_scheme_of
from opcount.distributed.communication import communication_plan, run_plan
from opcount.distributed.loadbalance import balance
from opcount.distributed.schedules import compare_timing, timing_sweep
from opcount.distributed.timing import TimingModel, time_form, time_plan
from opcount.distributed.workload import chain_workload, planar_workload, workload
from opcount.dynamics.evaluate import bias_torques, control_torques, mass_matrix
from opcount.plots.simulation import sweep_figure, tracking_figure
from opcount.plots.sweep import figure_counts, figure_eta, save_figure
from opcount.plots.timing import timing_figure
from opcount.report import Report, build_report, write_report
from opcount.simulation.simulate import Timing, default_scenario, simulate, sweep_time_per_unit
from opcount.simulation.trajectory import SinusoidalTrajectory, default_trajectory

NAN, INF = math.nan, math.inf
ARM = opcount.PlanarArm([10, 10, 10], [5, 6, 5])
CHAIN = opcount.family_chain("spatial", 2)
J1 = opcount.Joint("j1", "R")
Z3, Z2 = [0.0] * 3, [0.0] * 2
RESULT = opcount.analyze(2)
C1 = RESULT.controllers[0]


def _scenario():
    return default_scenario(duration=0.01)


def _sweep():
    return opcount.sweep([2, 3, 4], "tree")


def _fit():
    return opcount.fit_models([1, 2, 3], [1, 2, 3], degree=1)


P = pytest.param
A = opcount.analyze

CASES = [
    # analyze
    *(P("dof", lambda v=v: A(v), id=f"analyze-dof-{v!r}") for v in (None, "3", 3.0, [3], 0, 201, True)),
    *(P("form", lambda v=v: A(3, form=v), id=f"analyze-form-{v!r}") for v in (None, ["tree"], "bogus", 3)),
    *(P("add_cost", lambda v=v: A(3, add_cost=v), id=f"analyze-add_cost-{v!r}")
      for v in (None, "1", -1, NAN, INF, 1e200, [1], True)),
    *(P("mul_cost", lambda v=v: A(3, mul_cost=v), id=f"analyze-mul_cost-{v!r}") for v in ("4", None, NAN, 1e13)),
    *(P("control_law", lambda v=v: A(3, control_law=v), id=f"analyze-control_law-{v!r}") for v in ("yes", None, 2)),
    P("numeric_inertia", lambda: A(CHAIN, numeric_inertia="yes"), id="analyze-numeric_inertia"),
    P("symbolic_geometry", lambda: A(CHAIN, symbolic_geometry="no"), id="analyze-symbolic_geometry"),
    *(P("snap", lambda v=v: A(CHAIN, snap=v), id=f"analyze-snap-{v!r}") for v in ("x", NAN, -1, None)),
    *(P("form", lambda v=v: A(CHAIN, form=v), id=f"analyze-chain-form-{v!r}") for v in (None, "paper", ["tree"])),
    # PlanarArm, default_arm, load_params
    *(P("masses", lambda v=v: opcount.PlanarArm(v, [1, 1, 1]), id=f"arm-masses-{v!r}")
      for v in (None, "abc", [None, 1, 1], [NAN, 1, 1], [-1, 1, 1], 5, {"a": 1}, ["10", 1, 1])),
    *(P("lengths", lambda v=v: opcount.PlanarArm([1, 1, 1], v), id=f"arm-lengths-{v!r}")
      for v in (None, [1, 1], [1, "x", 1], [1, INF, 1])),
    *(P("gravity", lambda v=v: opcount.PlanarArm([1, 1, 1], [1, 1, 1], v), id=f"arm-gravity-{v!r}")
      for v in (NAN, None, "9.81", [9.81], 1e400, complex(1, 1))),
    *(P("dof", lambda v=v: opcount.default_arm(v), id=f"default_arm-{v!r}") for v in (None, "3", 0, 2.5)),
    *(P("path", lambda v=v: opcount.load_params(v), id=f"load_params-{v!r}") for v in (None, 3, ["a.toml"])),
    # Joint and Chain
    *(P("name", lambda v=v: opcount.Joint(v, "R"), id=f"joint-name-{v!r}") for v in (None, ["j"], 3)),
    *(P("kind", lambda v=v: opcount.Joint("j", v), id=f"joint-kind-{v!r}") for v in (None, ["R"], "X")),
    *(P("axis", lambda v=v: opcount.Joint("j", "R", axis=v), id=f"joint-axis-{v!r}")
      for v in ([0, 0, 0], None, [NAN, 0, 1], [1e200, 0, 0], [1, 0], ["0", "0", "1"])),
    *(P("rotation", lambda v=v: opcount.Joint("j", "R", rotation=v), id=f"joint-rotation-{v!r}") for v in (None, "x")),
    *(P("translation", lambda v=v: opcount.Joint("j", "R", translation=v), id=f"joint-translation-{v!r}")
      for v in (None, [1e400, 0, 0], [0, 0])),
    *(P("mass", lambda v=v: opcount.Joint("j", "R", mass=v), id=f"joint-mass-{v!r}")
      for v in (-1, NAN, None, "1", [1])),
    *(P("com", lambda v=v: opcount.Joint("j", "R", com=v), id=f"joint-com-{v!r}") for v in (None, [0, 0])),
    P("inertia", lambda: opcount.Joint("j", "R", inertia=[[1, 0, 0], [0, 1, 0]]), id="joint-inertia-shape"),
    *(P("viscous", lambda v=v: opcount.Joint("j", "R", viscous=v), id=f"joint-viscous-{v!r}") for v in (-1, "a", None)),
    P("coulomb", lambda: opcount.Joint("j", "R", coulomb=NAN), id="joint-coulomb-nan"),
    P("armature", lambda: opcount.Joint("j", "R", armature=-2), id="joint-armature-negative"),
    *(P("joints", lambda v=v: opcount.Chain(v), id=f"chain-joints-{v!r}") for v in (None, [], [1, 2], "abc", J1)),
    *(P("gravity", lambda v=v: opcount.Chain((J1,), gravity=v), id=f"chain-gravity-{v!r}")
      for v in ([NAN, 0, 0], None, [0, 0], "g")),
    *(P("name", lambda v=v: opcount.Chain((J1,), name=v), id=f"chain-name-{v!r}") for v in (None, ["a"], 3)),
    *(P("notes", lambda v=v: opcount.Chain((J1,), notes=v), id=f"chain-notes-{v!r}") for v in ("abc", None, 3, [1])),
    # model loaders and families (arguments only; file contents are tested elsewhere)
    *(P("name", lambda v=v: opcount.family_chain(v, 3), id=f"family-name-{v!r}") for v in (None, ["spatial"], "x")),
    *(P("n", lambda v=v: opcount.family_chain("spatial", v), id=f"family-n-{v!r}") for v in (None, "3", 0, 2.0)),
    *(P("path", lambda v=v: opcount.chain_from_urdf(v), id=f"urdf-path-{v!r}") for v in (None, 3, "")),
    P("tip", lambda: opcount.chain_from_urdf("robot.urdf", tip=["tool0"]), id="urdf-tip-list"),
    P("base", lambda: opcount.chain_from_urdf("robot.urdf", base=3), id="urdf-base-int"),
    P("friction", lambda: opcount.chain_from_urdf("robot.urdf", friction="no"), id="urdf-friction-text"),
    P("rows", lambda: opcount.chain_from_dh(None), id="dh-rows-none"),
    P("convention", lambda: opcount.chain_from_dh([{"type": "R"}], convention=["modified"]), id="dh-convention-list"),
    P("name", lambda: opcount.chain_from_dh([{"type": "R"}], name=None), id="dh-name-none"),
    # dynamics
    *(P("dof", lambda v=v: opcount.derive_program(v), id=f"derive_program-dof-{v!r}") for v in (None, "3", 0)),
    *(P("variant", lambda v=v: opcount.derive_program(3, v), id=f"derive_program-variant-{v!r}")
      for v in (None, ["correct"], "x")),
    P("control_law", lambda: opcount.derive_program(3, control_law="x"), id="derive_program-control_law"),
    *(P("arm", lambda v=v: opcount.inverse_dynamics(v, Z3, Z3, Z3), id=f"inverse_dynamics-arm-{v!r}")
      for v in (None, 3, "arm", [1, 2])),
    *(P("q", lambda v=v: opcount.inverse_dynamics(ARM, v, Z3, Z3), id=f"inverse_dynamics-q-{v!r}")
      for v in (None, [1, 2], "abc", [NAN] * 3, [1e400] * 3)),
    P("qd", lambda: opcount.inverse_dynamics(ARM, Z3, None, Z3), id="inverse_dynamics-qd-none"),
    P("qdd", lambda: opcount.inverse_dynamics(ARM, Z3, Z3, [1, 2, "x"]), id="inverse_dynamics-qdd-text"),
    *(P("form", lambda v=v: opcount.inverse_dynamics(ARM, Z3, Z3, Z3, form=v), id=f"inverse_dynamics-form-{v!r}")
      for v in (None, ["tree"], "x")),
    *(P("gravity", lambda v=v: opcount.inverse_dynamics(ARM, Z3, Z3, Z3, gravity=v), id=f"inverse_dynamics-g-{v!r}")
      for v in (NAN, "9.81", [1], INF)),
    P("form", lambda: opcount.inverse_dynamics(CHAIN, Z2, Z2, Z2, form="paper"), id="inverse_dynamics-chain-form"),
    *(P("chain", lambda v=v: opcount.chain_inverse_dynamics(v, Z2, Z2, Z2), id=f"chain_inverse_dynamics-{v!r}")
      for v in (None, 3)),
    P("q", lambda: opcount.chain_inverse_dynamics(CHAIN, None, Z2, Z2), id="chain_inverse_dynamics-q-none"),
    P("numeric_inertia", lambda: opcount.chain_inverse_dynamics(CHAIN, Z2, Z2, Z2, numeric_inertia="x"),
      id="chain_inverse_dynamics-numeric_inertia"),
    *(P("chain", lambda v=v: opcount.derive_chain(v), id=f"derive_chain-{v!r}") for v in (None, [1], 3)),
    *(P("control_law", lambda v=v: opcount.derive_chain(CHAIN, control_law=v), id=f"derive_chain-cl-{v!r}")
      for v in ("x", None)),
    P("symbolic_geometry", lambda: opcount.derive_chain(CHAIN, symbolic_geometry="x"), id="derive_chain-sg"),
    P("snap", lambda: opcount.derive_chain(CHAIN, snap=NAN), id="derive_chain-snap-nan"),
    P("arm", lambda: control_torques(None, *[Z3] * 7), id="control_torques-arm"),
    P("kp", lambda: control_torques(ARM, *[Z3] * 5, None, Z3), id="control_torques-kp"),
    P("arm", lambda: mass_matrix(None, Z3), id="mass_matrix-arm"),
    P("q", lambda: mass_matrix(ARM, None), id="mass_matrix-q"),
    P("arm", lambda: bias_torques(3, Z3, Z3), id="bias_torques-arm"),
    # counts and result classes
    *(P("adds", lambda v=v: OpCount(v), id=f"OpCount-adds-{v!r}") for v in ("a", None, -1, 1.5, NAN, True, [1])),
    P("mults", lambda: OpCount(1, "b"), id="OpCount-mults"),
    P("divs", lambda: OpCount(1, 2, None), id="OpCount-divs"),
    P("OpCount", lambda: OpCount(1) + 3, id="OpCount-add-int"),
    *(P("k", lambda v=v: OpCount(1) * v, id=f"OpCount-mul-{v!r}") for v in ("a", 1.5, -1)),
    P("add_cost", lambda: OpCount(1).cost(add_cost="1"), id="OpCount-cost-add_cost"),
    P("mul_cost", lambda: OpCount(1).cost(mul_cost=None), id="OpCount-cost-mul_cost"),
    P("label", lambda: ControllerCount(None, OpCount(1), 0), id="ControllerCount-label"),
    P("ops", lambda: ControllerCount("1", None, 0), id="ControllerCount-ops"),
    P("trig", lambda: ControllerCount("1", OpCount(1), "x"), id="ControllerCount-trig"),
    P("sign", lambda: ControllerCount("1", OpCount(1), 0, -1), id="ControllerCount-sign"),
    P("dof", lambda: AnalysisResult(None, "tree", 1, 4, (C1,), C1), id="AnalysisResult-dof"),
    P("form", lambda: AnalysisResult(2, None, 1, 4, (C1,), C1), id="AnalysisResult-form"),
    P("add_cost", lambda: AnalysisResult(2, "tree", "x", 4, (C1,), C1), id="AnalysisResult-add_cost"),
    P("mul_cost", lambda: AnalysisResult(2, "tree", 1, None, (C1,), C1), id="AnalysisResult-mul_cost"),
    *(P("controllers", lambda v=v: AnalysisResult(2, "tree", 1, 4, v, C1), id=f"AnalysisResult-controllers-{v!r}")
      for v in (None, [1, 2], ())),
    P("shared_central", lambda: AnalysisResult(2, "tree", 1, 4, (C1,), None), id="AnalysisResult-shared_central"),
    P("control_law", lambda: AnalysisResult(2, "tree", 1, 4, (C1,), C1, "x"), id="AnalysisResult-control_law"),
    P("notes", lambda: AnalysisResult(2, "tree", 1, 4, (C1,), C1, False, None), id="AnalysisResult-notes"),
    P("model", lambda: AnalysisResult(2, "tree", 1, 4, (C1,), C1, False, (), "x"), id="AnalysisResult-model"),
    P("kind", lambda: ModelInfo("arm", 2, kind="robot"), id="ModelInfo-kind"),
    P("dofs", lambda: opcount.SweepResult(None, ("tree",), 1, 4, False, (RESULT,)), id="SweepResult-dofs"),
    P("results", lambda: opcount.SweepResult((2,), ("tree",), 1, 4, False, None), id="SweepResult-results"),
    P("results", lambda: opcount.SweepResult((2,), ("tree",), 1, 4, False, (1,)), id="SweepResult-results-int"),
    P("params", lambda: ModelFit("p", "polynomial", "n_arith", ("a",), ("a0",), "m", (1,), 1.0, False),
      id="ModelFit-params"),
    P("exact_interpolation", lambda: ModelFit("p", "polynomial", "n_arith", (1.0,), ("a0",), "m", (1,), 1.0, "x"),
      id="ModelFit-exact_interpolation"),
    P("models", lambda: FitComparison("tree", "n_arith", (1,), (1,), (), (), (None,)), id="FitComparison-models"),
    # sweeps and fits
    *(P("dofs", lambda v=v: opcount.sweep(v), id=f"sweep-dofs-{v!r}") for v in (None, 3, [None], "6..2", [0], b"2..3")),
    *(P("forms", lambda v=v: opcount.sweep([2], v), id=f"sweep-forms-{v!r}")
      for v in (None, [None], "x", [["tree"]], 3)),
    P("add_cost", lambda: opcount.sweep([2], add_cost="1"), id="sweep-add_cost"),
    P("mul_cost", lambda: opcount.sweep([2], mul_cost=NAN), id="sweep-mul_cost"),
    P("control_law", lambda: opcount.sweep([2], control_law="x"), id="sweep-control_law"),
    P("progress", lambda: opcount.sweep([2], progress=3), id="sweep-progress"),
    *(P("family", lambda v=v: opcount.sweep([2], "cse", family=v), id=f"sweep-family-{v!r}")
      for v in (["spatial"], 3, "x")),
    P("symbolic_geometry", lambda: opcount.sweep([2], "cse", family="spatial", symbolic_geometry="x"),
      id="sweep-symbolic_geometry"),
    *(P("text", lambda v=v: opcount.parse_dof_range(v), id=f"parse_dof_range-{v!r}") for v in (None, 3, ["2..6"])),
    *(P("dofs", lambda v=v: opcount.fit_models(v, [1, 2, 3]), id=f"fit_models-dofs-{v!r}")
      for v in (None, 3, [1.5, 2, 3])),
    *(P("values", lambda v=v: opcount.fit_models([1, 2, 3], v), id=f"fit_models-values-{v!r}")
      for v in (None, [1, "a", 3], [NAN, 1, 2], [1e301, 1, 2])),
    *(P("degree", lambda v=v: opcount.fit_models([1, 2, 3], [1, 2, 3], degree=v), id=f"fit_models-degree-{v!r}")
      for v in ("x", -1, 2.0, None)),
    P("holdout_dofs", lambda: opcount.fit_models([1, 2, 3], [1, 2, 3], None, [1]), id="fit_models-holdout_dofs"),
    P("holdout_values", lambda: opcount.fit_models([1, 2, 3], [1, 2, 3], [4], None), id="fit_models-holdout_values"),
    P("quantity", lambda: opcount.fit_models([1, 2, 3], [1, 2, 3], degree=1, quantity=3), id="fit_models-quantity"),
    P("label", lambda: opcount.fit_models([1, 2, 3], [1, 2, 3], degree=1, label=None), id="fit_models-label"),
    P("result", lambda: opcount.fit_sweep(None, "tree"), id="fit_sweep-result"),
    P("form", lambda: opcount.fit_sweep(_sweep(), None), id="fit_sweep-form"),
    P("quantity", lambda: opcount.fit_sweep(_sweep(), "tree", None), id="fit_sweep-quantity"),
    P("fit_dofs", lambda: opcount.fit_sweep(_sweep(), "tree", fit_dofs=3, degree=1), id="fit_sweep-fit_dofs"),
    P("holdout_dofs", lambda: opcount.fit_sweep(_sweep(), "tree", holdout_dofs=[[1]], degree=1),
      id="fit_sweep-holdout_dofs"),
    P("degree", lambda: opcount.fit_sweep(_sweep(), "tree", degree="1"), id="fit_sweep-degree"),
    # the timing model and the distributed stage
    *(P("time_per_unit", lambda v=v: TimingModel(time_per_unit=v), id=f"TimingModel-time_per_unit-{v!r}")
      for v in (1e200, "1", None, NAN, -1, [1])),
    P("hop_latency", lambda: TimingModel(hop_latency=NAN), id="TimingModel-hop_latency"),
    P("per_scalar", lambda: TimingModel(per_scalar="x"), id="TimingModel-per_scalar"),
    P("mul_cost", lambda: TimingModel(mul_cost="4"), id="TimingModel-mul_cost"),
    P("add_cost", lambda: TimingModel(add_cost=None), id="TimingModel-add_cost"),
    *(P("arm", lambda v=v: time_form(v, "cse"), id=f"time_form-arm-{v!r}") for v in (None, "3", 0, 3.0)),
    *(P("form", lambda v=v: time_form(3, v), id=f"time_form-form-{v!r}") for v in (None, "x", ["cse"])),
    *(P("model", lambda v=v: time_form(3, "cse", v), id=f"time_form-model-{v!r}") for v in ("x", 3)),
    *(P("topology", lambda v=v: time_form(3, "cse", topology=v), id=f"time_form-topology-{v!r}")
      for v in (None, "x", ["chain"])),
    P("control_law", lambda: time_form(3, "cse", control_law="x"), id="time_form-control_law"),
    P("plan", lambda: time_plan(None, TimingModel()), id="time_plan-plan"),
    P("model", lambda: time_plan(communication_plan(2, "cse"), None), id="time_plan-model"),
    P("arm", lambda: communication_plan(None, "cse"), id="communication_plan-arm"),
    P("form", lambda: communication_plan(3, None), id="communication_plan-form"),
    P("topology", lambda: communication_plan(3, "cse", 3), id="communication_plan-topology"),
    P("model", lambda: compare_timing(3, "x"), id="compare_timing-model"),
    P("arm", lambda: compare_timing(None), id="compare_timing-arm"),
    P("time_limit", lambda: compare_timing(2, time_limit=NAN), id="compare_timing-time_limit"),
    P("forms", lambda: compare_timing(2, forms=3), id="compare_timing-forms"),
    *(P("hop_latencies", lambda v=v: timing_sweep(3, v), id=f"timing_sweep-hop_latencies-{v!r}")
      for v in (None, [NAN], [1e200], "abc", 3, [-1])),
    P("model", lambda: balance(3, "x"), id="balance-model"),
    P("arm", lambda: balance(None), id="balance-arm"),
    P("objective", lambda: balance(3, objective="x"), id="balance-objective"),
    P("arm", lambda: workload(None), id="workload-arm-none"),
    P("arm", lambda: workload("x"), id="workload-arm-text"),
    P("dof", lambda: planar_workload(None), id="planar_workload-none"),
    P("dof", lambda: planar_workload([3]), id="planar_workload-list"),
    P("chain", lambda: chain_workload(None), id="chain_workload-none"),
    P("chain", lambda: chain_workload([1]), id="chain_workload-list"),
    P("snap", lambda: chain_workload(CHAIN, snap="x"), id="chain_workload-snap"),
    # the simulation
    *(P("accounting", lambda v=v: Timing(accounting=v), id=f"Timing-accounting-{v!r}") for v in (None, ["paper"], "x")),
    *(P("time_per_unit", lambda v=v: Timing(time_per_unit=v), id=f"Timing-time_per_unit-{v!r}")
      for v in (1e200, "1e-6", None, NAN)),
    *(P("ts", lambda v=v: Timing(ts=v), id=f"Timing-ts-{v!r}") for v in (NAN, "1", 0)),
    P("td", lambda: Timing(td=-1), id="Timing-td"),
    P("add_cost", lambda: Timing(add_cost="1"), id="Timing-add_cost"),
    P("mul_cost", lambda: Timing(mul_cost="4"), id="Timing-mul_cost"),
    P("hop_latency", lambda: Timing(hop_latency=None), id="Timing-hop_latency"),
    *(P("arm", lambda v=v: default_scenario(v), id=f"default_scenario-arm-{v!r}") for v in (3, "arm", [1, 2])),
    *(P("duration", lambda v=v: default_scenario(duration=v), id=f"default_scenario-duration-{v!r}")
      for v in (NAN, "10", None, 0, 1e200)),
    *(P("kp", lambda v=v: default_scenario(kp=v), id=f"default_scenario-kp-{v!r}") for v in ("x", [1, 2], -1, None)),
    P("kv", lambda: default_scenario(kv=[1, 2]), id="default_scenario-kv"),
    P("initial error", lambda: default_scenario(initial_error=1e200), id="default_scenario-initial_error"),
    P("initial rate error", lambda: default_scenario(initial_rate_error="x"), id="default_scenario-initial_rate_error"),
    P("trajectory", lambda: default_scenario(trajectory="x"), id="default_scenario-trajectory"),
    P("pid gains", lambda: default_scenario(pid_gains=3), id="default_scenario-pid_gains"),
    *(P("scenario", lambda v=v: simulate(v), id=f"simulate-scenario-{v!r}") for v in (None, 3)),
    *(P("controllers", lambda v=v: simulate(_scenario(), v), id=f"simulate-controllers-{v!r}")
      for v in (None, [3], ["bogus"], 3, "bogus")),
    P("timing", lambda: simulate(_scenario(), ["pid"], None), id="simulate-timing"),
    *(P("plant step", lambda v=v: simulate(_scenario(), ["pid"], plant_step=v), id=f"simulate-plant_step-{v!r}")
      for v in (NAN, 0, "x", None)),
    *(P("backend", lambda v=v: simulate(_scenario(), ["pid"], backend=v), id=f"simulate-backend-{v!r}")
      for v in (None, "x", ["c"])),
    *(P("divergence_limit", lambda v=v: simulate(_scenario(), ["pid"], divergence_limit=v),
        id=f"simulate-divergence_limit-{v!r}") for v in ("x", NAN, "1", 0)),
    P("progress", lambda: simulate(_scenario(), ["pid"], progress=3), id="simulate-progress"),
    P("comparisons", lambda: simulate(_scenario(), ["pid"], comparisons="x"), id="simulate-comparisons"),
    *(P("values", lambda v=v: sweep_time_per_unit(_scenario(), v, ["pid"]), id=f"sweep_time_per_unit-values-{v!r}")
      for v in (None, [NAN], [1e200], 3, "abc", [None])),
    P("amplitude", lambda: SinusoidalTrajectory(None, [1], [0], [0]), id="SinusoidalTrajectory-amplitude"),
    P("frequency", lambda: SinusoidalTrajectory([1], [NAN], [0], [0]), id="SinusoidalTrajectory-frequency-nan"),
    P("frequency", lambda: SinusoidalTrajectory([1], [-1], [0], [0]), id="SinusoidalTrajectory-frequency-neg"),
    P("phase", lambda: SinusoidalTrajectory([1], [1], None, [0]), id="SinusoidalTrajectory-phase"),
    P("offset", lambda: SinusoidalTrajectory([1], [1], [0], "x"), id="SinusoidalTrajectory-offset"),
    *(P("dof", lambda v=v: default_trajectory(v), id=f"default_trajectory-dof-{v!r}") for v in (None, "3")),
    P("amplitude", lambda: default_trajectory(3, amplitude=1e200), id="default_trajectory-amplitude"),
    # generated C: generation and loading (refused before anything is generated or compiled)
    *(P("dof", lambda v=v: generate(v), id=f"generate-dof-{v!r}") for v in (None, "3", 0)),
    *(P("form", lambda v=v: generate(3, v), id=f"generate-form-{v!r}") for v in (None, "x", ["cse"], "tree")),
    P("arm", lambda: generate(3, arm="x"), id="generate-arm"),
    P("bake_params", lambda: generate(3, bake_params="x"), id="generate-bake_params"),
    P("add cost", lambda: generate(3, add_cost="1"), id="generate-add_cost"),
    P("mul cost", lambda: generate(3, mul_cost="4"), id="generate-mul_cost"),
    P("command", lambda: generate(3, command=3), id="generate-command"),
    P("progress", lambda: generate(3, progress=3), id="generate-progress"),
    P("chain", lambda: generate_chain(None), id="generate_chain-chain"),
    *(P("form", lambda v=v: generate_chain(CHAIN, v), id=f"generate_chain-form-{v!r}") for v in (None, "x", ["cse"])),
    P("numeric_inertia", lambda: generate_chain(CHAIN, numeric_inertia="x"), id="generate_chain-numeric_inertia"),
    P("snap", lambda: generate_chain(CHAIN, snap=NAN), id="generate_chain-snap"),
    P("mul cost", lambda: generate_chain(CHAIN, mul_cost="4"), id="generate_chain-mul_cost"),
    P("command", lambda: generate_chain(CHAIN, command=["x"]), id="generate_chain-command"),
    P("source", lambda: generate_chain(CHAIN, source=3), id="generate_chain-source"),
    *(P("dof", lambda v=v: generate_recursive(v), id=f"generate_recursive-dof-{v!r}") for v in (None, "3")),
    P("add cost", lambda: generate_recursive(3, add_cost="1"), id="generate_recursive-add_cost"),
    *(P("folder", lambda v=v: load_folder(v), id=f"load_folder-folder-{v!r}") for v in (None, 3, "", ["x"], "/")),
    P("code", lambda: load_generated(None), id="load_generated-code-none"),
    P("code", lambda: load_generated("x"), id="load_generated-code-text"),
    P("cc", lambda: load_generated(generate(1), cc=3), id="load_generated-cc"),
    P("extra", lambda: load_generated(generate(1), extra="-O2"), id="load_generated-extra"),
    P("part", lambda: load_generated(generate(1), part="x"), id="load_generated-part"),
    *(P("kp", lambda v=v: Gains(v, [1, 1]), id=f"Gains-kp-{v!r}") for v in (None, "x", [1, NAN])),
    P("kv", lambda: Gains([1, 1], None), id="Gains-kv"),
    P("arm", lambda: _compiled().inverse_dynamics(None, Z2, Z2, Z2), id="CompiledArm-inverse_dynamics-arm"),
    P("q", lambda: _compiled().inverse_dynamics(ARM2, Z3, Z2, Z2), id="CompiledArm-inverse_dynamics-q"),
    P("gains", lambda: _compiled().central_control(ARM2, None, ControlInputs(Z2, Z2, Z2, Z2, Z2)),
      id="CompiledArm-central_control-gains"),
    P("inputs", lambda: _compiled().central_control(ARM2, Gains(Z2, Z2), "x"), id="CompiledArm-central_control-inputs"),
    P("joint", lambda: _compiled().joint_control(3, ARM2, Gains(Z2, Z2), ControlInputs(Z2, Z2, Z2, Z2, Z2)),
      id="CompiledArm-joint_control-joint"),
    P("q", lambda: ControlInputs(None, [0], [0], [0], [0]), id="ControlInputs-q"),
    P("qd", lambda: ControlInputs([0], "x", [0], [0], [0]), id="ControlInputs-qd"),
    P("qdd_des", lambda: ControlInputs([0], [0], [0], [0], [NAN]), id="ControlInputs-qdd_des"),
    # the recursive split and the report
    P("program", lambda: recursive_scheme_of(None), id="recursive_scheme_of-program"),
    P("control_law", lambda: recursive_scheme_of(opcount.derive_program(2), control_law="x"),
      id="recursive_scheme_of-control_law"),
    *(P("dof", lambda v=v: build_report(v), id=f"build_report-dof-{v!r}") for v in (None, "3", 0, 3.0)),
    P("progress", lambda: build_report(3, progress=3), id="build_report-progress"),
    *(P("report", lambda v=v: write_report(v, "never-written"), id=f"write_report-report-{v!r}") for v in (None, "x")),
    *(P("fmt", lambda v=v: write_report(Report(3, "t", (), ()), "never-written", fmt=v), id=f"write_report-fmt-{v!r}")
      for v in ("x", None)),
    P("out", lambda: write_report(Report(3, "t", (), ()), None), id="write_report-out"),
    P("force", lambda: write_report(Report(3, "t", (), ()), "never-written", force="yes"), id="write_report-force"),
    P("dof", lambda: recursive_scheme([3]), id="recursive_scheme-dof-list"),
    P("program", lambda: program_counts(None, "cse"), id="program_counts-program"),
    P("plan", lambda: run_plan(None, ARM, Z3, Z3, Z3), id="run_plan-plan"),
    P("q", lambda: run_plan(communication_plan(3, "cse"), ARM, None, Z3, Z3), id="run_plan-q"),
    # figures
    P("result", lambda: figure_counts(None), id="figure_counts-result"),
    P("fits", lambda: figure_counts(_sweep(), fits=3), id="figure_counts-fits"),
    P("log", lambda: figure_counts(_sweep(), log="x"), id="figure_counts-log"),
    P("quantity", lambda: figure_counts(_sweep(), quantities=["x"]), id="figure_counts-quantities"),
    P("result", lambda: figure_eta(None), id="figure_eta-result"),
    P("fig", lambda: save_figure(None, "never-written.png"), id="save_figure-fig"),
    P("result", lambda: tracking_figure(None), id="tracking_figure-result"),
    P("sweep", lambda: sweep_figure(None), id="sweep_figure-sweep"),
    P("sweep", lambda: timing_figure(None), id="timing_figure-sweep"),
]


def names_argument(message: str, name: str) -> bool:
    """The message names `name`: as written (``mul_cost``) or in words (``mul cost``)."""
    low = message.lower()
    return name.lower() in low or name.replace("_", " ").lower() in low


def test_at_least_a_hundred_cases():
    assert len(CASES) >= 100


@pytest.mark.parametrize(("argument", "call"), CASES)
def test_bad_argument_is_one_line_naming_it(argument, call):
    with pytest.raises(InvalidInputError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message and message.strip() == message and message
    assert names_argument(message, argument), f"{message!r} does not name {argument!r}"


def test_invalid_input_is_a_value_error_and_a_type_error():
    assert issubclass(InvalidInputError, ValueError) and issubclass(InvalidInputError, TypeError)
    with pytest.raises(TypeError, match="mul_cost must be a finite number >= 0, got '4'"):
        from opcount.arguments import real

        real("mul_cost", "4", minimum=0)
    with pytest.raises(TypeError, match="mul cost must be a number"):
        opcount.analyze(3, mul_cost="4")
    with pytest.raises(ValueError, match="gravity"):
        opcount.PlanarArm([1], [1], NAN)


HUGE = opcount.PlanarArm([1e200] * 3, [1e200] * 3)
HUGE2, ARM2 = opcount.PlanarArm([1e200] * 2, [1e200] * 2), opcount.PlanarArm([10, 10], [5, 6])
_LIBRARY: list = []


def _compiled():
    """The generated 2R controllers, compiled once for the overflow cases (gcc)."""
    if not _LIBRARY:
        _LIBRARY.append(load_generated(generate(2)))
    return _LIBRARY[0]

OVERFLOWS = [
    P(lambda: opcount.inverse_dynamics(HUGE, Z3, Z3, Z3), id="inverse_dynamics-huge-arm"),
    P(lambda: opcount.inverse_dynamics(ARM, Z3, [1e200] * 3, Z3), id="inverse_dynamics-huge-rates"),
    P(lambda: opcount.inverse_dynamics(ARM, Z3, Z3, Z3, gravity=1e308), id="inverse_dynamics-huge-gravity"),
    P(lambda: opcount.inverse_dynamics(ARM, Z3, Z3, [1e307] * 3, form="cse"), id="inverse_dynamics-huge-qdd"),
    P(lambda: mass_matrix(HUGE, Z3), id="mass_matrix-huge-arm"),
    P(lambda: bias_torques(ARM, Z3, [1e200] * 3), id="bias_torques-huge-rates"),
    P(lambda: control_torques(ARM, Z3, Z3, [1e10] * 3, Z3, Z3, [1e300] * 3, Z3), id="control_torques-huge-gains"),
    P(lambda: opcount.chain_inverse_dynamics(CHAIN, Z2, [1e200] * 2, Z2), id="chain_inverse_dynamics-huge-rates"),
    P(lambda: opcount.inverse_dynamics(CHAIN, Z2, [1e200] * 2, Z2), id="chain-inverse_dynamics-huge-rates"),
    P(lambda: _compiled().inverse_dynamics(HUGE2, Z2, Z2, Z2), id="compiled-inverse_dynamics-huge-arm"),
    P(lambda: _compiled().central_control(ARM2, Gains([1e300] * 2, [0, 0]), ControlInputs(Z2, Z2, [1e10] * 2, Z2, Z2)),
      id="compiled-central_control-huge-gains"),
    P(lambda: _compiled().joint_control(1, HUGE2, Gains(Z2, Z2), ControlInputs(Z2, Z2, Z2, Z2, Z2)),
      id="compiled-joint_control-huge-arm"),
]


@pytest.mark.parametrize("call", OVERFLOWS)
def test_finite_inputs_that_overflow_are_refused_not_nan(call):
    with np.errstate(all="ignore"), pytest.raises(InvalidInputError, match="overflow"):
        result = call()
        pytest.fail(f"returned {result!r}")  # never reached: the result would hold NaN or infinity


def test_the_same_sizes_below_overflow_still_answer():
    # the refusal is about the float range, not the size: large but representable torques pass
    tau = opcount.inverse_dynamics(opcount.PlanarArm([1e100] * 3, [1e100] * 3), Z3, Z3, Z3)
    assert np.isfinite(tau).all() and abs(tau[0]) > 1e200
    assert np.isfinite(opcount.inverse_dynamics(ARM, Z3, [1e100] * 3, Z3)).all()


def test_numbers_of_every_numeric_type_still_pass():
    # numpy scalars, Python ints and floats, exact flags 0/1: what callers pass today keeps working
    r = opcount.analyze(np.int64(3), form="paper", add_cost=np.float64(1), mul_cost=4, control_law=0)
    assert [(c.ops.adds, c.ops.mults) for c in r.controllers] == [(64, 104), (50, 78), (14, 22)]
    assert OpCount(np.int64(2), 3).adds == 2 and type(OpCount(np.int64(2)).adds) is int
    assert TimingModel(time_per_unit=np.float64(2e-6)).time_per_unit == 2e-6
    arm = opcount.PlanarArm(np.array([10.0, 10.0]), (5, 6), np.float32(9.81))
    assert arm.masses == (10.0, 10.0)
