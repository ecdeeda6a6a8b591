"""PointCloud2 and Image decoding against hand-packed bytes, and encode/decode round trips over layouts."""

from __future__ import annotations

import struct
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import FrameError
from core.io.images import (
    compressed_labels,
    compressed_rgb,
    encode_image,
    image_depth,
    image_labels,
    image_rgb,
    intrinsics_from_info,
)
from core.io.pointcloud2 import Field, encode_cloud, read_rgb, read_xyz


def hand_packed_cloud() -> tuple[SimpleNamespace, np.ndarray, np.ndarray]:
    """A 2 x 2 big-endian cloud: intensity f4 @0, x y z f8 @8/16/24, rgb (f4 bits) @32, ring u2 @36,
    point_step 40 (2 bytes of padding), row_step 96 (16 bytes at the end of each row)."""
    xyz = np.array([[[1.5, -2.25, 3.0], [np.nan, 0.0, 1e-3]], [[-7.0, 8.5, -0.5], [100.25, 1.0, 2.0]]])
    rgb = np.array([[[255, 0, 10], [1, 2, 3]], [[40, 50, 60], [200, 100, 0]]], dtype=np.uint8)
    data = bytearray(2 * 96)
    for r in range(2):
        for c in range(2):
            base = r * 96 + c * 40
            struct.pack_into(">f", data, base, 0.5)
            struct.pack_into(">ddd", data, base + 8, *xyz[r, c])
            word = (int(rgb[r, c, 0]) << 16) | (int(rgb[r, c, 1]) << 8) | int(rgb[r, c, 2])
            struct.pack_into(">I", data, base + 32, word)  # the bits of a float32 field, as PCL stores them
            struct.pack_into(">H", data, base + 36, r)
    fields = [Field("intensity", 0, 7), Field("x", 8, 8), Field("y", 16, 8), Field("z", 24, 8), Field("rgb", 32, 7),
              Field("ring", 36, 4)]
    cloud = SimpleNamespace(height=2, width=2, fields=fields, is_bigendian=True, point_step=40, row_step=96,
                            data=np.frombuffer(bytes(data), np.uint8))
    return cloud, xyz, rgb


def test_decoder_reads_hand_packed_big_endian_padded_bytes() -> None:
    cloud, xyz, rgb = hand_packed_cloud()
    np.testing.assert_array_equal(read_xyz(cloud, organized=True), xyz.astype(np.float32))
    np.testing.assert_array_equal(read_xyz(cloud), xyz.reshape(-1, 3).astype(np.float32))
    np.testing.assert_array_equal(read_rgb(cloud), rgb)


def test_decoder_reads_little_endian_uint32_rgba() -> None:
    data = bytearray(16 * 3)
    for i in range(3):
        struct.pack_into("<fffI", data, 16 * i, i, 2 * i, 3 * i, (i << 16) | (7 << 8) | 9)
    cloud = SimpleNamespace(height=1, width=3, fields=[Field("x", 0, 7), Field("y", 4, 7), Field("z", 8, 7),
                                                       Field("rgba", 12, 6)],
                            is_bigendian=False, point_step=16, row_step=48, data=bytes(data))
    np.testing.assert_array_equal(read_xyz(cloud), [[0, 0, 0], [1, 2, 3], [2, 4, 6]])
    np.testing.assert_array_equal(read_rgb(cloud)[0], [[0, 7, 9], [1, 7, 9], [2, 7, 9]])


@settings(max_examples=40, deadline=None)
@given(height=st.integers(1, 4), width=st.integers(1, 5), double=st.booleans(), big=st.booleans(),
       pad=st.integers(0, 12), row_pad=st.integers(0, 20), color=st.booleans(), seed=st.integers(0, 2**16))
def test_encode_decode_round_trip_over_layouts(height: int, width: int, double: bool, big: bool, pad: int,
                                               row_pad: int, color: bool, seed: int) -> None:
    rng = np.random.default_rng(seed)
    points = rng.normal(0, 10, (height, width, 3)).astype(np.float64 if double else np.float32)
    points[rng.random((height, width)) < 0.2] = np.nan
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8) if color else None
    packed = 3 * (8 if double else 4) + (4 if color else 0)
    cloud = encode_cloud(points, rgb=rgb, dtype=points.dtype, big_endian=big, point_step=packed + pad,
                         row_step=width * (packed + pad) + row_pad)
    np.testing.assert_array_equal(read_xyz(cloud, organized=True), points.astype(np.float32))
    if color:
        np.testing.assert_array_equal(read_rgb(cloud), rgb)


def test_decode_100k_points_is_a_view_not_a_loop() -> None:
    points = np.random.default_rng(0).normal(size=(100_000, 3)).astype(np.float32)
    np.testing.assert_array_equal(read_xyz(encode_cloud(points, point_step=32)), points)


