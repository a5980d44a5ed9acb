"""What each node process does in one cycle: the Plan projected onto its node, in Plan order.

`node_programs` turns a `opcount.distributed.communication.Plan` into one list of actions per
node (plain JSON, what `opcount.runtime.node` executes)::

    ["sample"]                               take this cycle's sample of the node's joint
    ["recv", task, link, [names]]            wait for the Plan's message `task` on `link` ("2>3")
    ["send", task, link, [names]]            send the Plan's message `task`: these scalars
    ["call", task, fn, [args], ret]          call the generated C function `fn`
    ["actuate", name]                        tau_j is here: send it to the plant

Each node runs its actions in the Plan's (topological) order; sends never block, so this is
deadlock-free: every receive's send comes earlier in the same order. A value is held in the
node's memory under its scalar's name (q2, a1x, n_3, ...); the generated message structs name
their fields after the same scalars, so a struct is filled from memory field by field.

Compute tasks map onto the generated C as follows:

* ``K<i>.fwd`` / ``K<i>.bwd`` (recursive): ``opc_k<i>_forward`` / ``opc_k<i>_backward`` with the
  node's own ``opc_joint_state``, the received ``opc_fwd_<i-1>`` / ``opc_bwd_<i>``, the node's
  ``opc_k<i>_mem`` (kept between the two calls) and the sent struct, read back into memory;
* ``K<i>`` (cse, tree: the per-joint scheme): ``opc_joint_<i>_control`` on an ``opc_inputs``
  filled with every state the node holds (a state it does not hold is NaN: if the C read it,
  the torque would be NaN and the run's check against one process would fail);
* ``central``: ``opc_central_control`` at node 1, all N torques into memory.

A struct field the C reads that the Plan has not brought to the node is an error here, before
anything runs (`PlanMismatch`): the Plan and the generated C are checked against each other.
"""

from __future__ import annotations

import re

from ..distributed.communication import Plan
from ..distributed.workload import Workload
from ..errors import InvalidInputError, OpcountError
from .library import ControllerLibrary

__all__ = ["SAMPLE_STEMS", "PlanMismatch", "link_name", "node_programs", "sample_names"]

#: What a node samples of its joint each cycle, in the order of a SAMPLE payload.
SAMPLE_STEMS = ("q", "qd", "q_des", "qd_des", "qdd_des")

_STEP = re.compile(r"K([1-9][0-9]*)\.(fwd|bwd)")
_JOINT = re.compile(r"K([1-9][0-9]*)")


class PlanMismatch(OpcountError):
    """The Plan does not bring a node what its generated C reads."""


def link_name(src: int, dst: int) -> str:
    return f"{src}>{dst}"


def sample_names(j: int) -> list[str]:
    return [f"{stem}{j}" for stem in SAMPLE_STEMS]


class _Node:
    def __init__(self, j: int) -> None:
        self.j = j
        self.held = set(sample_names(j))
        self.actions: list = [["sample"]]

    def fill(self, lib: ControllerLibrary, ctype: str, names: dict[str, str], required: bool, task: str) -> list:
        """Fill spec [[field, index, name]] of `ctype`: each field from memory name names[field]."""
        spec = []
        for fname, length in lib.struct_fields(ctype):
            if fname == "unused":
                continue
            if length:
                for idx in range(length):
                    name = f"{fname}{idx + 1}"
                    if name in self.held:
                        spec.append([fname, idx, name])
                continue
            name = names.get(fname, fname)
            if name not in self.held:
                if required:
                    raise PlanMismatch(f"{task}: the generated C reads {ctype}.{fname} ({name}), "
                                       f"which the Plan never brings to K{self.j}")
                continue
            spec.append([fname, -1, name])
        return spec

    def read(self, lib: ControllerLibrary, ctype: str) -> list:
        spec = [[f, -1, f] for f, n in lib.struct_fields(ctype) if f != "unused"]
        self.held.update(name for _, _, name in spec)
        return spec


