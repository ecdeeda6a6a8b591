"""The building blocks of the config model: a `param()` field with unit, range, help and reference key, a
`section()` field holding a sub-section, and the GUI groups (folders) a section sorts its fields into."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict, Field


class Section(BaseModel):
    """One concern's parameters; unknown keys are errors, assignments are validated.

    `groups` are the GUI folders of the section, in order, each with whether it starts open; a field joins one
    with its `group` (a sub-section's fields with it), and a field without one sits in the section's own folder.
    """

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)
    groups: ClassVar[dict[str, bool]] = {}


def section(factory: Callable[[], Section], *, help: str, group: str | None = None, short: str | None = None) -> Any:
    """A field holding a sub-section built by `factory`: its help line, GUI group, and the short name its
    parameters' GUI labels start with (e.g. "G" for the G-SGP kernel)."""
    extra: dict[str, Any] = {}
    if group is not None:
        extra["group"] = group
    if short is not None:
        extra["short"] = short
    return Field(default_factory=factory, description=help, json_schema_extra=extra or None)


def param(default: Any, *, help: str, unit: str = "", ge: float | None = None, le: float | None = None,
          gt: float | None = None, lt: float | None = None, step: float | None = None,
          ros1: str | None = None, group: str | None = None) -> Any:
    """A config field: its default (the reference's), allowed range, unit, one help line and its ROS 1 key.

    `ros1` is the key of the reference node's parameter file (vg_nav.yaml) or of its RGB segmenter's
    dynamic_reconfigure server; `None` means the reference has no such parameter. `step` is a hint for GUI
    sliders. The help line is where a paper symbol (rho_g, k_nav, LNP, ...) is explained, once.
    """
    extra: dict[str, Any] = {"unit": unit}
    if step is not None:
        extra["step"] = step
    if ros1 is not None:
        extra["ros1"] = ros1
    if group is not None:
        extra["group"] = group
    return Field(default, description=help, ge=ge, le=le, gt=gt, lt=lt, json_schema_extra=extra)
