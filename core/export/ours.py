"""Our full config YAML (every parameter, with its version field), as `vgnav --config FILE` reads it."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..config import CONFIG_VERSION, Config, config_to_yaml, flatten, iter_params, merge
from .common import Exported, Imported, header, validate


def looks_like_config(data: dict[Any, Any]) -> bool:
    """Whether a mapping is shaped like our config: a version field or one of its sections as a mapping."""
    return "version" in data or any(isinstance(data.get(name), dict) for name in Config.model_fields)


def export_ours(config: Config, *, comment: Iterable[str] = ()) -> Exported:
    """Our config YAML with a header comment (nothing is left out)."""
    title = (f"VG-Nav Workbench config, format version {CONFIG_VERSION}: every parameter (vgnav --config FILE).",
             *comment)
    keys = {spec.path: spec.path for spec in iter_params(config)}
    return Exported(text=header(title, config, ()) + config_to_yaml(config), format="config", keys=keys,
                    not_carried=())


def import_ours(data: dict[Any, Any], *, base: Config, source: str) -> Imported:
    """Apply a (possibly partial) config YAML onto `base`, all or nothing; unknown parameters are errors."""
    config = validate(merge(base.model_dump(), data), labels={}, source=source)
    given = set(flatten(data))
    paths = [spec.path for spec in iter_params(config)]
    return Imported(config=config, format="config", source=source,
                    set_paths=tuple(p for p in paths if p in given),
                    missing={p: p for p in paths if p not in given})
