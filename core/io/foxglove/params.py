"""Reading a running node's parameters over a Foxglove connection, and sending the config's changes to it.

    plan = read_plan(client, config, node=None)     # getParameters: the robot's values beside ours
    done = send_plan(client, plan)                  # setParameters of what differs, then read back

Only `send_plan` writes to the robot, and only the parameters whose value differs from ours. ROS 1 or ROS 2
naming (core/export/remote.py) follows the robot's channels (ros1 or cdr encoding); a server without channels
is asked for both namings and answers with the one it has.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

from ...config import Config
from ...errors import SourceError
from ...export.remote import RESTART_NOTE, Change, detect_ros, diff, outcomes, parameter_names, to_send
from .client import FoxgloveClient

CHANNELS_WAIT_S = 1.0          # the advertise follows serverInfo; wait this long for it


@dataclass(frozen=True)
class Plan:
    """The robot's parameters beside the config's: ROS version, node, and one Change per carried key."""

    url: str
    ros: Literal[1, 2]
    node: str | None
    changes: list[Change]
    notes: list[str] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        """How many parameters have each outcome."""
        counts: dict[str, int] = {}
        for change in self.changes:
            counts[change.outcome] = counts.get(change.outcome, 0) + 1
        return counts

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly."""
        return {"url": self.url, "ros": self.ros, "node": self.node, "counts": self.counts(),
                "changes": [c.as_dict() for c in self.changes], "notes": list(self.notes)}


def robot_ros(client: FoxgloveClient, *, node: str | None) -> Literal[1, 2]:
    """1 or 2: the encoding of the robot's channels; without channels, the naming its parameters answer to."""
    deadline = time.monotonic() + CHANNELS_WAIT_S
    while not client.channels and time.monotonic() < deadline:
        time.sleep(0.05)
    encodings = {c.encoding for c in client.channels.values()}
    if encodings == {"ros1"}:
        return 1
    if "cdr" in encodings:
        return 2
    names = [*parameter_names(ros=1, node=node).values(), *parameter_names(ros=2, node=node).values()]
    return detect_ros(list(client.get_parameters(names)), node=node)


def read_plan(client: FoxgloveClient, config: Config, *, node: str | None = None,
              ros: Literal[1, 2] | None = None) -> Plan:
    """The robot's current values of every carried parameter beside ours (getParameters; nothing is set)."""
    ros = ros or robot_ros(client, node=node)
    names = parameter_names(ros=ros, node=node)
    current = client.get_parameters(list(names.values()))
    plan = Plan(client.url, ros, node, diff(config, current, names))
    missing = [c.name for c in plan.changes if c.outcome == "missing"]
    if len(missing) == len(plan.changes):
        where = f"node {node or 'vg_nav'}" if ros == 2 else f"namespace {node or '/'}"
        raise SourceError(f"{client.url}: the robot has none of the node's parameters under ROS {ros} names "
                          f"({missing[0]}, ...): is the node running, and is it {where}? (--node NAME)")
    if missing:
        plan.notes.append(f"{len(missing)} parameter(s) the robot does not have are left out: "
                          + ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else ""))
    return plan


def send_plan(client: FoxgloveClient, plan: Plan) -> Plan:
    """setParameters of the changes to send, then getParameters of them: each one accepted or refused."""
    values = to_send(plan.changes)
    if not values:
        return Plan(plan.url, plan.ros, plan.node, plan.changes, [*plan.notes, "nothing to send: the robot "
                                                                   "holds the config's values"])
    answer = client.set_parameters(values)
    readback = {**answer, **client.get_parameters(list(values))}
    done = outcomes(plan.changes, readback)
    return Plan(plan.url, plan.ros, plan.node, done, [*plan.notes, RESTART_NOTE])
