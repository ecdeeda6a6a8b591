"""A study's search space: one `Dimension` per config parameter, checked against the config model's own range.

    planner.k_nav=0.5:0.9          a linear range (float, or int for an int parameter)
    visual.nsgp.lengthscale=0.1:10:log   a log range (both ends > 0)
    planner.mode=G,V               a list of choices (each a YAML value: numbers, true/false, strings)

A range must lie inside the parameter's declared interval (core/config's ParamSpec: ge/le, open or closed); a
list's every value must validate as the parameter would in a config file. Booleans, strings and Literal
parameters take lists only.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import yaml

from ..config import Config, ParamSpec, iter_params, with_changes
from ..errors import ConfigError

# Parameters a study sets itself (its mode) or that do not change a trial (the file format's version).
NOT_TUNABLE = {"planner.mode": "the study's --mode sets it", "version": "the config file's format version"}


class SpaceError(ConfigError):
    """A search space that cannot be searched: an unknown path, a range outside the model's, an empty space."""


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: a range [low, high] (linear or log; int for an int parameter) or a list of choices."""

    path: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple[Any, ...] | None = None

    def suggest(self, trial: Any) -> Any:
        """The value an Optuna trial picks for this parameter."""
        if self.choices is not None:
            return trial.suggest_categorical(self.path, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.path, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.path, float(self.low), float(self.high), log=self.log)

    def text(self) -> str:
        """The dimension as the --param text that gives it, e.g. 'planner.k_nav=0.5:0.9'."""
        if self.choices is not None:
            return f"{self.path}=" + ",".join(json.dumps(c) for c in self.choices)
        low, high = (int(self.low), int(self.high)) if self.integer else (self.low, self.high)
        return f"{self.path}={low}:{high}" + (":log" if self.log else "")


@cache
def _specs() -> dict[str, ParamSpec]:
    return {spec.path: spec for spec in iter_params(Config())}


def _number(text: str, what: str, path: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SpaceError(f"--param {path}: {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SpaceError(f"--param {path}: {what} {text!r} is not a finite number")
    return value


def parse_param(text: str) -> Dimension:
    """A Dimension from 'PATH=LOW:HIGH[:log]' or 'PATH=a,b,c', checked against the config model (SpaceError)."""
    path, sep, value = text.partition("=")
    path, value = path.strip(), value.strip()
    if not sep or not path or not value:
        raise SpaceError(f"--param {text!r}: expected PATH=LOW:HIGH[:log] or PATH=a,b,c (e.g. planner.k_nav=0.5:0.9)")
    spec = _spec(path)
    if ":" in value and "," not in value:
        parts = value.split(":")
        if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2].strip().lower() not in ("log", "linear")):
            raise SpaceError(f"--param {path}: {value!r} is not LOW:HIGH or LOW:HIGH:log")
        log = len(parts) == 3 and parts[2].strip().lower() == "log"
        return _range(spec, _number(parts[0], "low", path), _number(parts[1], "high", path), log)
    try:
        choices = tuple(yaml.safe_load(part.strip()) for part in value.split(","))
    except yaml.YAMLError:
        raise SpaceError(f"--param {path}: {value!r} is not a list of values a,b,c") from None
    return _choices(spec, choices)


def _spec(path: str) -> ParamSpec:
    if path in NOT_TUNABLE:
        raise SpaceError(f"--param {path}: not searchable ({NOT_TUNABLE[path]})")
    spec = _specs().get(path)
    if spec is None:
        near = difflib.get_close_matches(path, list(_specs()), n=3)
        hint = f" (did you mean {', '.join(near)}?)" if near else ""
        raise SpaceError(f"--param {path}: unknown parameter{hint}")
    return spec


def _range(spec: ParamSpec, low: float, high: float, log: bool) -> Dimension:
    path = spec.path
    if spec.annotation not in (int, float):
        raise SpaceError(f"--param {path}: a {getattr(spec.annotation, '__name__', spec.annotation)} parameter "
                         "takes a list of values (PATH=a,b), not a range")
    if not low < high:
        raise SpaceError(f"--param {path}: low {low:g} must be below high {high:g} (for one value use --set)")
    integer = spec.annotation is int
    if integer and (low != int(low) or high != int(high)):
        raise SpaceError(f"--param {path}: an int parameter takes whole-number ends, not {low:g}:{high:g}")
    below = spec.ge is not None and (low < spec.ge or (spec.lower_open and low == spec.ge))
    above = spec.le is not None and (high > spec.le or (spec.upper_open and high == spec.le))
    if below or above:
        raise SpaceError(f"--param {path}: {low:g}:{high:g} is outside the parameter's range {spec.range_text()}")
    if log and low <= 0:
        raise SpaceError(f"--param {path}: a log range needs low > 0, not {low:g}")
    return Dimension(path, low=low, high=high, log=log, integer=integer)


def _choices(spec: ParamSpec, choices: tuple[Any, ...]) -> Dimension:
    if len(set(map(repr, choices))) != len(choices):
        raise SpaceError(f"--param {spec.path}: a value is listed twice in {list(choices)}")
    for choice in choices:
        if isinstance(choice, (list, dict)) or choice is None:
            raise SpaceError(f"--param {spec.path}: {choice!r} is not a single value")
        try:
            with_changes(Config(), {spec.path: choice})
        except ConfigError as exc:
            raise SpaceError(f"--param {spec.path}: {choice!r} is not allowed ({str(exc).removeprefix('change: ')})"
                             ) from None
    return Dimension(spec.path, choices=choices)


def check_space(dimensions: Sequence[Dimension]) -> tuple[Dimension, ...]:
    """The space as a tuple; SpaceError when it is empty or names a parameter twice."""
    if not dimensions:
        raise SpaceError("the search space is empty: give at least one --param PATH=LOW:HIGH or PATH=a,b,c")
    paths = [d.path for d in dimensions]
    twice = sorted({p for p in paths if paths.count(p) > 1})
    if twice:
        raise SpaceError(f"--param {', '.join(twice)}: given more than once")
    return tuple(dimensions)


def parse_space(texts: Iterable[str]) -> tuple[Dimension, ...]:
    """The checked space of --param texts."""
    return check_space([parse_param(text) for text in texts])


def grid_of(space: Sequence[Dimension]) -> dict[str, list[Any]]:
    """{path: values} of a space whose every dimension is a list (the grid sampler's input); SpaceError otherwise."""
    ranges = [d.path for d in space if d.choices is None]
    if ranges:
        raise SpaceError(f"the grid sampler needs a list of values for every parameter (PATH=a,b,c); "
                         f"{', '.join(ranges)} {'is a range' if len(ranges) == 1 else 'are ranges'}")
    return {d.path: list(d.choices or ()) for d in space}