def _call(node: _Node, task, lib: ControllerLibrary, outputs: list[str]) -> list:
    i = node.j
    own = {stem: f"{stem}{i}" for stem in SAMPLE_STEMS}
    step = _STEP.fullmatch(task.name)
    if lib.layout == "recursive":
        if step is None or int(step.group(1)) != i:
            raise PlanMismatch(f"task {task.name!r} on K{i} has no generated recursive step")
        n = lib.dof
        args: list = [["param"], ["gains"], ["fill", "opc_joint_state *", node.fill(lib, "opc_joint_state", own,
                                                                                   True, task.name)]]
        if step.group(2) == "fwd":
            if i > 1:
                args.append(["fill", f"opc_fwd_{i - 1} *", node.fill(lib, f"opc_fwd_{i - 1}", {}, True, task.name)])
            args.append(["keep", f"opc_k{i}_mem *", f"mem{i}"])
            if i < n:
                args.append(["read", f"opc_fwd_{i} *", node.read(lib, f"opc_fwd_{i}")])
            return ["call", task.name, f"opc_k{i}_forward", args, None]
        args.append(["keep", f"opc_k{i}_mem *", f"mem{i}"])
        if i < n:
            args.append(["fill", f"opc_bwd_{i} *", node.fill(lib, f"opc_bwd_{i}", {}, True, task.name)])
        if i > 1:
            args.append(["read", f"opc_bwd_{i - 1} *", node.read(lib, f"opc_bwd_{i - 1}")])
        node.held.add(outputs[i - 1])
        return ["call", task.name, f"opc_k{i}_backward", args, outputs[i - 1]]
    inputs = ["fill", "opc_inputs *", node.fill(lib, "opc_inputs", {}, False, task.name)]
    if task.name == "central":
        node.held.update(outputs)
        return ["call", task.name, "opc_central_control",
                [["param"], ["gains"], inputs, ["array", lib.dof, outputs]], None]
    joint = _JOINT.fullmatch(task.name)
    if joint is None or int(joint.group(1)) != i:
        raise PlanMismatch(f"task {task.name!r} on K{i} has no generated joint controller")
    node.held.add(outputs[i - 1])
    return ["call", task.name, f"opc_joint_{i}_control", [["param"], ["gains"], inputs], outputs[i - 1]]


def node_programs(plan: Plan, work: Workload, lib: ControllerLibrary) -> list[list]:
    """Per node (index 0 is K_1) its actions in one cycle (see the module docstring)."""
    if plan.topology != "chain":
        raise InvalidInputError("the runtime runs the chain topology (neighbour links); the bus is not built yet")
    if not plan.control_law:
        raise InvalidInputError("the runtime runs the control law of Eq. 4 (a plan with control_law=True)")
    outputs = [t.name for t in work.program.outputs]
    nodes = [_Node(j) for j in range(1, plan.dof + 1)]
    delivered = {}
    for j, event in plan.deliveries:
        delivered.setdefault(event, []).append(j)
    for index, task in enumerate(plan.tasks):
        if task.kind == "compute":
            node = nodes[task.node - 1]
            node.actions.append(_call(node, task, lib, outputs))
        else:
            names = [s.name for s in task.scalars]
            src, dst = nodes[task.node - 1], nodes[task.dest - 1]
            missing = [n for n in names if n not in src.held]
            if missing:
                raise PlanMismatch(f"message {task.name!r}: K{src.j} does not hold {', '.join(missing)}")
            link = link_name(task.node, task.dest)
            src.actions.append(["send", index, link, names])
            dst.actions.append(["recv", index, link, names])
            dst.held.update(names)
        for j in delivered.get(task.name, ()):
            node = nodes[j - 1]
            if outputs[j - 1] not in node.held:
                raise PlanMismatch(f"tau_{j} should be at K{j} after {task.name!r} but is not")
            node.actions.append(["actuate", outputs[j - 1]])
    return [n.actions for n in nodes]
