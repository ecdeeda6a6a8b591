"""sensor_msgs/Image, CompressedImage and CameraInfo <-> numpy (colour, depth in metres, class-id labels).

Encodings read: colour rgb8, bgr8, rgba8, bgra8, mono8 (grey, repeated into three channels), 8UC3 (as bgr8);
depth 16UC1 / mono16 (millimetres) and 32FC1 (metres); labels mono8, 8UC1, mono16, 16UC1, 32SC1. Compressed
images: any `format` naming jpeg/jpg or png (image_transport writes e.g. "rgb8; jpeg compressed bgr8"); OpenCV
decodes them to BGR, which we turn into RGB. Rows may be padded (`step` larger than width x pixel size) and
multi-byte data may be big-endian.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import cv2
import numpy as np

from ..errors import FrameError

# encoding -> (numpy dtype, channels)
ENCODINGS: dict[str, tuple[str, int]] = {
    "rgb8": ("u1", 3), "bgr8": ("u1", 3), "rgba8": ("u1", 4), "bgra8": ("u1", 4), "mono8": ("u1", 1),
    "8UC1": ("u1", 1), "8UC3": ("u1", 3), "mono16": ("u2", 1), "16UC1": ("u2", 1), "32FC1": ("f4", 1),
    "32SC1": ("i4", 1),
}
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", "8UC3")
DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
LABEL_ENCODINGS = ("mono8", "8UC1", "mono16", "16UC1", "32SC1")
MM_PER_M = 1000.0


class ImageLike(Protocol):
    """What we read from a sensor_msgs/Image."""

    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: Any


class CompressedImageLike(Protocol):
    """What we read from a sensor_msgs/CompressedImage."""

    format: str
    data: Any


def image_array(image: ImageLike) -> np.ndarray:
    """The pixels of an Image in their stored type: (H, W) or (H, W, C)."""
    encoding = str(image.encoding)
    if encoding not in ENCODINGS:
        raise FrameError(f"image encoding {encoding!r} is not supported (supported: {', '.join(ENCODINGS)})")
    code, channels = ENCODINGS[encoding]
    height, width, step = int(image.height), int(image.width), int(image.step)
    dtype = np.dtype(code).newbyteorder(">" if image.is_bigendian else "<")
    row = width * channels * dtype.itemsize
    if height * width == 0:
        raise FrameError(f"image is empty ({width} x {height})")
    if step < row:
        raise FrameError(f"image step {step} is smaller than width x pixel size = {row} ({encoding})")
    data = np.frombuffer(image.data, dtype=np.uint8) if not isinstance(image.data, np.ndarray) else image.data
    if data.size < (height - 1) * step + row:
        raise FrameError(f"image data holds {data.size} bytes, {width} x {height} {encoding} with step {step} "
                         f"needs {(height - 1) * step + row}")
    buffer = np.ascontiguousarray(data.reshape(-1).view(np.uint8))
    rows = np.ndarray((height, row), dtype=np.uint8, buffer=buffer, strides=(step, 1))
    pixels = np.ascontiguousarray(rows).view(dtype).astype(dtype.newbyteorder("="))
    return pixels.reshape(height, width, channels) if channels > 1 else pixels.reshape(height, width)


def _encoding(image: ImageLike, supported: Sequence[str], kind: str) -> str:
    """The image's encoding; FrameError naming the supported ones when it is not among them."""
    encoding = str(image.encoding)
    if encoding not in supported:
        raise FrameError(f"{kind} image encoding {encoding!r} is not supported (supported: {', '.join(supported)})")
    return encoding


