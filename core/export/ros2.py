"""A ROS 2 parameters file `{node: {ros__parameters: {...}}}` with the reference node's keys and values.

ROS 2 types parameters strictly: floats are always written with a decimal point (8.0, not 8), integers as
integers, flags as true/false, so a port that declares them with the reference's types accepts the file.
"""

from __future__ import annotations

import re
from typing import Any

from ..config import Config
from ..errors import ConfigError
from .common import Exported, Imported, header, yaml_scalar
from .ros1 import TITLE, body_lines, import_ros1, node_keys, node_params, not_carried

DEFAULT_NODE = "vg_nav"
# A node name with an optional namespace ("/robot1/vg_nav"), or the wildcards ROS 2 allows ("/**").
_SEGMENT = r"(?:[A-Za-z_][A-Za-z0-9_]*|\*\*?)"
_NODE_NAME = re.compile(rf"/?(?:{_SEGMENT}/)*{_SEGMENT}")


def check_node_name(node: str) -> str:
    """`node` if it is a valid ROS 2 node name (optionally namespaced, or a wildcard), else ConfigError."""
    if not _NODE_NAME.fullmatch(node):
        raise ConfigError(f"node name {node!r} is not a ROS 2 node name (letters, digits, _ and /, e.g. vg_nav)")
    return node


def is_ros2(data: dict[Any, Any]) -> bool:
    """Whether a mapping is shaped like a ROS 2 parameters file."""
    return bool(data) and all(isinstance(v, dict) and "ros__parameters" in v for v in data.values())


def export_ros2(config: Config, *, node: str = DEFAULT_NODE) -> Exported:
    """The node's parameters under `node: ros__parameters:`, every other parameter listed in the header."""
    params, notes = node_params(config)
    missing, elsewhere = not_carried(config)
    title = (f"VG-Nav Workbench export: ROS 2 parameters of node {node} (the reference node's keys).",
             f"Load with: ros2 run PACKAGE EXECUTABLE --ros-args --params-file FILE (node name {node}).", *TITLE)
    body = [f"{yaml_scalar(check_node_name(node))}:", "  ros__parameters:", *body_lines(params, indent="    ")]
    text = header(title, config, missing, elsewhere=elsewhere, notes=notes) + "\n".join(body) + "\n"
    return Exported(text=text, format="ros2", keys={m.path: m.key for m in node_keys()}, not_carried=missing,
                    notes=notes)


def import_ros2(data: dict[Any, Any], *, base: Config, source: str, node: str | None = None) -> Imported:
    """Apply one node's ros__parameters onto `base`: `node`, or the file's only node."""
    if not is_ros2(data):
        raise ConfigError(f"{source}: not a ROS 2 parameters file (expected NODE: {{ros__parameters: {{...}}}})")
    if node is None:
        if len(data) != 1:
            names = ", ".join(map(str, data))
            raise ConfigError(f"{source}: the file has parameters for several nodes ({names}); choose one with --node")
        node = next(iter(data))
    if node not in data:
        raise ConfigError(f"{source}: no node {node!r} in the file (it has {', '.join(map(str, data))})")
    params = data[node]["ros__parameters"]
    if not isinstance(params, dict):
        raise ConfigError(f"{source}: {node}.ros__parameters must be a mapping of parameters")
    extra = [key for key in data[node] if key != "ros__parameters"]
    if extra:
        raise ConfigError(f"{source}: {node}: unknown key {extra[0]!r} beside ros__parameters")
    return import_ros1(params, base=base, source=source, fmt="ros2")
