"""Dotted paths into a config, e.g. "geometry.kernel.alpha": read one, set one, flatten and merge nested dicts.

The nested dicts are a config's `model_dump()` or a partial config as a file or a request gives it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

from ..errors import ConfigError


def get_path(config: BaseModel, path: str) -> Any:
    """The value at a dotted path of a config model, e.g. get_path(cfg, "geometry.kernel.alpha")."""
    value: Any = config
    for part in path.split("."):
        if not isinstance(value, BaseModel) or part not in type(value).model_fields:
            raise ConfigError(f"unknown parameter {path!r}")
        value = getattr(value, part)
    return value


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set the existing key at a dotted path of nested dicts, in place; ConfigError names an unknown path."""
    *parents, last = path.split(".")
    node = data
    for part in parents:
        if not isinstance(node.get(part), dict):
            raise ConfigError(f"unknown parameter {path!r}")
        node = node[part]
    if last not in node:
        raise ConfigError(f"unknown parameter {path!r}")
    node[last] = value


def flatten(data: Mapping[Any, Any]) -> dict[str, Any]:
    """{dotted path: leaf value} of nested mappings, in their order; an empty mapping has no leaves."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update({f"{key}.{path}": leaf for path, leaf in flatten(value).items()})
        else:
            out[str(key)] = value
    return out


def merge(base: Mapping[Any, Any], patch: Mapping[Any, Any]) -> dict[Any, Any]:
    """`base` with `patch` put in, mappings in both merged key by key, everything else replaced; inputs unchanged."""
    out = dict(base)
    for key, value in patch.items():
        both = isinstance(value, Mapping) and isinstance(base.get(key), Mapping)
        out[key] = merge(base[key], value) if both else value
    return out