def image_rgb(image: ImageLike) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a colour Image."""
    encoding = _encoding(image, COLOR_ENCODINGS, "colour")
    pixels = image_array(image)
    if pixels.ndim == 2:
        return np.repeat(pixels[..., None], 3, axis=2)
    if encoding in ("bgr8", "bgra8", "8UC3"):
        return np.ascontiguousarray(pixels[..., 2::-1])
    return np.ascontiguousarray(pixels[..., :3])


def image_depth(image: ImageLike) -> np.ndarray:
    """(H, W) float32 depth in m from a 16UC1/mono16 (mm) or 32FC1 (m) Image; 0 stays 0 (no return)."""
    encoding = _encoding(image, DEPTH_ENCODINGS, "depth")
    pixels = image_array(image)
    if encoding == "32FC1":
        return pixels.astype(np.float32)
    return (pixels.astype(np.float64) / MM_PER_M).astype(np.float32)


def image_labels(image: ImageLike) -> np.ndarray:
    """(H, W) int32 class ids from a mono8/8UC1/mono16/16UC1/32SC1 Image."""
    _encoding(image, LABEL_ENCODINGS, "label")
    return image_array(image).astype(np.int32)


def _decode_compressed(image: CompressedImageLike, flags: int) -> np.ndarray:
    fmt = str(image.format).lower()
    if not any(name in fmt for name in ("jpeg", "jpg", "png")):
        raise FrameError(f"compressed image format {image.format!r} is not supported (jpeg or png)")
    data = np.frombuffer(image.data, dtype=np.uint8) if not isinstance(image.data, np.ndarray) else image.data
    if data.size == 0:
        raise FrameError("compressed image is empty")
    pixels = cv2.imdecode(np.ascontiguousarray(data.reshape(-1).view(np.uint8)), flags)
    if pixels is None:
        raise FrameError(f"compressed image ({image.format}) cannot be decoded: corrupt data")
    return pixels


def compressed_rgb(image: CompressedImageLike) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a jpeg/png CompressedImage."""
    pixels = _decode_compressed(image, cv2.IMREAD_COLOR)
    return np.ascontiguousarray(pixels[..., ::-1])


def compressed_labels(image: CompressedImageLike) -> np.ndarray:
    """(H, W) int32 class ids from a single-channel png CompressedImage."""
    pixels = _decode_compressed(image, cv2.IMREAD_UNCHANGED)
    if pixels.ndim != 2:
        raise FrameError(f"compressed label image must have one channel, got {pixels.shape[2]}")
    return pixels.astype(np.int32)


def encode_image(pixels: np.ndarray, encoding: str) -> tuple[int, np.ndarray]:
    """Pixels -> (step, data bytes) of an Image with `encoding` (little-endian, rows unpadded).

    rgb images are given as (H, W, 3) RGB and reordered for bgr8; depth for 16UC1 is given in m and stored in
    mm (rounded; NaN, negative and out-of-range values become 0 = no return); 32FC1 in m is stored as is.
    """
    if encoding in ("rgb8", "bgr8"):
        array = np.asarray(pixels, dtype=np.uint8)
        array = array[..., ::-1] if encoding == "bgr8" else array
    elif encoding in ("mono8", "8UC1"):
        array = np.asarray(pixels, dtype=np.uint8)
    elif encoding == "16UC1" and np.asarray(pixels).dtype.kind == "f":
        mm = np.asarray(pixels, dtype=np.float64) * MM_PER_M
        valid = np.isfinite(mm) & (mm > 0) & (mm < 65535.5)
        array = np.where(valid, np.rint(np.where(valid, mm, 0.0)), 0.0).astype("<u2")
    elif encoding in ("16UC1", "mono16"):
        array = np.asarray(pixels).astype("<u2")
    elif encoding == "32FC1":
        array = np.asarray(pixels, dtype="<f4")
    elif encoding == "32SC1":
        array = np.asarray(pixels, dtype="<i4")
    else:
        raise FrameError(f"cannot write image encoding {encoding!r}")
    array = np.ascontiguousarray(array)
    step = array.nbytes // array.shape[0] if array.shape[0] else 0
    return step, array.reshape(-1).view(np.uint8).copy()


def encode_compressed(pixels: np.ndarray, fmt: str) -> bytes:
    """(H, W, 3) uint8 RGB or (H, W) uint8/uint16 -> jpeg or png bytes (OpenCV writes BGR)."""
    array = np.asarray(pixels)
    if array.ndim == 3:
        array = np.ascontiguousarray(array[..., ::-1])
    ext = {"jpeg": ".jpg", "jpg": ".jpg", "png": ".png"}.get(fmt)
    if ext is None:
        raise FrameError(f"cannot write compressed image format {fmt!r} (jpeg or png)")
    ok, buffer = cv2.imencode(ext, array)
    if not ok:
        raise FrameError(f"OpenCV could not encode a {array.shape} {array.dtype} image as {fmt}")
    return buffer.tobytes()


def intrinsics_from_info(info: Any, *, ros1: bool) -> tuple[np.ndarray, tuple[int, int]]:
    """A CameraInfo -> (3 x 3 K, (height, width)); ROS 1 names the matrix `K`, ROS 2 `k`."""
    k = np.asarray(info.K if ros1 else info.k, dtype=np.float64)
    if k.size != 9 or not np.all(np.isfinite(k)) or k[0] <= 0 or k[4] <= 0:
        raise FrameError(f"CameraInfo K is not a valid pinhole matrix: {k.tolist()}")
    return k.reshape(3, 3), (int(info.height), int(info.width))
