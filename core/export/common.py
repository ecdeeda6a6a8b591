"""What the export targets share: key tables, strict value checks, safe YAML, headers and all-or-nothing apply.

A robot file is validated whole before anything is applied: every unknown key, wrong type and out-of-range
value is collected and reported in one `ConfigError` naming the key, our parameter and its allowed range;
only a file without problems yields a new `Config` (the base config is never modified).
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, Literal

import yaml
from pydantic import ValidationError

from ..config import Config, iter_params, set_path
from ..errors import ConfigError

Format = Literal["ros1", "ros2", "reconfigure", "config"]
FORMATS: tuple[Format, ...] = ("ros1", "ros2", "reconfigure", "config")
MAX_FILE_BYTES = 1 << 20          # robot parameter files are a few kB; refuse anything past 1 MiB

Kind = Literal["float", "int", "bool", "str", "mode"]
_KINDS: dict[Any, Kind] = {float: "float", int: "int", bool: "bool", str: "str"}

# Our elevation b and the reference's polar angle pi/2 - b: the fields that hold an elevation (not a step).
_ELEVATION_FIELDS = ("elevation_min_rad", "elevation_max_rad", "b_min_s_rad", "b_max_s_rad")


@dataclass(frozen=True)
class KeyMap:
    """One of our parameters and its key in a robot file, with the conversion between the two."""

    path: str        # ours, dotted: "geometry.rho_g_m"
    key: str         # the robot file's: "oc_srfc_rds"
    kind: Kind
    unit: str

    def to_robot(self, value: Any) -> Any:
        """Our value as the robot file holds it (planner.mode -> gmtry_nav_mode: True = G-Nav)."""
        return value == "G" if self.kind == "mode" else value

    def from_robot(self, raw: Any) -> Any:
        """The robot file's value as ours; raises ValueError saying what type was expected."""
        if self.kind == "float":
            if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                raise ValueError("expected a number")
            try:
                value = float(raw)
            except OverflowError:
                raise ValueError("too large for a number") from None
            if not math.isfinite(value):
                raise ValueError("expected a finite number")
            return value
        if self.kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                raise ValueError("expected an integer")
            return raw
        if self.kind == "str":
            if not isinstance(raw, str):
                raise ValueError("expected a string")
            return raw
        # bool and mode: the reference reads them as Python truth values; its files use true/false and 0/1.
        if isinstance(raw, bool) or (isinstance(raw, int) and raw in (0, 1)):
            flag = bool(raw)
        else:
            raise ValueError("expected true/false (or 0/1)")
        if self.kind == "mode":
            return "G" if flag else "VG"
        return flag


@cache
def key_maps(keys: Callable[[str, str], bool]) -> tuple[KeyMap, ...]:
    """Our parameters with a reference key for which `keys(path, key)` holds, in the config's order."""
    maps = []
    for spec in iter_params(Config()):
        if spec.ros1 is None or not keys(spec.path, spec.ros1):
            continue
        kind: Kind | None = "mode" if spec.path == "planner.mode" else _KINDS.get(spec.annotation)
        if kind is None:
            raise TypeError(f"{spec.path}: no robot-file conversion for {spec.annotation}")
        maps.append(KeyMap(path=spec.path, key=spec.ros1, kind=kind, unit=spec.unit))
    return tuple(maps)


@dataclass(frozen=True)
class Exported:
    """A robot or config file's text and what it does and does not carry."""

    text: str
    format: Format
    keys: dict[str, str]                    # our path -> the key written
    not_carried: tuple[str, ...]            # our paths the target has no key for (listed in the header)
    notes: tuple[str, ...] = ()             # lossy conversions the header explains (e.g. planner.mode V)


@dataclass(frozen=True)
class Imported:
    """The outcome of an import: a new Config and what the file did and did not set."""

    config: Config
    format: Format
    source: str
    set_paths: tuple[str, ...]              # our parameters the file set
    missing: dict[str, str]                 # the target's keys absent from the file -> our path (kept from base)
    ignored_keys: tuple[str, ...] = ()      # keys known to the target that the workbench does not use

    @property
    def unset_paths(self) -> tuple[str, ...]:
        """Every parameter of ours the file did not set (each keeps the base config's value)."""
        done = set(self.set_paths)
        return tuple(spec.path for spec in iter_params(self.config) if spec.path not in done)


# ---- YAML -----------------------------------------------------------------------------------------------

class _RobotLoader(yaml.SafeLoader):
    """SafeLoader that reads dynamic_reconfigure's Config tag as a plain dict and refuses duplicate keys.

    No tag ever constructs a Python object: every other `!!python/...` tag stays an error.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":       # `<<: *anchor` merges, it is no key
                continue
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, Hashable):
                continue                                       # the base class reports unhashable keys
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _construct_reconfigure(loader: _RobotLoader, node: yaml.Node) -> dict[Any, Any]:
    # `dynparam dump` writes dynamic_reconfigure.encoding.Config (a dict subclass) as {dictitems, state}.
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(None, None, "a dynamic_reconfigure Config must be a mapping",
                                                node.start_mark)
    body = loader.construct_mapping(node, deep=True)
    items = body.get("dictitems", {})
    if not isinstance(items, dict):
        raise yaml.constructor.ConstructorError(None, None, "dictitems must be a mapping", node.start_mark)
    return items


_RobotLoader.add_constructor("tag:yaml.org,2002:python/object/new:dynamic_reconfigure.encoding.Config",
                             _construct_reconfigure)


def load_yaml(text: str, *, source: str) -> Any:
    """Parse one YAML document safely (no Python objects), raising ConfigError with the line at fault."""
    if len(text) > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {len(text)} bytes is too large for a parameter file "
                          f"(limit {MAX_FILE_BYTES})")
    try:
        return yaml.load(text, Loader=_RobotLoader)  # a SafeLoader: builds no Python objects
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}: " if mark is not None else ""
        what = " ".join(str(part) for part in (exc.context, exc.problem) if part)
        if what.startswith("could not determine a constructor for the tag"):
            what = (f"unsupported tag {what.rsplit(' ', 1)[-1]}: no Python object is built from a parameter "
                    "file; only dynamic_reconfigure's Config is read")
        raise ConfigError(f"{source}: not valid YAML ({where}{what})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML ({' '.join(str(exc).split())})") from None
    except (ValueError, RecursionError) as exc:          # e.g. a 5,000-digit integer, 2001-13-45, [[[[...]]]]
        raise ConfigError(f"{source}: not valid YAML (a value cannot be read: {str(exc)[:80]})") from None


def yaml_scalar(value: Any) -> str:
    """One value as a YAML flow scalar (quoted where YAML needs it)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 16)
    return text.removesuffix("\n").removesuffix("\n...").strip()


