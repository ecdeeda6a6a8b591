"""The config against a running node's parameters: their names on the robot, the diff, and what a set did.

The keys are `vgnav export`'s (ros1.node_keys()): the reference node's parameter names and our values as the
robot holds them. On the robot they have full names: ROS 2 (foxglove_bridge) names a parameter
`NODE.KEY` with the fully qualified node name (`/vg_nav.k_nav`); ROS 1 names it on the parameter server
(`/k_nav`: the reference ROS 1 node reads absolute names, so the default namespace is the root; `--node NS`
gives `/NS/k_nav`).

    names = parameter_names(ros=2, node="vg_nav")        # {key: "/vg_nav.k_nav", ...}
    changes = diff(config, current, names)              # what differs from the robot
    outcome = outcomes(changes, readback)               # accepted / refused per sent parameter
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

from ..config import Config
from ..errors import ConfigError
from .ros1 import node_keys, node_params
from .ros2 import DEFAULT_NODE, check_node_name

Outcome = Literal["accepted", "refused", "unchanged", "missing"]
# The reference ROS 1 node (vg_nav_node.py) reads every parameter once, in its constructor.
RESTART_NOTE = ("The reference ROS 1 node reads its parameters once, when it starts: restart it (or its launch "
                "file) for the new values to take effect. A port that re-reads them, or a ROS 2 node with a "
                "parameter callback, uses them at once.")


@dataclass(frozen=True)
class Change:
    """One parameter: its key, full name on the robot, our path, the robot's value and ours, and the outcome."""

    key: str
    name: str
    path: str
    robot: Any
    ours: Any
    outcome: Outcome | Literal["to send"] = "to send"

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly."""
        return asdict(self)


def parameter_names(*, ros: Literal[1, 2], node: str | None = None) -> dict[str, str]:
    """{reference key: full parameter name on the robot} (see the module docstring)."""
    keys = [m.key for m in node_keys()]
    if ros == 2:
        name = check_node_name(node or DEFAULT_NODE)
        if "*" in name:
            raise ConfigError(f"node name {name!r}: a wildcard names no node to send to")
        full = name if name.startswith("/") else f"/{name}"
        return {key: f"{full}.{key}" for key in keys}
    namespace = "" if node in (None, "", "/") else "/" + check_node_name(node).strip("/")
    return {key: f"{namespace}/{key}" for key in keys}


def detect_ros(names: list[str], *, node: str | None = None, fallback: Literal[1, 2] = 2) -> Literal[1, 2]:
    """ROS 1 or 2: whichever naming the robot's parameter list holds more of our keys in, else `fallback`."""
    have = set(names)
    counts = {ros: sum(n in have for n in parameter_names(ros=ros, node=node).values()) for ros in (1, 2)}
    if counts[1] == counts[2]:
        return fallback
    return 1 if counts[1] > counts[2] else 2


def same(robot: Any, ours: Any) -> bool:
    """Whether the robot's value equals ours (numbers compare as numbers: 8 == 8.0; bools only as bools)."""
    if isinstance(robot, bool) or isinstance(ours, bool):
        return isinstance(robot, bool) and isinstance(ours, bool) and robot == ours
    if isinstance(robot, (int, float)) and isinstance(ours, (int, float)):
        return math.isclose(float(robot), float(ours), rel_tol=1e-12, abs_tol=1e-12)
    return robot == ours


def diff(config: Config, current: dict[str, Any], names: dict[str, str]) -> list[Change]:
    """Every carried parameter with the robot's value (None: the robot has no such parameter) and ours."""
    ours, _ = node_params(config)
    by_key = {m.key: m.path for m in node_keys()}
    changes = []
    for key, name in names.items():
        robot = current.get(name)
        outcome = "missing" if name not in current else ("unchanged" if same(robot, ours[key]) else "to send")
        changes.append(Change(key, name, by_key[key], robot, ours[key], outcome))
    return changes


def to_send(changes: list[Change]) -> dict[str, Any]:
    """{full name: our value} of the parameters that differ on the robot."""
    return {c.name: c.ours for c in changes if c.outcome == "to send"}


def outcomes(changes: list[Change], readback: dict[str, Any]) -> list[Change]:
    """After a set: each sent parameter accepted (read back as sent) or refused (the robot kept another value)."""
    done = []
    for change in changes:
        if change.outcome != "to send":
            done.append(change)
            continue
        value = readback.get(change.name, change.robot)
        done.append(Change(change.key, change.name, change.path, value, change.ours,
                           "accepted" if same(value, change.ours) else "refused"))
    return done
