"""The RGB segmenter's dynamic_reconfigure parameters (min/max_threshold_red/green/blue, 0..255).

Export writes a plain YAML mapping that `rosrun dynamic_reconfigure dynparam load NODE FILE` accepts. Import
reads that, or a `dynparam dump` (a YAML with `!!python/object/new:dynamic_reconfigure.encoding.Config`
tags, read as plain mappings without constructing any Python object).
"""

from __future__ import annotations

from typing import Any

from ..config import Config, get_path, iter_params
from .common import Exported, Imported, KeyMap, header, import_flat, key_maps, yaml_scalar

_SECTION = "visual.segmenter."
# What a dump carries besides the six thresholds: its group structure and the unused single thresholds.
_STRUCTURE = ("groups", "id", "name", "parameters", "parent", "state", "type")
_UNUSED = ("threshold_red", "threshold_green", "threshold_blue")


def _is_segmenter(path: str, key: str) -> bool:
    return path.startswith(_SECTION)


def segmenter_keys() -> tuple[KeyMap, ...]:
    """The six threshold keys and our `visual.segmenter` parameters they hold."""
    return key_maps(_is_segmenter)


def looks_like_dump(data: dict[Any, Any]) -> bool:
    """Whether a flat mapping holds segmenter thresholds and nothing of the node's parameter file."""
    keys = {m.key for m in segmenter_keys()}
    known = keys | set(_STRUCTURE) | set(_UNUSED)
    return any(k in keys for k in data) and all(k in known for k in data)


def export_reconfigure(config: Config) -> Exported:
    """The segmenter's thresholds as a `dynparam load` file; every other parameter is listed in the header."""
    maps = segmenter_keys()
    carried = {m.path for m in maps}
    not_carried = tuple(spec.path for spec in iter_params(config) if spec.path not in carried)
    title = ("VG-Nav Workbench export: the RGB segmenter's dynamic_reconfigure thresholds (0..255 per channel).",
             "Load with: rosrun dynamic_reconfigure dynparam load /SEGMENTER_NODE FILE",
             "The node's other parameters: vgnav export --format ros1.")
    body = "".join(f"{m.key}: {yaml_scalar(get_path(config, m.path))}  # {m.path}\n" for m in maps)
    text = header(title, config, not_carried) + body
    return Exported(text=text, format="reconfigure", keys={m.path: m.key for m in maps}, not_carried=not_carried)


def import_reconfigure(data: dict[Any, Any], *, base: Config, source: str) -> Imported:
    """Apply a segmenter dump or `dynparam load` file onto `base` (structure keys and threshold_* ignored)."""
    if isinstance(data.get("dictitems"), dict):           # a dump whose tags were stripped by hand
        data = data["dictitems"]
    return import_flat(data, segmenter_keys(), base=base, fmt="reconfigure", source=source,
                       ignored=_STRUCTURE + _UNUSED)