def require_mapping(data: Any, *, source: str, what: str = "a mapping of parameters") -> dict[Any, Any]:
    """`data` if it is a mapping, else a ConfigError saying what the file holds instead."""
    if data is None:
        raise ConfigError(f"{source}: the file is empty; expected {what}")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__}"
        raise ConfigError(f"{source}: expected {what}, got {kind}")
    return data


# ---- header ---------------------------------------------------------------------------------------------

def _shown(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, float) else repr(value)


def header(title: Iterable[str], config: Config, not_carried: Sequence[str], *,
           elsewhere: Mapping[str, str] | None = None, notes: Iterable[str] = ()) -> str:
    """The comment block opening an export: title, notes, and every parameter the file does not carry."""
    lines = [f"# {line}" if line else "#" for line in title]
    lines += [f"# NOTE: {note}" for note in notes]
    if not_carried:
        lines.append(f"# Not in this file ({len(not_carried)} parameters this target has no key for; "
                     "their values in the exported config):")
        values = {spec.path: spec for spec in iter_params(config)}
        for path in not_carried:
            spec = values[path]
            text = f"#   {path} = {_shown(spec.value)}" + (f" {spec.unit}" if spec.unit else "")
            if path.rsplit(".", 1)[-1] in _ELEVATION_FIELDS:
                text += f" (the reference's polar angle pi/2 - b = {math.pi / 2 - spec.value:.4f} rad)"
            if elsewhere and path in elsewhere:
                text += f" ({elsewhere[path]})"
            lines.append(text)
    return "\n".join(lines) + "\n\n"


# ---- validation -----------------------------------------------------------------------------------------

def allowed(path: str) -> str:
    """Our parameter's allowed values as text: an interval "allowed range (0.0, 100.0] m" or the choices."""
    spec = next((s for s in iter_params(Config()) if s.path == path), None)
    if spec is None:
        return ""
    if spec.choices:
        return "allowed: " + ", ".join(map(str, spec.choices))
    return f"allowed range {spec.range_text()}" if spec.range_text() else ""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(error: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    path = ".".join(str(part) for part in error.get("loc", ()))
    name = f"{labels[path]} ({path})" if path in labels else path
    if error.get("type") == "extra_forbidden":
        return f"{name}: unknown parameter"
    given = error.get("input")
    text = f"{name}: {error.get('msg', 'invalid')}" if isinstance(given, dict) else \
        f"{name} = {_short(given)}: {error.get('msg', 'invalid')}"
    limits = allowed(path)
    return f"{text} ({limits})" if limits else text


def validate(data: dict[str, Any], *, labels: Mapping[str, str], source: str,
             problems: Sequence[str] = ()) -> Config:
    """A Config from nested data, or one ConfigError listing `problems` and every validation error by name."""
    found = list(problems)
    config = None
    try:
        config = Config.model_validate(data)
    except ValidationError as exc:
        found += [_describe(error, labels) for error in exc.errors()]
    if found or config is None:
        raise ConfigError(f"{source}: " + "; ".join(found) + " (nothing was applied)")
    return config


def import_flat(params: Mapping[Any, Any], maps: Sequence[KeyMap], *, base: Config, fmt: Format, source: str,
                ignored: Iterable[str] = (), hints: Mapping[str, str] | None = None) -> Imported:
    """Apply a flat {key: value} robot file onto `base`, all or nothing; unknown keys are errors."""
    by_key = {m.key: m for m in maps}
    skip = set(ignored)
    data = base.model_dump()
    problems: list[str] = []
    set_paths: list[str] = []
    for key, raw in params.items():
        entry = by_key.get(key) if isinstance(key, str) else None
        if entry is None:
            if key in skip:
                continue
            close = difflib.get_close_matches(str(key), list(by_key), n=1)
            hint = (hints or {}).get(key) or (f"did you mean {close[0]}?" if close else None)
            problems.append(f"{key}: unknown key" + (f" ({hint})" if hint else ""))
            continue
        try:
            value = entry.from_robot(raw)
        except ValueError as exc:
            problems.append(f"{key} ({entry.path}) = {_short(raw)}: {exc}")
            continue
        set_path(data, entry.path, value)
        set_paths.append(entry.path)
    labels = {m.path: m.key for m in maps}
    config = validate(data, labels=labels, source=source, problems=problems)
    return Imported(config=config, format=fmt, source=source, set_paths=tuple(set_paths),
                    missing={m.key: m.path for m in maps if m.key not in params},
                    ignored_keys=tuple(k for k in params if k in skip))