@pytest.mark.parametrize(("change", "needle"), [
    ({"fields": [Field("x", 0, 7), Field("y", 4, 7)]}, "PointCloud2 has no field z (fields: x, y)"),
    ({"fields": [Field("x", 0, 7), Field("y", 4, 7), Field("z", 8, 9)]}, "field 'z' has unknown datatype 9"),
    ({"point_step": 10, "row_step": 40}, "field 'z' at offset 8 (4 bytes) does not fit in point_step 10"),
    ({"row_step": 30}, "row_step 30 is smaller than width x point_step = 4 x 12"),
    ({"data": np.zeros(40, np.uint8)}, "data holds 40 bytes, its layout needs 48"),
])
def test_inconsistent_layouts_are_named(change: dict, needle: str) -> None:
    good = encode_cloud(np.zeros((4, 3)))
    cloud = SimpleNamespace(**{**good.__dict__, **change})
    with pytest.raises(FrameError) as info:
        read_xyz(cloud)
    assert needle in str(info.value)


def image(pixels: np.ndarray, encoding: str, *, big: bool = False, pad: int = 0) -> SimpleNamespace:
    array = np.ascontiguousarray(pixels.astype(pixels.dtype.newbyteorder(">")) if big else pixels)
    rows = array.reshape(array.shape[0], -1).view(np.uint8)
    rows = np.concatenate([rows, np.full((rows.shape[0], pad), 0xAB, np.uint8)], axis=1)
    return SimpleNamespace(height=array.shape[0], width=array.shape[1], encoding=encoding, is_bigendian=int(big),
                           step=rows.shape[1], data=rows.reshape(-1).tobytes())


def test_colour_encodings() -> None:
    rgb = np.random.default_rng(1).integers(0, 256, (3, 5, 3), dtype=np.uint8)
    np.testing.assert_array_equal(image_rgb(image(rgb, "rgb8", pad=3)), rgb)
    np.testing.assert_array_equal(image_rgb(image(rgb[..., ::-1].copy(), "bgr8")), rgb)
    rgba = np.concatenate([rgb, np.full((3, 5, 1), 7, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_rgb(image(rgba, "rgba8")), rgb)
    np.testing.assert_array_equal(image_rgb(image(rgb[..., 0].copy(), "mono8", pad=1)),
                                  np.repeat(rgb[..., :1], 3, axis=2))


def test_depth_encodings() -> None:
    mm = np.array([[0, 1, 65535], [1234, 500, 7]], dtype=np.uint16)
    for big in (False, True):
        np.testing.assert_array_equal(image_depth(image(mm, "16UC1", big=big, pad=2)),
                                      (mm / 1000.0).astype(np.float32))
    metres = np.array([[0.5, np.nan], [3.25, 0.0]], dtype=np.float32)
    np.testing.assert_array_equal(image_depth(image(metres, "32FC1", big=True)), metres)
    step, data = encode_image(np.array([[1.2344, np.nan], [-1.0, 70.0]]), "16UC1")
    assert step == 4 and np.frombuffer(data.tobytes(), "<u2").tolist() == [1234, 0, 0, 0]


def test_label_encodings() -> None:
    ids = np.array([[0, 1], [2, 300]], dtype=np.uint16)
    np.testing.assert_array_equal(image_labels(image(ids, "mono16", big=True)), ids.astype(np.int32))
    np.testing.assert_array_equal(image_labels(image(ids.astype(np.uint8) % 3, "mono8")), ids % 256 % 3)


def test_compressed_images_decode_like_opencv() -> None:
    rgb = np.random.default_rng(2).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    for ext, fmt in ((".png", "png"), (".jpg", "rgb8; jpeg compressed bgr8")):
        ok, buffer = cv2.imencode(ext, rgb[..., ::-1])
        assert ok
        expected = cv2.imdecode(buffer, cv2.IMREAD_COLOR)[..., ::-1]
        np.testing.assert_array_equal(compressed_rgb(SimpleNamespace(format=fmt, data=buffer.tobytes())), expected)
    labels = np.array([[0, 1, 2], [2, 1, 0]], np.uint8)
    ok, buffer = cv2.imencode(".png", labels)
    np.testing.assert_array_equal(compressed_labels(SimpleNamespace(format="png", data=buffer.tobytes())), labels)


@pytest.mark.parametrize(("call", "needle"), [
    (lambda: image_rgb(image(np.zeros((2, 2, 2), np.uint8), "yuv422")), "colour image encoding 'yuv422' is not "
                                                                         "supported"),
    (lambda: image_depth(image(np.zeros((2, 2), np.uint8), "mono8")), "depth image encoding 'mono8'"),
    (lambda: image_rgb(SimpleNamespace(height=2, width=3, encoding="rgb8", is_bigendian=0, step=4,
                                       data=b"\x00" * 24)), "image step 4 is smaller than width x pixel size = 9"),
    (lambda: image_rgb(SimpleNamespace(height=2, width=3, encoding="rgb8", is_bigendian=0, step=9,
                                       data=b"\x00" * 10)), "image data holds 10 bytes"),
    (lambda: compressed_rgb(SimpleNamespace(format="tiff", data=b"x")), "format 'tiff' is not supported"),
    (lambda: compressed_rgb(SimpleNamespace(format="jpeg", data=b"not a jpeg")), "cannot be decoded: corrupt"),
    (lambda: intrinsics_from_info(SimpleNamespace(k=np.zeros(9), height=1, width=1), ros1=False),
     "CameraInfo K is not a valid pinhole matrix"),
])
def test_bad_images_are_named(call, needle: str) -> None:
    with pytest.raises(FrameError) as info:
        call()
    assert needle in str(info.value)
