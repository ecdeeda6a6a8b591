"""The one config model: every parameter's default (the reference's), range, unit and help text.

The GUI builds its controls from `iter_params()`, the REST schema is `Config.model_json_schema()`, the CLI
reads and writes YAML with `load_config` / `save_config`, and the robot exports use each field's `ros1` key.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, get_args

import yaml
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from ..errors import ConfigError
from ._fields import Section, param, section
from .display import DisplayParams
from .engine import EngineParams
from .evidence import EvidenceParams, JudgeParams, MemoryParams, RouteParams
from .geometry import AngleGrid, GeometryParams
from .gp import FitParams, KernelParams
from .motion import MotionParams
from .paths import flatten, get_path, merge, set_path
from .planner import PlannerParams, c_vg_rule
from .ros import RosNodeParams
from .sensors import SensorParams
from .sim import SimParams
from .visual import SegmenterParams, VisualGrid, VisualParams

CONFIG_VERSION = 1

__all__ = [
    "AngleGrid", "CONFIG_VERSION", "Config", "ConfigError", "DisplayParams", "EngineParams", "EvidenceParams",
    "FitParams", "JudgeParams", "MemoryParams", "RouteParams",
    "GeometryParams", "KernelParams", "MotionParams", "ParamSpec", "PlannerParams", "RosNodeParams", "SegmenterParams",
    "SensorParams", "SimParams", "VisualGrid", "VisualParams", "atomic_write_text", "c_vg_rule", "config_from_dict",
    "config_to_yaml", "diff_from_defaults", "flatten", "get_path", "iter_params", "load_config", "merge",
    "param_folders", "salvage_config", "save_config", "section_hash", "section_hasher", "set_path", "with_changes",
]


class Config(Section):
    """Every parameter of the workbench, grouped as the method is."""

    groups: ClassVar[dict[str, bool]] = {
        "Mode and costs (II-C, II-D)": True, "Geometry (II-A)": True, "Visual (II-B)": True, "Motion": False,
        "Evidence-aware planner (ours)": False, "Display": False, "Sensors and engine": False,
        "Robot export keys": False}

    version: int = param(CONFIG_VERSION, ge=1, le=CONFIG_VERSION, help="Config file format version.")
    geometry: GeometryParams = section(GeometryParams, help="LiDAR side: S_g to G-LNPs.", group="Geometry (II-A)")
    visual: VisualParams = section(VisualParams, help="Camera side: I_nav to N-SGP.", group="Visual (II-B)")
    planner: PlannerParams = section(PlannerParams, help="Costs, mode and goal.", group="Mode and costs (II-C, II-D)")
    motion: MotionParams = section(MotionParams, help="Motion command and limits.", group="Motion")
    evidence: EvidenceParams = section(EvidenceParams, help="Memory, judged paths, route (off = the reference).",
                                       group="Evidence-aware planner (ours)")
    sensors: SensorParams = section(SensorParams, help="Mounts, classes, sync.", group="Sensors and engine")
    engine: EngineParams = section(EngineParams, help="torch device and precision.", group="Sensors and engine")
    display: DisplayParams = section(DisplayParams, help="Drawing only.", group="Display")
    sim: SimParams = section(SimParams, help="Simulator only (the live simulation panel shows it).")
    ros: RosNodeParams = section(RosNodeParams, help="Reference node keys carried to exports.",
                                 group="Robot export keys")


@dataclass(frozen=True)
class ParamSpec:
    """One leaf parameter, as the GUI, CLI help and exports see it."""

    path: str                 # dotted, e.g. "planner.k_nav"
    annotation: Any           # the Python type (float, int, bool, str, list[str], Literal[...])
    value: Any                # the value in the config iterated
    default: Any              # the reference default (the value in Config())
    help: str
    unit: str
    ge: float | None          # lower bound (exclusive when lower_open)
    le: float | None          # upper bound (exclusive when upper_open)
    step: float | None
    ros1: str | None
    choices: tuple[Any, ...] | None   # for Literal fields
    lower_open: bool = False
    upper_open: bool = False
    folder: tuple[str, ...] = ()      # GUI folder titles, outermost first; () outside the parameter panel
    short: str = ""                   # short name of its sub-section that its GUI label starts with, e.g. "G"

    @property
    def section(self) -> str:
        """The top-level section the parameter belongs to."""
        return self.path.split(".", 1)[0]

    def range_text(self) -> str:
        """The allowed interval with its unit, e.g. '(0.0, 3.0] rad'; '' when unbounded."""
        if self.ge is None and self.le is None:
            return ""
        low = "(" if self.lower_open else "["
        high = ")" if self.upper_open else "]"
        return f"{low}{self.ge}, {self.le}{high}" + (f" {self.unit}" if self.unit else "")


def _bounds(info: FieldInfo) -> tuple[float | None, float | None, bool, bool]:
    low = high = None
    low_open = high_open = False
    for meta in info.metadata:
        for name, is_low, is_open in (("ge", True, False), ("gt", True, True), ("le", False, False),
                                      ("lt", False, True)):
            bound = getattr(meta, name, None)
            if bound is None:
                continue
            if is_low:
                low, low_open = bound, is_open
            else:
                high, high_open = bound, is_open
    return low, high, low_open, high_open


_DEFAULTS: dict[str, Any] = {}


def iter_params(model: BaseModel | None = None, prefix: str = "") -> Iterator[ParamSpec]:
    """Every leaf parameter of `model` (default: `Config()`): its value, reference default, range, help."""
    model = Config() if model is None else model
    if not _DEFAULTS:
        _DEFAULTS.update(flatten(Config().model_dump()))
    yield from _walk(model, prefix, (), "")


def _walk(model: BaseModel, prefix: str, folder: tuple[str, ...] | None, short: str) -> Iterator[ParamSpec]:
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        path = f"{prefix}{name}"
        extra = _extra(info)
        inner = _inner_folder(folder, extra.get("group"))
        if isinstance(value, BaseModel):
            yield from _walk(value, f"{path}.", inner, str(extra.get("short", "")))
            continue
        low, high, low_open, high_open = _bounds(info)
        choices = get_args(info.annotation) if "Literal" in str(info.annotation) else None
        yield ParamSpec(path=path, annotation=info.annotation, value=value, default=_DEFAULTS.get(path, value),
                        help=info.description or "", unit=str(extra.get("unit", "")), ge=low, le=high,
                        step=extra.get("step"), ros1=extra.get("ros1"), choices=choices, lower_open=low_open,
                        upper_open=high_open, folder=inner or (), short=short)


def _extra(info: FieldInfo) -> dict[str, Any]:
    return info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}


def _inner_folder(folder: tuple[str, ...] | None, group: str | None) -> tuple[str, ...] | None:
    """The GUI folder of a field with `group` in a section shown in `folder` (() the root, None: not shown)."""
    if folder is None or not (group or folder):       # a field of the root needs a group to be shown
        return None
    return (*folder, group) if group else folder


def param_folders(model: type[Section] = Config, outer: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], bool]]:
    """The parameter panel's folders as (titles outermost first, starts open), each before the folders inside it."""
    for title, expanded in model.groups.items():
        folder = (*outer, title)
        yield folder, expanded
        for info in model.model_fields.values():
            inner = info.annotation
            if _extra(info).get("group") == title and isinstance(inner, type) and issubclass(inner, Section):
                yield from param_folders(inner, folder)


