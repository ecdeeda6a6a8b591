"""The reference ROS 1 node's flat parameter file (vg_nav.yaml): its key names, units and types.

Units: the reference's parameter file holds no elevation or polar angle (its angular grids are fixed in the
node's code), so no value is converted; metres, seconds and radians of heading are the same on both sides.
Where we list an elevation b in a header we add the reference's polar angle pi/2 - b next to it.
planner.mode maps to gmtry_nav_mode (true = G-Nav, false = VG-Nav); V-Nav has no reference value and is
written as false with a note. KP, KA, KB are motion.k_a, motion.k_c and motion.k_heading.
"""

from __future__ import annotations

from typing import Any

from ..config import Config, get_path, iter_params
from .common import Exported, Format, Imported, KeyMap, header, import_flat, key_maps, yaml_scalar
from .reconfigure import segmenter_keys

MODE_V_NOTE = ("planner.mode = V (V-Nav) has no reference value: gmtry_nav_mode is written as false "
               "(VG-Nav, the nearest mode the reference node runs); importing this file gives mode VG.")


def _is_node_key(path: str, key: str) -> bool:
    return key not in {m.key for m in segmenter_keys()}


def node_keys() -> tuple[KeyMap, ...]:
    """The reference node's parameter-file keys and our parameters they hold, in the config's order."""
    return key_maps(_is_node_key)


def node_params(config: Config) -> tuple[dict[str, Any], tuple[str, ...]]:
    """{key: value} of the node's parameter file, and notes on lossy conversions."""
    params = {m.key: m.to_robot(get_path(config, m.path)) for m in node_keys()}
    return params, (MODE_V_NOTE,) if config.planner.mode == "V" else ()


def not_carried(config: Config) -> tuple[tuple[str, ...], dict[str, str]]:
    """Our paths the node's file has no key for, and where another target carries some of them."""
    carried = {m.path for m in node_keys()}
    elsewhere = {m.path: f"--format reconfigure: {m.key}" for m in segmenter_keys()}
    return tuple(spec.path for spec in iter_params(config) if spec.path not in carried), elsewhere


KEY_NOTES = {key: " (the goal the node drives to: set it for your run)" for key in ("gl_x", "gl_y")}


def body_lines(params: dict[str, Any], *, indent: str = "") -> list[str]:
    """`key: value  # our.path [unit]` lines, grouped by our config sections."""
    lines: list[str] = []
    section = None
    for m in node_keys():
        if m.path.split(".", 1)[0] != section:
            section = m.path.split(".", 1)[0]
            lines += ["", f"{indent}# {section}"] if lines else [f"{indent}# {section}"]
        unit = f" [{m.unit}]" if m.unit else ""
        meaning = " (true = G-Nav, false = VG-Nav)" if m.kind == "mode" else KEY_NOTES.get(m.key, "")
        lines.append(f"{indent}{m.key}: {yaml_scalar(params[m.key])}  # {m.path}{unit}{meaning}")
    return lines


TITLE = ("gmtry_nav_mode: true = G-Nav (geometry only), false = VG-Nav. KP = k_a, KA = k_c, KB = the controller's",
         "heading gain (motion.k_heading). Units as the reference node's; none of its keys is an elevation angle,",
         "so no value is converted (our elevation b is the reference's polar angle pi/2 - b).")


def export_ros1(config: Config) -> Exported:
    """The reference node's flat parameter file, every other parameter listed in the header."""
    params, notes = node_params(config)
    missing, elsewhere = not_carried(config)
    title = ("VG-Nav Workbench export for the reference ROS 1 node (vg_nav.yaml format).",
             'Load with: <rosparam file="FILE"/> in the launch file, or rosparam load FILE.', *TITLE)
    text = header(title, config, missing, elsewhere=elsewhere, notes=notes) + "\n".join(body_lines(params)) + "\n"
    return Exported(text=text, format="ros1", keys={m.path: m.key for m in node_keys()}, not_carried=missing,
                    notes=notes)


def import_ros1(data: dict[Any, Any], *, base: Config, source: str, fmt: Format = "ros1") -> Imported:
    """Apply the node's flat {key: value} file onto `base`, all or nothing."""
    hints = {m.key: "a segmenter threshold: import it with --format reconfigure" for m in segmenter_keys()}
    return import_flat(data, node_keys(), base=base, fmt=fmt, source=source, hints=hints)
