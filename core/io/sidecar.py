"""The JSON sidecar of plain-file frames: pose, goal, intrinsics, extrinsics, class names, stamp, depth scale.

    {"stamp": 12.5,                                    seconds
     "pose": [[...4 x 4...]] or {"position": [x, y, z], "orientation": [qx, qy, qz, qw]},   world <- base
     "goal": [x, y],                                   world, m
     "intrinsics": [[...3 x 3...]] or {"fx": .., "fy": .., "cx": .., "cy": ..},   pixels
     "T_base_lidar": 4 x 4 or position/orientation,  "T_base_camera": ... (base <- camera optical frame),
     "class_names": ["grass", "mud"],  "depth_scale_m": 0.001,  "lidar_shape": [16, 1800],  "rate_hz": 10}

A folder's `sequence.json` gives defaults for every frame; `<n>.json` (or `<stem>.json` beside a file) overrides
them. Unknown fields and wrong values are errors that name the file and the field.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..errors import SourceError
from ..transforms import make_transform, quaternion_matrix


class _Placement(BaseModel):
    model_config = ConfigDict(extra="forbid")
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = Field(description="quaternion x, y, z, w")


class _Pinhole(BaseModel):
    model_config = ConfigDict(extra="forbid")
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float


Matrix4 = tuple[tuple[float, float, float, float], tuple[float, float, float, float],
                tuple[float, float, float, float], tuple[float, float, float, float]]
Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


class Sidecar(BaseModel):
    """Every field a sidecar may hold (all optional)."""

    model_config = ConfigDict(extra="forbid")
    stamp: float | None = None
    pose: Matrix4 | _Placement | None = None
    goal: tuple[float, float] | None = None
    intrinsics: Matrix3 | _Pinhole | None = None
    T_base_lidar: Matrix4 | _Placement | None = None
    T_base_camera: Matrix4 | _Placement | None = None
    class_names: list[str] | None = None
    depth_scale_m: float | None = Field(default=None, gt=0)
    lidar_shape: tuple[int, int] | None = None
    rate_hz: float | None = Field(default=None, gt=0)

    @field_validator("class_names")
    @classmethod
    def _names(cls, value: list[str] | None) -> list[str] | None:
        if value is not None and not value:
            raise ValueError("must name at least one class")
        return value

    def merged(self, override: Sidecar) -> Sidecar:
        """These values with `override`'s set fields on top."""
        return Sidecar.model_validate({**self.model_dump(exclude_none=True),
                                       **override.model_dump(exclude_none=True)})

    def transform(self, name: str) -> np.ndarray | None:
        """pose / T_base_lidar / T_base_camera as a 4 x 4, or None when unset."""
        value = getattr(self, name)
        if value is None:
            return None
        if isinstance(value, _Placement):
            return make_transform(quaternion_matrix(*value.orientation), value.position)
        return np.array(value, dtype=np.float64)

    def camera_matrix(self) -> np.ndarray | None:
        """The 3 x 3 intrinsics, or None when unset."""
        if self.intrinsics is None:
            return None
        if isinstance(self.intrinsics, _Pinhole):
            k = self.intrinsics
            return np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
        return np.array(self.intrinsics, dtype=np.float64)


_EXPECTED = {"pose": "a 4 x 4 matrix or {position, orientation}", "T_base_lidar": "a 4 x 4 matrix or {position, "
             "orientation}", "T_base_camera": "a 4 x 4 matrix or {position, orientation}",
             "intrinsics": "a 3 x 3 matrix or {fx, fy, cx, cy}", "goal": "[x, y]", "lidar_shape": "[rows, columns]"}


def _describe(error: dict[str, Any]) -> str:
    location = ".".join(str(p) for p in error.get("loc", ()) if not str(p).startswith(("tuple[", "_")))
    if error.get("type") == "extra_forbidden":
        known = ", ".join(Sidecar.model_fields)
        return f"unknown field {location!r} (known: {known})"
    expected = _EXPECTED.get(str(error["loc"][0]) if error.get("loc") else "")
    hint = f"; expected {expected}" if expected else ""
    return f"field {location!r}: {error.get('msg', 'invalid')} (got {error.get('input')!r}{hint})"


def read_sidecar(path: Path) -> Sidecar:
    """Parse and validate a sidecar file; SourceError names the file and the first bad field."""
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise SourceError(f"cannot read sidecar ({exc.strerror})", path=str(path)) from None
    except json.JSONDecodeError as exc:
        raise SourceError(f"sidecar is not valid JSON ({exc})", path=str(path)) from None
    if not isinstance(data, dict):
        raise SourceError(f"sidecar must be a JSON object, got {type(data).__name__}", path=str(path))
    try:
        return Sidecar.model_validate(data)
    except ValidationError as exc:
        problems = []
        for name in dict.fromkeys(str(e["loc"][0]) for e in exc.errors()):
            errors = [e for e in exc.errors() if str(e["loc"][0]) == name]
            # a union field (matrix or object) reports each alternative: keep the one of the input's kind
            kind = "_" if isinstance(data.get(name), dict) else "tuple"
            chosen = [e for e in errors if len(e["loc"]) < 2 or str(e["loc"][1]).startswith(kind)] or errors
            problems.append(_describe(chosen[0]))
        raise SourceError("sidecar " + "; ".join(problems), path=str(path)) from None