def _spec_index() -> dict[str, ParamSpec]:
    return {spec.path: spec for spec in iter_params(Config())}


def _describe_error(err: dict[str, Any], specs: dict[str, ParamSpec]) -> str:
    path = ".".join(str(p) for p in err.get("loc", ()))
    spec = specs.get(path)
    got = err.get("input")
    if err.get("type") == "extra_forbidden":
        return f"{path}: unknown parameter"
    text = f"{path} = {got!r}: {err.get('msg', 'invalid')}"
    if spec is not None and spec.range_text():
        text += f" (allowed range {spec.range_text()})"
    elif spec is not None and spec.choices:
        text += f" (allowed: {', '.join(map(str, spec.choices))})"
    return text


def config_from_dict(data: dict[str, Any], *, source: str = "config") -> Config:
    """Validate a nested dict into a Config; every problem is named with its allowed range."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of sections, got {type(data).__name__}")
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        specs = _spec_index()
        problems = "; ".join(_describe_error(e, specs) for e in exc.errors())
        raise ConfigError(f"{source}: {problems}") from None


def with_changes(config: Config, changes: dict[str, Any]) -> Config:
    """A new Config with dotted-path changes applied, e.g. {"planner.k_nav": 0.7}; the old one is unchanged."""
    data = config.model_dump()
    for path, value in changes.items():
        set_path(data, path, value)
    return config_from_dict(data, source="change")


def diff_from_defaults(config: Config) -> dict[str, tuple[Any, Any]]:
    """{path: (default, current)} for every parameter that differs from the reference default."""
    return {spec.path: (spec.default, spec.value) for spec in iter_params(config) if spec.value != spec.default}


def section_hasher(config: Config) -> Callable[..., str]:
    """section_hash for many sets of paths of one config, which is dumped once (0.04 ms; a cost update hashes
    ten stages' parts)."""
    plain = config.model_dump(mode="json")

    def digest(*paths: str) -> str:
        parts = {}
        for path in paths:
            value: Any = plain
            for part in path.split("."):
                if not isinstance(value, dict) or part not in value:
                    raise ConfigError(f"unknown parameter {path!r}")
                value = value[part]
            parts[path] = value
        return hashlib.blake2b(json.dumps(parts, sort_keys=True).encode(), digest_size=8).hexdigest()

    return digest


def section_hash(config: Config, *paths: str) -> str:
    """A short stable hash of the named parts of the config (dotted paths), for cache keys."""
    return section_hasher(config)(*paths)


def load_config(path: str | os.PathLike[str]) -> Config:
    """Read our config YAML (a missing section takes its defaults); raise ConfigError naming the problem."""
    path = Path(path)
    return config_from_dict(_parse_yaml(path, _read_text(path)), source=str(path))


def salvage_config(path: str | os.PathLike[str]) -> tuple[Config, list[str]]:
    """Read a saved config keeping every valid value; each invalid one takes its default and is named in the list.

    For an autosave that one hand edit or an older version made invalid: nothing valid is thrown away. A file
    that cannot be read at all raises ConfigError; one that is not a YAML mapping gives the reference defaults."""
    path = Path(path)
    text = _read_text(path)
    try:
        data = _parse_yaml(path, text)
    except ConfigError as exc:
        return Config(), [f"{exc}; using the reference defaults"]
    if not isinstance(data, dict):
        return Config(), [f"{path}: expected a mapping of sections, got {type(data).__name__}; using the reference "
                          "defaults"]
    specs, problems = _spec_index(), []
    for _ in range(len(specs) + 1):                    # each round repairs at least one value
        try:
            return Config.model_validate(data), problems
        except ValidationError as exc:
            errors = exc.errors()
        repaired: set[tuple[str, ...]] = set()
        for err in errors:
            loc = tuple(str(p) for p in err["loc"])
            leaf = _leaf(loc, specs)
            if (leaf or loc) not in repaired:           # a list with two bad items is one bad value
                repaired.add(leaf or loc)
                problems.append(f"{path}: {_repair(data, loc, leaf, err, specs)}")
    return Config(), [*problems, f"{path}: still invalid after repairs; using the reference defaults"]


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a config (not UTF-8 text)") from None


def _parse_yaml(path: Path, text: str) -> Any:
    try:
        return yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None


def _leaf(loc: tuple[str, ...], specs: dict[str, ParamSpec]) -> tuple[str, ...] | None:
    return next((loc[:n] for n in range(len(loc), 0, -1) if ".".join(loc[:n]) in specs), None)


def _repair(data: dict[str, Any], loc: tuple[str, ...], leaf: tuple[str, ...] | None, err: dict[str, Any],
            specs: dict[str, ParamSpec]) -> str:
    """Make the value `err` is about valid in `data` (in place): a leaf takes its default, an unknown key goes, a
    section whose fields disagree gets the first of its own values reset that makes it valid; say what was done."""
    parent = _node(data, (leaf or loc)[:-1])
    if leaf is not None:
        spec = specs[".".join(leaf)]
        parent[leaf[-1]] = spec.default
        return f"{_describe_error(dict(err, loc=leaf), specs)}; using the default {spec.default!r}"
    name, why = ".".join(loc), str(err.get("msg", "invalid")).removeprefix("Value error, ")
    if err.get("type") == "extra_forbidden":
        del parent[loc[-1]]
        return f"{name}: unknown parameter, ignored"
    section = parent[loc[-1]]
    if not isinstance(section, dict):
        del parent[loc[-1]]
        return f"{name}: {why}; using the section's defaults"
    model = _section_type(loc)
    own = [key for key in section if f"{name}.{key}" in specs and section[key] != specs[f"{name}.{key}"].default]
    for key in own:
        trial = dict(section, **{key: specs[f"{name}.{key}"].default})
        try:
            model.model_validate(trial)
        except ValidationError:
            continue
        section[key] = trial[key]
        return f"{name}: {why}; using the default {trial[key]!r} for {name}.{key}"
    for key in own:
        section[key] = specs[f"{name}.{key}"].default
    return f"{name}: {why}; using the defaults for {', '.join(own) or 'the section'}"


def _node(data: dict[str, Any], parts: tuple[str, ...]) -> dict[str, Any]:
    for part in parts:
        data = data[part]
    return data


def _section_type(parts: tuple[str, ...]) -> type[BaseModel]:
    model: type[BaseModel] = Config
    for part in parts:
        model = model.model_fields[part].annotation   # type: ignore[assignment]
    return model


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write a file so that a crash leaves either the old or the new content, never a torn one."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:                                  # a file where the folder should be
        raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(path.parent)) from None
    for stale in path.parent.glob(f".{path.name}.*.tmp"):   # left by a writer killed mid-write
        with contextlib.suppress(OSError):
            if time.time() - stale.stat().st_mtime > 60:
                stale.unlink()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def config_to_yaml(config: Config) -> str:
    """Our full config as YAML text, sections in the method's order."""
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)   # libyaml's C dumper where present: 3x faster
    return yaml.dump(config.model_dump(mode="json"), Dumper=dumper, sort_keys=False)


def save_config(config: Config, path: str | os.PathLike[str]) -> None:
    """Write our config YAML atomically (temp file, fsync, rename)."""
    atomic_write_text(path, config_to_yaml(config))
