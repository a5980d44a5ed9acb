"""The messages of one control cycle, one row each: which link and direction, from and to which
controller, in which sweep, how many scalars and which (`opcount messages`).

A message's sweep is read from the task it feeds (`opcount.distributed.communication` names a
message ``src>dst:task``): ``K<i>.fwd`` is the recursive split's forward sweep (link i's
kinematics travel towards the tip), ``K<i>.bwd`` its backward sweep (forces and moments travel
towards the base), ``tau@...`` the torques a central or shared controller sends back, and any
other task gathers the joint states the controller reads (``state``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..table import Table
from .communication import Plan, communication_plan

__all__ = ["SWEEPS", "MessageList", "message_list", "sweep_of"]

#: What each sweep name means (the legend of `opcount messages`).
SWEEPS = {
    "forward": "the recursive split's forward sweep: K_i sends K_i+1 what link i+1's kinematics read",
    "backward": "the recursive split's backward sweep: K_i+1 sends K_i the force and moment of link i+1",
    "state": "joint states gathered for a controller that computes with them",
    "torques": "torques a central or shared controller sends back to their joints",
}

COLUMNS = ("order", "link", "direction", "from", "to", "sweep", "scalars", "carries")


def sweep_of(task: str) -> str:
    """The sweep of a message that feeds task `task` (see the module docstring)."""
    if task.endswith(".fwd"):
        return "forward"
    if task.endswith(".bwd"):
        return "backward"
    if task.startswith("tau@"):
        return "torques"
    return "state"


@dataclass(frozen=True)
class MessageList:
    """Every message of `plan`, in the order the plan sends them."""

    plan: Plan
    header: str

    def rows(self) -> list[dict]:
        out = []
        for order, m in enumerate(self.plan.messages, 1):
            if m.resource == ("bus",):
                link, direction, to = "bus", "broadcast", "all"
            else:
                _, a, b = m.resource
                link, direction, to = f"{min(a, b)}-{max(a, b)}", "to tip" if b > a else "to base", f"K{b}"
            out.append({"order": order, "link": link, "direction": direction, "from": f"K{m.node}", "to": to,
                        "sweep": sweep_of(m.name.partition(":")[2]), "scalars": len(m.scalars),
                        "carries": [s.name for s in m.scalars]})
        return out

    def to_table(self) -> Table:
        rows = [{**r, "carries": " ".join(r["carries"])} for r in self.rows()]
        return Table.from_records(rows, COLUMNS)

    def to_pandas(self):
        return self.to_table().to_pandas()

    def summary(self) -> dict:
        return {"messages_per_cycle": len(self.plan.messages),
                "scalars_per_cycle": sum(len(m.scalars) for m in self.plan.messages),
                "rounds": self.plan.rounds}

    def to_dict(self) -> dict:
        return {"dof": self.plan.dof, "form": self.plan.form, "topology": self.plan.topology,
                "control_law": self.plan.control_law, **self.summary(), "messages": self.rows()}


def message_list(arm, form: str = "recursive", topology: str = "chain", control_law: bool = False,
                 header: str = "") -> MessageList:
    """The messages of `form` on `topology` for the planar arm's N or a `Workload`.

    Examples
    --------
    >>> m = message_list(3)
    >>> [(r["from"], r["to"], r["sweep"], r["scalars"]) for r in m.rows()][:2]
    [('K1', 'K2', 'forward', 4), ('K2', 'K3', 'forward', 4)]
    """
    plan = communication_plan(arm, form, topology, control_law)
    return MessageList(plan, header or f"{plan.dof} controllers")
