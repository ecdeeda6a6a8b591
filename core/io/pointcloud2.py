"""sensor_msgs/PointCloud2 <-> numpy, vectorised (rosbags has no such helper).

A cloud is `height x width` points; point (r, c) starts at byte `r * row_step + c * point_step` of `data`.
Each `PointField` names a value at a byte offset inside the point, with a datatype (1..8: int8, uint8, int16,
uint16, int32, uint32, float32, float64) and a count; `is_bigendian` gives the byte order. We decode through a
strided numpy view of only the fields we need, so padding, a point_step larger than the fields, big-endian data
(byte-swapped as read), fields we do not read (of any count) and a row_step larger than `width * point_step` cost
nothing extra; x, y and z must have count 1. Colours use the PCL convention: a 32-bit word
0x00RRGGBB stored in a float32 field named `rgb` (RealSense, Gazebo) or a uint32 field `rgba`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import FrameError

DATATYPES: dict[int, str] = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
FLOAT32, FLOAT64, UINT32 = 7, 8, 6
_CODES = {np.dtype(code).str[1:]: number for number, code in DATATYPES.items()}


class PointFieldLike(Protocol):
    """What we read from a sensor_msgs/PointField (a rosbags message or `Field`)."""

    name: str
    offset: int
    datatype: int
    count: int


class PointCloud2Like(Protocol):
    """What we read from a sensor_msgs/PointCloud2 (a rosbags message or `CloudData`)."""

    height: int
    width: int
    fields: list[Any]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: Any


@dataclass(frozen=True)
class Field:
    """One PointField: name, byte offset in the point, datatype code (1..8), count."""

    name: str
    offset: int
    datatype: int
    count: int = 1


@dataclass(frozen=True)
class CloudData:
    """The content of a PointCloud2 message, ready to put into a typestore's message class."""

    height: int
    width: int
    fields: tuple[Field, ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: np.ndarray  # uint8 bytes
    is_dense: bool


def field_names(cloud: PointCloud2Like) -> list[str]:
    """The names of the cloud's fields, in message order."""
    return [str(f.name) for f in cloud.fields]


def has_color(cloud: PointCloud2Like) -> bool:
    """True when the cloud carries a packed colour field (`rgb` or `rgba`)."""
    return bool({"rgb", "rgba"} & set(field_names(cloud)))


def point_count(cloud: PointCloud2Like) -> int:
    """height x width."""
    return int(cloud.height) * int(cloud.width)


def _structured_view(cloud: PointCloud2Like, names: tuple[str, ...]) -> np.ndarray:
    """A (height, width) structured view of the named fields over the cloud's bytes (no copy)."""
    by_name = {str(f.name): f for f in cloud.fields}
    missing = [n for n in names if n not in by_name]
    if missing:
        raise FrameError(f"PointCloud2 has no field {', '.join(missing)} (fields: {', '.join(by_name) or 'none'})")
    height, width = int(cloud.height), int(cloud.width)
    point_step, row_step = int(cloud.point_step), int(cloud.row_step)
    order = ">" if cloud.is_bigendian else "<"
    formats, offsets = [], []
    for name in names:
        f = by_name[name]
        code = DATATYPES.get(int(f.datatype))
        if code is None:
            raise FrameError(f"PointCloud2 field {name!r} has unknown datatype {f.datatype} (expected 1..8)")
        count = max(int(f.count), 1)
        size = np.dtype(code).itemsize * count
        if int(f.offset) < 0 or int(f.offset) + size > point_step:
            raise FrameError(f"PointCloud2 field {name!r} at offset {f.offset} ({size} bytes) does not fit in "
                             f"point_step {point_step}")
        formats.append((order + code, (count,)) if count > 1 else order + code)
        offsets.append(int(f.offset))
    dtype = np.dtype({"names": list(names), "formats": formats, "offsets": offsets, "itemsize": point_step})
    data = np.frombuffer(cloud.data, dtype=np.uint8) if not isinstance(cloud.data, np.ndarray) else cloud.data
    if height * width == 0:
        return np.empty((height, width), dtype=dtype)
    if row_step < width * point_step:
        raise FrameError(f"PointCloud2 row_step {row_step} is smaller than width x point_step = "
                         f"{width} x {point_step}")
    need = (height - 1) * row_step + width * point_step
    if data.size < need:
        raise FrameError(f"PointCloud2 data holds {data.size} bytes, its layout needs {need} "
                         f"({height} x {width} points, point_step {point_step}, row_step {row_step})")
    data = np.ascontiguousarray(data.reshape(-1).view(np.uint8))
    return np.ndarray((height, width), dtype=dtype, buffer=data, strides=(row_step, point_step))


def read_xyz(cloud: PointCloud2Like, *, organized: bool = False) -> np.ndarray:
    """x, y, z of every point as float32 m: (N, 3), or (height, width, 3) with `organized`."""
    view = _structured_view(cloud, ("x", "y", "z"))
    for name in ("x", "y", "z"):
        if view.dtype[name].shape:
            raise FrameError(f"PointCloud2 field {name!r} has count {view.dtype[name].shape[0]}; x, y and z must "
                             f"each hold one value (count 1)")
    out = np.empty((*view.shape, 3), dtype=np.float32)
    for axis, name in enumerate(("x", "y", "z")):
        out[..., axis] = view[name]
    return out if organized else out.reshape(-1, 3)


def read_rgb(cloud: PointCloud2Like) -> np.ndarray:
    """(height, width, 3) uint8 RGB from the packed `rgb` (float32 bits) or `rgba` (uint32) field."""
    name = "rgb" if "rgb" in field_names(cloud) else "rgba"
    view = _structured_view(cloud, (name,))[name]
    if view.dtype.itemsize != 4 or view.ndim != 2:
        raise FrameError(f"PointCloud2 colour field {name!r} must be one 4-byte value, got {view.dtype}")
    raw = np.ascontiguousarray(view)
    packed = raw.view(raw.dtype.str[0] + "u4").astype(np.uint32)
    return np.stack([(packed >> 16) & 0xFF, (packed >> 8) & 0xFF, packed & 0xFF], axis=-1).astype(np.uint8)


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 RGB -> (...,) uint32 words 0x00RRGGBB."""
    rgb = np.asarray(rgb, dtype=np.uint32)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def encode_cloud(points: np.ndarray, *, rgb: np.ndarray | None = None, dtype: Any = np.float32,
                 big_endian: bool = False, point_step: int | None = None, row_step: int | None = None,
                 rgb_field: str = "rgb") -> CloudData:
    """Points (N, 3) or organized (H, W, 3) in m -> PointCloud2 content; x, y, z first, then the packed colour.

    `dtype` float32 or float64 for x, y, z; `point_step` and `row_step` may exceed the packed sizes (padding).
    `rgb` (same leading shape, uint8) goes into a float32 field `rgb` (or a uint32 field named `rgb_field`).
    """
    points = np.asarray(points)
    if points.ndim == 2:
        points = points[None]
    if points.ndim != 3 or points.shape[-1] != 3:
        raise FrameError(f"points: expected N x 3 or H x W x 3, got {' x '.join(map(str, points.shape))}")
    height, width = points.shape[:2]
    scalar = np.dtype(dtype)
    order = ">" if big_endian else "<"
    code = _CODES[scalar.str[1:]]
    fields = [Field(name, i * scalar.itemsize, code) for i, name in enumerate(("x", "y", "z"))]
    names, formats, offsets = ["x", "y", "z"], [order + scalar.str[1:]] * 3, [f.offset for f in fields]
    packed_size = 3 * scalar.itemsize
    if rgb is not None:
        datatype = FLOAT32 if rgb_field == "rgb" else UINT32
        fields.append(Field(rgb_field, packed_size, datatype))
        names.append(rgb_field)
        formats.append(order + "u4")
        offsets.append(packed_size)
        packed_size += 4
    step = packed_size if point_step is None else int(point_step)
    if step < packed_size:
        raise FrameError(f"point_step {step} is smaller than the fields' {packed_size} bytes")
    rstep = width * step if row_step is None else int(row_step)
    if rstep < width * step:
        raise FrameError(f"row_step {rstep} is smaller than width x point_step = {width} x {step}")
    point_dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    buffer = np.zeros(height * rstep, dtype=np.uint8)
    view = np.ndarray((height, width), dtype=point_dtype, buffer=buffer, strides=(rstep, step))
    for axis, name in enumerate(("x", "y", "z")):
        view[name] = points[..., axis]
    if rgb is not None:
        rgb = np.asarray(rgb, dtype=np.uint8).reshape(height, width, 3)
        view[rgb_field] = pack_rgb(rgb)
    dense = bool(np.all(np.isfinite(points)))
    return CloudData(height, width, tuple(fields), big_endian, step, rstep, buffer, dense)
