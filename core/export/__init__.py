"""Our Config to and from robot parameter files: the reference ROS 1 node's YAML, a ROS 2 parameters file,
the RGB segmenter's dynamic_reconfigure dump, and our own config YAML.

    exported = export_config(config, "ros1")              # .text, .keys, .not_carried, .notes
    imported = import_file("vg_nav.yaml", base=config)    # .config (new), .set_paths, .missing, .unset_paths

Exports list every parameter the target has no key for in their header comment. Imports detect the format
(or take `fmt`), validate the whole file and either return a new Config or raise one ConfigError naming every
unknown key, wrong type and out-of-range value (with its allowed range); nothing is half-applied.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..config import Config
from ..errors import ConfigError
from .common import FORMATS, MAX_FILE_BYTES, Exported, Format, Imported, KeyMap, load_yaml, require_mapping
from .ours import export_ours, import_ours, looks_like_config
from .reconfigure import export_reconfigure, import_reconfigure, looks_like_dump, segmenter_keys
from .ros1 import export_ros1, import_ros1, node_keys
from .ros2 import DEFAULT_NODE, check_node_name, export_ros2, import_ros2, is_ros2

__all__ = [
    "DEFAULT_NODE", "FORMATS", "Exported", "Format", "Imported", "KeyMap", "detect_format", "export_config",
    "import_config", "import_file", "reference_keys", "uncarried_changes",
]

METHOD_SECTIONS = ("geometry", "visual", "planner", "motion")   # what the robot's node computes with


def reference_keys(fmt: Format = "ros1") -> tuple[KeyMap, ...]:
    """The keys a robot format carries (ros1 and ros2: the node's; reconfigure: the segmenter's)."""
    if fmt in ("ros1", "ros2"):
        return node_keys()
    if fmt == "reconfigure":
        return segmenter_keys()
    raise ConfigError(f"format {fmt!r} has no reference keys (robot formats: ros1, ros2, reconfigure)")


def _check_format(fmt: str) -> Format:
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r} (choose one of {', '.join(FORMATS)})")
    return fmt  # type: ignore[return-value]


def export_config(config: Config, fmt: Format, *, node: str = DEFAULT_NODE, comment: Iterable[str] = ()) -> Exported:
    """`config` as a file of format `fmt`; `node` names the ROS 2 node, `comment` adds header lines (config)."""
    fmt = _check_format(fmt)
    if fmt == "ros1":
        return export_ros1(config)
    if fmt == "ros2":
        return export_ros2(config, node=check_node_name(node))
    if fmt == "reconfigure":
        return export_reconfigure(config)
    return export_ours(config, comment=comment)


def detect_format(data: Any, *, source: str = "input") -> Format:
    """The format of parsed YAML: ros2 by its ros__parameters, config by its sections, reconfigure by its
    thresholds, otherwise ros1."""
    data = require_mapping(data, source=source)
    if is_ros2(data):
        return "ros2"
    if looks_like_config(data):
        return "config"
    if looks_like_dump(data) or isinstance(data.get("dictitems"), dict):
        return "reconfigure"
    return "ros1"


def import_config(text: str, *, fmt: Format | None = None, base: Config | None = None, node: str | None = None,
                  source: str = "input") -> Imported:
    """A new Config: `base` (default: the reference defaults) with the file's values, all or nothing."""
    base = Config() if base is None else base
    data = require_mapping(load_yaml(text, source=source), source=source)
    fmt = detect_format(data, source=source) if fmt is None else _check_format(fmt)
    if fmt == "ros1":
        return import_ros1(data, base=base, source=source)
    if fmt == "ros2":
        return import_ros2(data, base=base, source=source, node=node)
    if fmt == "reconfigure":
        return import_reconfigure(data, base=base, source=source)
    return import_ours(data, base=base, source=source)


def import_file(path: str | os.PathLike[str], *, fmt: Format | None = None, base: Config | None = None,
                node: str | None = None) -> Imported:
    """`import_config` on a file's text; errors name the file."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(f"{path}: {path.stat().st_size} bytes is too large for a parameter file "
                              f"(limit {MAX_FILE_BYTES})")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (not UTF-8)") from None
    return import_config(text, fmt=fmt, base=base, node=node, source=str(path))


def uncarried_changes(config: Config, exported: Exported) -> str | None:
    """One line naming the method's values (geometry, visual, planner, motion) that `exported` has no key for and
    that differ from the reference defaults, the node's own fixed values (procedure options aside: see
    `core.presets.procedure_diff`); None when there is none. Only for the node's files (ros1, ros2)."""
    from ..config import get_path
    from ..presets import procedure_paths

    if exported.format not in ("ros1", "ros2"):
        return None
    skip = set(procedure_paths()) | {m.path for m in segmenter_keys()}
    defaults = Config()
    changed = [path for path in exported.not_carried if path.split(".", 1)[0] in METHOD_SECTIONS
               and path not in skip and get_path(config, path) != get_path(defaults, path)]
    if not changed:
        return None
    values = ", ".join(f"{path} = {get_path(config, path)!r} (node: {get_path(defaults, path)!r})" for path in changed)
    return f"the node has no key for these, so the robot runs its own values: {values}"
