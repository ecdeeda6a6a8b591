"""The building blocks of the config model: a `param()` field with unit, range, help and reference key."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class Section(BaseModel):
    """One concern's parameters; unknown keys are errors, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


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
