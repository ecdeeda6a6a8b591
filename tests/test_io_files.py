"""Plain files (written by open3d, OpenCV and numpy themselves) and our .npz format read back exactly."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pytest
from test_io_bags import K, tiny_frame

from core.config import Config, with_changes
from core.io import NpzSequence, SourceError, load_frame, open_source, save_frame, save_sequence
from core.transforms import make_transform, quaternion_matrix


def write_o3d(path: Path, points: np.ndarray, **options: bool) -> None:
    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(points)
    cloud.colors = o3d.utility.Vector3dVector(np.full_like(points, 0.5))
    assert o3d.io.write_point_cloud(str(path), cloud, **options)


@pytest.mark.parametrize("ext", [".pcd", ".ply"])
@pytest.mark.parametrize("options", [{}, {"write_ascii": True}, {"compressed": True}], ids=["binary", "ascii",
                                                                                           "compressed"])
def test_open3d_clouds(tmp_path: Path, ext: str, options: dict[str, bool]) -> None:
    points = np.random.default_rng(0).normal(0, 4, (50, 3)).astype(np.float32).astype(np.float64)
    write_o3d(tmp_path / f"scan{ext}", points, **options)
    with open_source(tmp_path / f"scan{ext}") as src:
        assert len(src) == 1
        np.testing.assert_allclose(src[0].lidar_points, points, atol=1e-5)  # ascii: 6 decimals


def test_kitti_bin_npy_and_npz_clouds(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    quads = rng.normal(size=(30, 4)).astype("<f4")
    quads.tofile(tmp_path / "000001.bin")
    organized = rng.normal(size=(2, 7, 3))
    np.save(tmp_path / "org.npy", organized)
    np.savez(tmp_path / "gen.npz", points=quads[:, :3], other=np.zeros(2))
    with open_source(tmp_path / "000001.bin") as src:
        np.testing.assert_array_equal(src[0].lidar_points, quads[:, :3])
    with open_source(tmp_path / "org.npy") as src:
        frame = src[0]
    np.testing.assert_array_equal(frame.lidar_points, organized.reshape(-1, 3).astype(np.float32))
    assert frame.meta["lidar_shape"] == [2, 7]
    with open_source(tmp_path / "gen.npz") as src:
        np.testing.assert_array_equal(src[0].lidar_points, quads[:, :3])


def test_one_file_with_its_images_and_sidecar(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    rng.normal(size=(10, 4)).astype("<f4").tofile(tmp_path / "scan.bin")
    rgb = rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)
    mm = rng.integers(1, 9000, (4, 6)).astype(np.uint16)
    labels = rng.integers(0, 2, (4, 6)).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "scan.png"), rgb[..., ::-1])
    cv2.imwrite(str(tmp_path / "scan_depth.png"), mm)
    cv2.imwrite(str(tmp_path / "scan_labels.png"), labels)
    (tmp_path / "scan.json").write_text(json.dumps({
        "stamp": 3.5, "goal": [4, 5], "intrinsics": {"fx": 5, "fy": 5, "cx": 2.5, "cy": 1.5},
        "pose": {"position": [1, 2, 3], "orientation": [0, 0, 0.6, 0.8]}, "class_names": ["dirt", "rock"],
        "depth_scale_m": 0.0005}))
    with open_source(tmp_path / "scan.bin") as src:
        frame = src[0]
        assert set(src.describe()["streams"]) == {"lidar", "color", "depth", "labels", "sidecar"}
    np.testing.assert_array_equal(frame.rgb, rgb)
    np.testing.assert_array_equal(frame.depth, (mm * 0.0005).astype(np.float32))
    np.testing.assert_array_equal(frame.labels, labels)
    assert frame.class_names == ("dirt", "rock") and frame.stamp == 3.5
    np.testing.assert_array_equal(frame.intrinsics, K)
    np.testing.assert_allclose(frame.pose, make_transform(quaternion_matrix(0, 0, 0.6, 0.8), (1, 2, 3)))
    np.testing.assert_array_equal(frame.goal, [4, 5])


def test_numbered_folder_with_role_subfolders_and_defaults(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    for sub in ("velodyne", "image_2", "depth", "labels"):
        (tmp_path / sub).mkdir()
    truth = []
    for n in (3, 4, 10):
        points = rng.normal(size=(20, 4)).astype("<f4")
        points.tofile(tmp_path / "velodyne" / f"{n:06d}.bin")
        rgb = rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / "image_2" / f"{n:06d}.png"), rgb[..., ::-1])
        depth = rng.uniform(0.5, 5, (4, 6)).astype(np.float32)
        np.save(tmp_path / "depth" / f"{n:06d}.npy", depth)
        labels = rng.integers(0, 3, (4, 6)).astype(np.uint8)
        cv2.imwrite(str(tmp_path / "labels" / f"{n:06d}.png"), labels)
        truth.append((points, rgb, depth, labels))
    (tmp_path / "sequence.json").write_text(json.dumps({
        "intrinsics": K.tolist(), "rate_hz": 10,
        "T_base_lidar": {"position": [0, 0, 0.5], "orientation": [0, 0, 0, 1]}}))
    (tmp_path / "000004.json").write_text(json.dumps({"stamp": 99.0}))
    config = with_changes(Config(), {"sensors.class_names": ["a", "b", "c"]})
    with open_source(tmp_path, config=config) as src:
        assert len(src) == 3
        np.testing.assert_allclose(src.stamps, [0.3, 99.0, 1.0])
        for i, (points, rgb, depth, labels) in enumerate(truth):
            frame = src[i]
            np.testing.assert_array_equal(frame.lidar_points, points[:, :3])
            np.testing.assert_array_equal(frame.rgb, rgb)
            np.testing.assert_array_equal(frame.depth, depth)
            np.testing.assert_array_equal(frame.labels, labels)
            assert frame.class_names == ("a", "b", "c")
            np.testing.assert_array_equal(frame.T_base_lidar, make_transform(translation=(0, 0, 0.5)))
            np.testing.assert_array_equal(frame.T_base_camera, config.sensors.base_to_camera())
        report = src.describe()
    assert report["streams"]["labels"] == {"files": 3} and report["numbers"] == [3, 10]


def test_folder_reports_numbers_without_lidar_and_refuses_duplicates(tmp_path: Path) -> None:
    np.zeros((4, 4), "<f4").tofile(tmp_path / "1.bin")
    cv2.imwrite(str(tmp_path / "2.png"), np.zeros((2, 2, 3), np.uint8))
    with open_source(tmp_path) as src:
        assert len(src) == 1 and "[2]" in src.describe()["warnings"][0]
    np.save(tmp_path / "1.npy", np.zeros((3, 3)))
    with pytest.raises(SourceError, match=r"frame 1 has two lidar files: 1\.bin and 1\.npy"):
        open_source(tmp_path)


def test_npz_frame_round_trip_is_exact(tmp_path: Path) -> None:
    frame = tiny_frame(4)
    path = save_frame(frame, tmp_path / "f.npz")
    got = load_frame(path, index=7)
    for name in ("lidar_points", "rgb", "depth", "labels", "camera_points", "intrinsics", "goal", "pose",
                 "T_base_lidar", "T_base_camera"):
        np.testing.assert_array_equal(getattr(got, name), getattr(frame, name), err_msg=name)
    assert got.stamp == frame.stamp and got.class_names == frame.class_names
    assert got.meta == {"lidar_shape": [3, 8]} and got.index == 7 and got.source == str(path)
    with np.load(path) as data:
        assert data["labels"].dtype == np.uint8 and not data["meta"].dtype.hasobject


def test_npz_sequence_and_open_source(tmp_path: Path) -> None:
    frames = [tiny_frame(i) for i in range(3)]
    files = save_sequence(frames, tmp_path / "seq")
    assert [f.name for f in files] == ["frame_000000.npz", "frame_000001.npz", "frame_000002.npz"]
    with open_source(tmp_path / "seq") as src:
        assert isinstance(src, NpzSequence) and len(src) == 3
        np.testing.assert_allclose(src.stamps, [50.0, 50.1, 50.2])
        np.testing.assert_array_equal(src[-1].camera_points, frames[2].camera_points)
        assert src.describe()["streams"]["npz"]["arrays"]["rgb"] == [4, 6, 3]
    with pytest.raises(SourceError, match="folder is not empty"):
        save_sequence(frames, tmp_path / "seq")
    (tmp_path / "mixed").mkdir()
    save_frame(frames[0], tmp_path / "mixed" / "000005.npz")  # our format under another name, in a frame folder
    with open_source(tmp_path / "mixed") as src:
        np.testing.assert_array_equal(src[0].rgb, frames[0].rgb)
