"""Bad input: every problem is a SourceError naming the file, topic or frame and what was wrong; `vgnav frames`
exits 2 with one line on stderr and no traceback; a partly broken bag yields its readable frames."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import sqlite3
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_io_bags import H, K, Msgs, W, bag_path, tiny_frame, write_bag, write_frames

import app.cli
from core.io import SourceError, open_source
from core.io.pointcloud2 import Field, encode_cloud


def vgnav(capture: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: str,
          *argv: str) -> tuple[int, str, str]:
    """Run `vgnav COMMAND ...` through the real dispatcher (only this command registered)."""
    monkeypatch.setattr(app.cli, "COMMANDS", (command,))
    code = app.cli.main([command, *argv])
    out, err = capture.readouterr()
    return code, out, err


def frames_cli(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *argv: str) -> tuple[int, str,
                                                                                                           str]:
    """Run `vgnav frames ...` through the real dispatcher."""
    return vgnav(capsys, monkeypatch, "frames", *argv)


def assert_user_error(code: int, err: str, *needles: str, command: str = "frames") -> None:
    """Exit status 2, one error line (after any progress lines), the needles in it, no traceback."""
    assert code == 2
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if not line.startswith("indexing ")]
    assert len(lines) == 1 and lines[0].startswith(f"vgnav {command}: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def refuse(monkeypatch: pytest.MonkeyPatch, method: str, refused: Callable[..., bool]) -> None:
    """pathlib.Path.<method> raises PermissionError where `refused(path, *args)`, as mode 000 does for a user that
    is not root (chmod does not stop root, who may run these tests)."""
    original = getattr(Path, method)

    def guarded(self: Path, *args: Any, **kwargs: Any) -> Any:
        if refused(self, *args):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Path, method, guarded)


def big_frames(count: int) -> list:
    """Frames of 25k points (300 kB each), so an MCAP bag of them has several 1 MiB chunks."""
    rng = np.random.default_rng(0)
    return [dataclasses.replace(tiny_frame(i, organized=False), lidar_points=rng.normal(0, 9, (25_000, 3)))
            for i in range(count)]


# -- damaged containers -----------------------------------------------------------------------------------------
def test_truncated_ros1_bag_says_reindex(tmp_path: Path, capsys, monkeypatch) -> None:
    path = write_frames([tiny_frame(i) for i in range(3)], tmp_path / "run.bag", "ros1")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match=r"run\.bag.*(truncated|not indexed).*rosbag reindex"):
        open_source(path, progress=False)
    assert_user_error(*frames_cli(capsys, monkeypatch, str(path))[::2], "run.bag", "reindex")


def test_unindexed_ros1_bag_says_it_needs_reindexing(tmp_path: Path) -> None:
    path = write_frames([tiny_frame(0)], tmp_path / "open.bag", "ros1")
    data = bytearray(path.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at: at + 8] = bytes(8)
    path.write_bytes(bytes(data))
    with pytest.raises(SourceError, match=r"file .*open\.bag: cannot open bag: the ROS 1 bag is not indexed.*"
                                          r"rosbag reindex"):
        open_source(path, progress=False)


@pytest.mark.parametrize(("content", "needle"), [(b"", "empty"), (b"not a bag at all\n" * 10, "bad magic")])
def test_garbage_bag_files(tmp_path: Path, content: bytes, needle: str) -> None:
    path = tmp_path / "junk.bag"
    path.write_bytes(content)
    with pytest.raises(SourceError, match=rf"junk\.bag.*{needle}"):
        open_source(path, progress=False)


def test_corrupt_sqlite_database(tmp_path: Path) -> None:
    path = write_frames([tiny_frame(0)], tmp_path / "b2", "sqlite3")
    (path / "b2.db3").write_bytes(b"\x00garbage" * 100)
    with pytest.raises(SourceError, match=r"b2.*not a readable ROS 2 sqlite3 database"):
        open_source(path, progress=False)


def test_mcap_without_footer_yields_the_complete_chunks(tmp_path: Path, capsys, monkeypatch) -> None:
    frames = big_frames(8)
    path = write_frames(frames, tmp_path / "cut", "mcap")
    mcap = path / "cut.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])
    with open_source(path, progress=False) as src:
        assert 1 <= len(src) < 8
        for i in range(len(src)):
            np.testing.assert_array_equal(src[i].lidar_points, frames[i].lidar_points.astype(np.float32))
        warnings = " ".join(src.describe()["warnings"])
    assert "cut.mcap: MCAP footer/summary missing" in warnings and "read " in warnings
    code, out, _ = frames_cli(capsys, monkeypatch, str(path), "--json")
    assert code == 0 and json.loads(out)["frames"] == len(src)


def test_mcap_without_summary_reads_by_scanning(tmp_path: Path) -> None:
    frames = [tiny_frame(i) for i in range(3)]
    path = write_frames(frames, tmp_path / "nosum", "mcap")
    mcap = path / "nosum.mcap"
    data = mcap.read_bytes()
    assert data[-37] == 0x02  # the footer record: op, length 20, summary start, summary offset start, crc, magic
    mcap.write_bytes(data[:-37] + struct.pack("<BQQQI8s", 0x02, 20, 0, 0, 0, b"\x89MCAP0\r\n"))
    with open_source(path, progress=False) as src:
        assert len(src) == 3
        np.testing.assert_array_equal(src[2].rgb, frames[2].rgb)
        assert any("no chunk index" in w for w in src.describe()["warnings"])


def test_ros2_bag_without_message_definitions_uses_the_standard_types(tmp_path: Path) -> None:
    frames = [tiny_frame(i) for i in range(2)]
    path = write_frames(frames, tmp_path / "old", "sqlite3")
    with sqlite3.connect(path / "old.db3") as db:
        db.execute("DELETE FROM message_definitions")
    with open_source(path, progress=False) as src:
        np.testing.assert_array_equal(src[1].depth, frames[1].depth)
        assert any("no message definitions" in w and "standard ROS 2 Humble" in w
                   for w in src.describe()["warnings"])


# -- damaged or odd messages ------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_corrupt_and_empty_messages_are_skipped_and_reported(tmp_path: Path, fmt: str) -> None:
    m = Msgs(fmt)
    messages = [("/points", "sensor_msgs/msg/PointCloud2", 10**9 * (i + 1),
                 m.cloud(10**9 * (i + 1), np.full((4, 3), float(i)))) for i in range(4)]
    messages[1] = ("/points", "sensor_msgs/msg/PointCloud2", 2 * 10**9, b"\x01\x02\x03")
    messages[2] = ("/points", "sensor_msgs/msg/PointCloud2", 3 * 10**9, m.cloud(3 * 10**9, np.zeros((0, 3))))
    path = write_bag(bag_path(tmp_path, fmt), fmt, messages)
    with open_source(path, progress=False) as src:
        assert [float(f.lidar_points[0, 0]) for f in src] == [0.0, 3.0]
        report = src.describe()
    assert report["streams"]["lidar"]["corrupt"] == 1 and report["streams"]["lidar"]["empty"] == 1
    assert any("topic /points: skipped 1 corrupt message" in w for w in report["warnings"])
    assert any("topic /points: skipped 1 empty message" in w for w in report["warnings"])


def test_a_bag_of_only_empty_clouds(tmp_path: Path) -> None:
    m = Msgs("mcap")
    path = write_bag(tmp_path / "e", "mcap", [("/points", "sensor_msgs/msg/PointCloud2", 10**9,
                                               m.cloud(10**9, np.zeros((0, 3))))])
    with pytest.raises(SourceError, match=r"topic /points: no readable LiDAR messages: .*1 empty message"):
        open_source(path, progress=False)


@pytest.mark.parametrize(("mutate", "needle"), [
    (lambda c: dataclasses.replace(c, data=c.data[:-5]), "data holds 91 bytes, its layout needs 96"),
    (lambda c: dataclasses.replace(c, point_step=8, row_step=32), "field 'z' at offset 8 (4 bytes) does not fit in "
                                                                  "point_step 8"),
    (lambda c: dataclasses.replace(c, row_step=40), "row_step 40 is smaller than width x point_step"),
])
def test_inconsistent_pointcloud2_layout_names_topic_and_frame(tmp_path: Path, mutate, needle: str) -> None:
    m = Msgs("sqlite3")
    cloud = mutate(encode_cloud(np.zeros((2, 4, 3))))
    path = write_bag(tmp_path / "b", "sqlite3", [("/points", "sensor_msgs/msg/PointCloud2", 10**9,
                                                  m.cloud_from(10**9, cloud))])
    with open_source(path, progress=False) as src, pytest.raises(SourceError) as info:
        src[0]
    assert f"file {path}, topic /points, frame 0: PointCloud2 " in str(info.value) and needle in str(info.value)


def test_nan_and_inf_points(tmp_path: Path) -> None:
    m = Msgs("ros1")
    some = np.arange(15, dtype=float).reshape(5, 3)
    some[1, 0], some[3, 2] = np.nan, np.inf
    path = write_bag(tmp_path / "n.bag", "ros1", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, some)),
        ("/points", "sensor_msgs/msg/PointCloud2", 2 * 10**9, m.cloud(2 * 10**9, np.full((5, 3), np.nan)))])
    with open_source(path, progress=False) as src:
        frame = src[0]
        np.testing.assert_array_equal(frame.lidar_points, some.astype(np.float32))  # kept as recorded
        assert frame.meta["lidar_nonfinite"] == 2
        with pytest.raises(SourceError, match=r"n\.bag, topic /points, frame 1: LiDAR cloud has no finite points"):
            src[1]


def test_no_lidar_topic_lists_the_types_seen(tmp_path: Path, capsys, monkeypatch) -> None:
    m = Msgs("mcap")
    path = write_bag(tmp_path / "cam", "mcap", [
        ("/cam/image", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.zeros((H, W, 3), np.uint8), "rgb8")),
        ("/rs/points", "sensor_msgs/msg/PointCloud2", 10**9,
         m.cloud(10**9, np.zeros((H, W, 3)), rgb=np.zeros((H, W, 3))))])
    with pytest.raises(SourceError, match=r"no LiDAR topic .*/cam/image \(sensor_msgs/msg/Image\), /rs/points "
                                          r"\(sensor_msgs/msg/PointCloud2\); name one with --lidar-topic"):
        open_source(path, progress=False)
    code, _, err = frames_cli(capsys, monkeypatch, str(path))
    assert_user_error(code, err, "no LiDAR topic", "/cam/image (sensor_msgs/msg/Image)")
    # naming the topic loads it (the user's choice, even with an rgb field)
    with open_source(path, lidar_topic="/rs/points", progress=False) as src:
        assert src[0].lidar_points.shape == (H * W, 3)


def test_named_topics_that_do_not_exist_or_have_the_wrong_type(tmp_path: Path, capsys, monkeypatch) -> None:
    path = write_frames([tiny_frame(0)], tmp_path / "b.bag", "ros1")
    with pytest.raises(SourceError, match=r"--pose-topic /odom: no such topic; the bag has: /goal"):
        open_source(path, pose_topic="/odom", progress=False)
    code, _, err = frames_cli(capsys, monkeypatch, str(path), "--camera-topic", "/ground_truth/state")
    assert_user_error(code, err, "--camera-topic /ground_truth/state is nav_msgs/msg/Odometry, expected")


def test_missing_camera_says_which_types_it_saw(tmp_path: Path, capsys, monkeypatch) -> None:
    m = Msgs("ros1")
    path = write_bag(tmp_path / "b.bag", "ros1", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/cam/yuv", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.zeros((H, W, 2), np.uint8), "yuv422"))])
    code, out, _ = frames_cli(capsys, monkeypatch, str(path))
    assert code == 0
    assert "missing: camera: no organized PointCloud2 with rgb and no depth Image" in out
    assert "/cam/yuv (Image)" in out and "missing: pose:" in out
    with pytest.raises(SourceError, match=r"topic /cam/yuv: image encoding 'yuv422' is not supported for color"):
        open_source(path, color_topic="/cam/yuv", progress=False)


def test_label_image_in_an_unsupported_encoding(tmp_path: Path) -> None:
    m = Msgs("sqlite3")
    path = write_bag(tmp_path / "b", "sqlite3", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/labels", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.zeros((H, W), np.float32), "32FC1"))])
    with pytest.raises(SourceError, match=r"topic /labels: image encoding '32FC1' is not supported for labels"):
        open_source(path, label_topic="/labels", progress=False)


def test_image_of_another_size_than_the_cloud(tmp_path: Path, capsys, monkeypatch) -> None:
    m = Msgs("mcap")
    path = write_bag(tmp_path / "b", "mcap", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/rs/depth/color/points", "sensor_msgs/msg/PointCloud2", 10**9,
         m.cloud(10**9, np.ones((H, W, 3)), rgb=np.zeros((H, W, 3)))),
        ("/rs/color/image_raw", "sensor_msgs/msg/Image", 10**9,
         m.image(10**9, np.zeros((H + 1, W, 3), np.uint8), "rgb8"))])
    code, _, err = frames_cli(capsys, monkeypatch, str(path))
    assert_user_error(code, err, "topic /rs/color/image_raw: image of another size than the camera: "
                                 "/rs/color/image_raw is 6 x 5, /rs/depth/color/points is 6 x 4 (width x height)")


def test_depth_without_camera_info_is_ignored_with_a_warning(tmp_path: Path) -> None:
    m = Msgs("ros1")
    path = write_bag(tmp_path / "b.bag", "ros1", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/depth", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.ones((H, W), np.float32), "32FC1"))])
    with open_source(path, progress=False) as src:
        assert src[0].depth is None
        assert any("topic /depth: depth images without a CameraInfo" in w for w in src.describe()["warnings"])


def test_organized_camera_cloud_is_required(tmp_path: Path) -> None:
    m = Msgs("ros1")
    path = write_bag(tmp_path / "b.bag", "ros1", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/cam", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((6, 3)), rgb=np.zeros((6, 3))))])
    with pytest.raises(SourceError, match=r"topic /cam: the camera cloud must be organized"):
        open_source(path, camera_topic="/cam", progress=False)


def test_camera_info_with_a_bad_matrix_is_corrupt(tmp_path: Path) -> None:
    m = Msgs("mcap")
    path = write_bag(tmp_path / "b", "mcap", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/d/image", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.ones((H, W), np.float32), "32FC1")),
        ("/d/camera_info", "sensor_msgs/msg/CameraInfo", 10**9, m.info(10**9, np.zeros((3, 3)), H, W))])
    with open_source(path, progress=False) as src:
        warnings = " ".join(src.describe()["warnings"])
    assert "topic /d/camera_info: skipped 1 corrupt message(s) (first: FrameError: CameraInfo K is not" in warnings


# -- files -------------------------------------------------------------------------------------------------------
def test_sidecar_with_a_wrong_field(tmp_path: Path, capsys, monkeypatch) -> None:
    np.zeros((4, 4), "<f4").tofile(tmp_path / "000000.bin")
    (tmp_path / "000000.json").write_text(json.dumps({"pose": [[1, 0, 0], [0, 1, 0]], "stamp": 1.0}))
    with open_source(tmp_path) as src, pytest.raises(SourceError) as info:
        src[0]
    assert "000000.json: sidecar field 'pose.0.3': Field required" in str(info.value)
    assert "expected a 4 x 4 matrix or {position, orientation}" in str(info.value)
    (tmp_path / "000000.json").write_text(json.dumps({"goal_xy": [1, 2]}))
    code, _, err = frames_cli(capsys, monkeypatch, str(tmp_path))
    assert_user_error(code, err, "000000.json: sidecar unknown field 'goal_xy' (known: stamp, pose, goal")


@pytest.mark.parametrize(("name", "content", "needle"), [
    ("scan.bin", b"\x00" * 20, "not a multiple of 16"),
    ("scan.npy", None, "expected an N x 3"),
    ("scan.npz", b"PK not a zip", "cannot read as .npz"),
    ("scan.pcd", b"garbage", "no 'DATA' line"),
])
def test_bad_lidar_files(tmp_path: Path, name: str, content: bytes | None, needle: str) -> None:
    path = tmp_path / name
    if content is None:
        np.save(path, np.zeros((4, 2)))
    else:
        path.write_bytes(content)
    with pytest.raises(SourceError, match=needle) as info:
        open_source(path)                  # a one-file source reads its frame when opened
    assert name in str(info.value)


def test_image_beside_a_scan_of_another_size(tmp_path: Path) -> None:
    import cv2

    np.zeros((4, 4), "<f4").tofile(tmp_path / "7.bin")
    cv2.imwrite(str(tmp_path / "7.png"), np.zeros((4, 5, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "7_labels.png"), np.zeros((3, 5), np.uint8))
    with open_source(tmp_path) as src, pytest.raises(SourceError, match=r"7\.bin, frame 0: labels: image size 5 x 3 "
                                                                        r"differs from the camera's 5 x 4"):
        src[0]


def test_label_image_with_three_channels(tmp_path: Path) -> None:
    import cv2

    np.zeros((4, 4), "<f4").tofile(tmp_path / "a.bin")
    cv2.imwrite(str(tmp_path / "a_labels.png"), np.zeros((3, 5, 3), np.uint8))
    with pytest.raises(SourceError, match=r"a_labels\.png: label image must be one channel"):
        open_source(tmp_path / "a.bin")


def test_paths_that_are_not_sources(tmp_path: Path, capsys, monkeypatch) -> None:
    with pytest.raises(SourceError, match=r"nowhere\.bag: no such file or folder"):
        open_source(tmp_path / "nowhere.bag")
    (tmp_path / "x.png").write_bytes(b"")
    with pytest.raises(SourceError, match=r"an image or sidecar alone is not a frame"):
        open_source(tmp_path / "x.png")
    with pytest.raises(SourceError, match=r"no numbered frame files"):
        open_source(tmp_path)
    np.zeros((4, 4), "<f4").tofile(tmp_path / "1.bin")
    with pytest.raises(SourceError, match=r"lidar-topic apply to bags only"):
        open_source(tmp_path, lidar_topic="/points")
    code, _, err = frames_cli(capsys, monkeypatch, str(tmp_path / "missing.mcap"))
    assert_user_error(code, err, "missing.mcap: no such file or folder")


def test_npz_that_is_not_our_format(tmp_path: Path) -> None:
    from core.io import load_frame

    np.savez(tmp_path / "other.npz", something=np.zeros(3))
    with pytest.raises(SourceError, match=r"other\.npz: not a vgnav-frame file.*arrays: something"):
        load_frame(tmp_path / "other.npz")
    with pytest.raises(SourceError, match=r"expected an N x 3"):
        open_source(tmp_path / "other.npz")
    np.savez(tmp_path / "frame.npz", format=np.array("vgnav-frame"), version=np.array(1))
    with pytest.raises(SourceError, match=r"frame\.npz: missing array 'lidar_points'"):
        load_frame(tmp_path / "frame.npz")


def test_intrinsics_used_by_depth_frames_are_the_camera_info(tmp_path: Path) -> None:
    m = Msgs("sqlite3")
    path = write_bag(tmp_path / "b", "sqlite3", [
        ("/points", "sensor_msgs/msg/PointCloud2", 10**9, m.cloud(10**9, np.ones((3, 3)))),
        ("/d/image", "sensor_msgs/msg/Image", 10**9, m.image(10**9, np.ones((H, W), np.float32), "32FC1")),
        ("/d/camera_info", "sensor_msgs/msg/CameraInfo", 10**9, m.info(10**9, K, H, W))])
    with open_source(path, progress=False) as src:
        frame = src[0]
    np.testing.assert_array_equal(frame.intrinsics, K)
    assert frame.camera_cloud().shape == (H, W, 3)


def test_topics_with_other_names_load_after_naming_them(tmp_path: Path, capsys, monkeypatch) -> None:
    m = Msgs("ros1")
    messages = []
    for i in range(2):
        ns = 10**9 * (1 + i)
        messages += [("/a", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.zeros((8, 3)))),
                     ("/b", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.ones((5, 3)))),
                     ("/img1", "sensor_msgs/msg/Image", ns, m.image(ns, np.ones((H, W), np.uint16), "16UC1")),
                     ("/img2", "sensor_msgs/msg/Image", ns, m.image(ns, np.full((H, W), 2, np.uint16), "16UC1")),
                     ("/k", "sensor_msgs/msg/CameraInfo", ns, m.info(ns, K, H, W))]
    path = write_bag(tmp_path / "odd.bag", "ros1", messages)
    code, out, _ = frames_cli(capsys, monkeypatch, str(path), "--json")
    report = json.loads(out)
    assert code == 0 and report["streams"]["lidar"]["topic"] == "/a" and report["frame"]["lidar_points"] == 8
    assert report["streams"]["lidar"]["alternatives"] == ["/b"]
    code, out, _ = frames_cli(capsys, monkeypatch, str(path), "--lidar-topic", "/b", "--camera-topic", "/img2",
                              "--info-topic", "/k", "--json")
    report = json.loads(out)
    assert code == 0 and report["frame"]["lidar_points"] == 5
    assert {r: s["chosen"] for r, s in report["streams"].items()} == {"lidar": "named", "depth": "named",
                                                                     "camera_info": "named"}
    with open_source(path, lidar_topic="/b", camera_topic="/img2", progress=False) as src:
        np.testing.assert_array_equal(src[1].depth, np.full((H, W), 0.002, np.float32))


# -- inputs a fuzzer found: each one line naming the file, exit 2, nothing printed by open3d ----------------------
def _pcd(fields: str, points: int, data: str = "binary") -> bytes:
    n = len(fields.split())
    return (f"# .PCD v0.7\nVERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * n)}\nTYPE {' '.join(['F'] * n)}\n"
            f"COUNT {' '.join(['1'] * n)}\nWIDTH {points}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\n"
            f"DATA {data}\n").encode()


BAD_FILES = [  # (file name, content, what the one error line says)
    ("huge.pcd", _pcd("x y z", 2_000_000_000) + bytes(12), "announces 2000000000 points"),
    ("huge.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\n"
                 b"property float y\nproperty float z\nend_header\n" + bytes(12), "announces 2000000000 points"),
    ("short.pcd", _pcd("x y z", 10, "ascii") + b"1 2 3\n", "announces 10 points (ascii"),
    ("junk.pcd", b"garbage\n", "no 'DATA' line"),
    ("noxyz.pcd", _pcd("a b c", 1) + bytes(12), "no x, y, z fields (FIELDS: a b c)"),
    ("junk.ply", b"ply\nformat ascii 1.0\nelement face 1\nproperty uchar n\nend_header\n3\n",
     "no vertex element with x, y, z"),
    ("odd.bin", bytes(17), "17 bytes is not a multiple of 16"),
    ("random.bag", bytes([0xFF, 0xFE, 0x81, 0x00] * 64), "cannot open bag: corrupt, or not a ROS bag "
                                                         "(UnicodeDecodeError"),
]


@pytest.mark.parametrize("command", ["frames", "run"])
@pytest.mark.parametrize(("name", "content", "needle"), BAD_FILES, ids=[case[0] for case in BAD_FILES])
def test_fuzzed_files_answer_one_line(tmp_path: Path, capfd, monkeypatch, command: str, name: str, content: bytes,
                                      needle: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    code, out, err = vgnav(capfd, monkeypatch, command, str(path))       # capfd: open3d prints from C++
    assert_user_error(code, err, f"file {path}: ", needle, command=command)
    assert out == ""


def test_broken_metadata_yaml_is_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    path = write_frames([tiny_frame(0)], tmp_path / "b2", "sqlite3")
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [5\n  : : :\n")
    code, _, err = frames_cli(capsys, monkeypatch, str(path))
    assert_user_error(code, err, "b2: cannot open bag: metadata.yaml is not valid YAML: expected ',' or ']', but "
                                 "got ':' (line 3, column 3)")


def test_unreadable_files_and_folders(tmp_path: Path, capsys, monkeypatch) -> None:
    """Files and folders the OS refuses (simulated by `refuse`, which root cannot bypass as it does chmod 000)."""
    bag = write_frames([tiny_frame(0)], tmp_path / "one.bag", "ros1")
    ros2 = write_frames([tiny_frame(0)], tmp_path / "two", "sqlite3")
    scan = tmp_path / "scan.pcd"
    scan.write_bytes(_pcd("x y z", 1) + bytes(12))
    (tmp_path / "seq").mkdir()
    (tmp_path / "seq" / "000001.pcd").write_bytes(scan.read_bytes())
    refuse(monkeypatch, "open", lambda p, *_: p.name in ("one.bag", "scan.pcd", "000001.pcd"))
    refuse(monkeypatch, "read_text", lambda p, *_: p == ros2 / "metadata.yaml")
    assert_user_error(*frames_cli(capsys, monkeypatch, str(bag))[::2],
                      f"file {bag}: cannot open bag: cannot read one.bag (Permission denied)")
    assert_user_error(*frames_cli(capsys, monkeypatch, str(ros2))[::2],
                      f"file {ros2}: cannot open bag: cannot read metadata.yaml (Permission denied)")
    assert_user_error(*frames_cli(capsys, monkeypatch, str(scan))[::2], f"file {scan}: cannot read: Permission denied")
    assert_user_error(*frames_cli(capsys, monkeypatch, str(tmp_path / "seq"))[::2],
                      f"file {tmp_path / 'seq' / '000001.pcd'}, frame 0: cannot read: Permission denied")
    refuse(monkeypatch, "stat", lambda p, *_: p.parent == ros2)              # the folder itself is not searchable
    assert_user_error(*frames_cli(capsys, monkeypatch, str(ros2))[::2],
                      f"file {ros2 / 'metadata.yaml'}: cannot read: Permission denied")


def test_a_folder_where_a_file_is_expected(tmp_path: Path, capsys, monkeypatch) -> None:
    path = write_frames([tiny_frame(0)], tmp_path / "b2", "sqlite3")
    (path / "b2.db3").unlink()
    (path / "b2.db3").mkdir()
    assert_user_error(*frames_cli(capsys, monkeypatch, str(path))[::2], f"file {path}: cannot open bag: not a readable "
                      "ROS 2 sqlite3 database")


def test_pointcloud2_fields_with_count_above_one(tmp_path: Path, capsys, monkeypatch) -> None:
    """A field we do not read may hold several values; x, y or z holding several is refused by name."""
    m = Msgs("ros1")
    points = np.arange(24, dtype=np.float32).reshape(8, 3)
    wide = encode_cloud(points, point_step=28, big_endian=True)
    wide = dataclasses.replace(wide, fields=(*wide.fields, Field("intensity", 12, 7, 4)))
    packed = dataclasses.replace(wide, fields=(Field("x", 0, 7, 3), *wide.fields[1:]))
    path = write_bag(tmp_path / "c.bag", "ros1", [("/points", "sensor_msgs/msg/PointCloud2", 10**9,
                                                   m.cloud_from(10**9, wide)),
                                                  ("/points", "sensor_msgs/msg/PointCloud2", 2 * 10**9,
                                                   m.cloud_from(2 * 10**9, packed))])
    with open_source(path, progress=False) as src:
        np.testing.assert_array_equal(src[0].lidar_points, points)           # big-endian, byte-swapped
    code, _, err = frames_cli(capsys, monkeypatch, str(path), "--frame", "1")
    assert_user_error(code, err, f"file {path}, topic /points, frame 1: PointCloud2 field 'x' has count 3")


def _lying_npy(shape: tuple[int, ...], dtype: str = "<f4") -> bytes:
    """A .npy whose header claims `shape` of `dtype` (hundreds of GB) followed by 64 bytes of data."""
    header = f"{{'descr': '{dtype}', 'fortran_order': False, 'shape': {shape}, }}"
    header += " " * (63 - (10 + len(header)) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode("latin1") + bytes(64)


@pytest.mark.parametrize("kind", ["npy", "npz points", "npz frame"])
def test_an_array_whose_header_claims_more_than_the_file_holds_is_one_line(tmp_path: Path, kind: str) -> None:
    """Issue 24 item 10: numpy allocates what a .npy header claims before reading (11 GB for the issue's file; here
    360 GB), a MemoryError or a swamped machine; the header is checked against the bytes there first."""
    import zipfile

    lie = _lying_npy((100_000, 300_000, 3))
    if kind == "npy":
        path = tmp_path / "scan.npy"
        path.write_bytes(lie)
    else:
        path = tmp_path / ("scan.npz" if kind == "npz points" else "frame.npz")
        with zipfile.ZipFile(path, "w") as archive:
            if kind == "npz frame":
                archive.writestr("format.npy", _npy_of(np.array("vgnav-frame")))
                archive.writestr("version.npy", _npy_of(np.array(1)))
            archive.writestr("lidar_points.npy", lie)
    with pytest.raises(SourceError) as caught:
        open_source(path, progress=False)[0]
    text = str(caught.value)
    assert "header says 100000 x 300000 x 3 float32" in text and "holds 64" in text and str(path) in text, text


def _npy_of(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()
