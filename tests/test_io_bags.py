"""Bags written with rosbags' writers (ROS 1, ROS 2 sqlite3, ROS 2 mcap) read back exactly by core.io.

`write_bag` writes arbitrary messages (other test modules import it); `tiny_frame` makes a small full Frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from core.config import Config, with_changes
from core.frame import Frame
from core.io import FrameIndexError, SourceError, open_source, write_ros1_bag, write_ros2_bag
from core.io.pointcloud2 import encode_cloud
from core.io.writer import ros1_typestore
from core.transforms import make_transform, matrix_quaternion, rpy_matrix

FORMATS = ("ros1", "sqlite3", "mcap")
H, W = 4, 6
K = np.array([[5.0, 0.0, 2.5], [0.0, 5.0, 1.5], [0.0, 0.0, 1.0]])


def typestore(fmt: str) -> Any:
    """The typestore whose messages a bag of `fmt` holds."""
    return ros1_typestore() if fmt == "ros1" else get_typestore(Stores.ROS2_HUMBLE)


def bag_path(tmp_path: Path, fmt: str, name: str = "bag") -> Path:
    """Where a bag of `fmt` goes: a .bag file for ROS 1, a folder for ROS 2."""
    return tmp_path / (f"{name}.bag" if fmt == "ros1" else name)


def write_bag(path: Path, fmt: str, messages: list[tuple[str, str, int, Any]]) -> Path:
    """Write (topic, msgtype, bag time ns, message or raw bytes) with rosbags' writer; returns `path`."""
    store = typestore(fmt)
    if fmt == "ros1":
        writer: Any = Writer1(path)
    else:
        writer = Writer2(path, version=9,
                         storage_plugin=StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3)
    connections: dict[str, Any] = {}
    with writer:
        for topic, msgtype, ns, message in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            if isinstance(message, bytes):
                raw = message
            else:
                raw = store.serialize_ros1(message, msgtype) if fmt == "ros1" else store.serialize_cdr(message, msgtype)
            writer.write(connections[topic], ns, raw)
    return path


class Msgs:
    """Message builders over one typestore (ROS 1 headers carry a seq, ROS 1 CameraInfo uses K)."""

    def __init__(self, fmt: str) -> None:
        self.fmt, self.t = fmt, typestore(fmt).types

    def header(self, ns: int, frame_id: str = "") -> Any:
        stamp = self.t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if self.fmt == "ros1":
            return self.t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def cloud(self, ns: int, points: np.ndarray, frame_id: str = "velodyne", **layout: Any) -> Any:
        data = encode_cloud(points, **layout)
        return self.cloud_from(ns, data, frame_id)

    def cloud_from(self, ns: int, data: Any, frame_id: str = "velodyne") -> Any:
        fields = [self.t["sensor_msgs/msg/PointField"](name=f.name, offset=f.offset, datatype=f.datatype,
                                                        count=f.count) for f in data.fields]
        return self.t["sensor_msgs/msg/PointCloud2"](
            header=self.header(ns, frame_id), height=data.height, width=data.width, fields=fields,
            is_bigendian=data.is_bigendian, point_step=data.point_step, row_step=data.row_step, data=data.data,
            is_dense=data.is_dense)

    def image(self, ns: int, pixels: np.ndarray, encoding: str, frame_id: str = "camera", *,
              big_endian: bool = False, pad: int = 0) -> Any:
        array = np.ascontiguousarray(pixels)
        if big_endian:
            array = array.astype(array.dtype.newbyteorder(">"))
        rows = array.reshape(array.shape[0], -1).view(np.uint8)
        rows = np.concatenate([rows, np.zeros((rows.shape[0], pad), np.uint8)], axis=1)
        return self.t["sensor_msgs/msg/Image"](header=self.header(ns, frame_id), height=array.shape[0],
                                               width=array.shape[1], encoding=encoding, is_bigendian=int(big_endian),
                                               step=rows.shape[1], data=rows.reshape(-1).copy())

    def compressed(self, ns: int, data: bytes, fmt: str, frame_id: str = "camera") -> Any:
        return self.t["sensor_msgs/msg/CompressedImage"](header=self.header(ns, frame_id), format=fmt,
                                                         data=np.frombuffer(data, np.uint8))

    def info(self, ns: int, k: np.ndarray, height: int, width: int, frame_id: str = "camera") -> Any:
        p = np.zeros((3, 4))
        p[:, :3] = k
        mats = {"d": np.zeros(5), "k": k.reshape(-1), "r": np.eye(3).reshape(-1), "p": p.reshape(-1)}
        if self.fmt == "ros1":
            mats = {n.upper(): v for n, v in mats.items()}
        roi = self.t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return self.t["sensor_msgs/msg/CameraInfo"](header=self.header(ns, frame_id), height=height, width=width,
                                                    distortion_model="plumb_bob", binning_x=0, binning_y=0, roi=roi,
                                                    **mats)

    def pose(self, transform: np.ndarray) -> Any:
        x, y, z, w = matrix_quaternion(transform[:3, :3])
        return self.t["geometry_msgs/msg/Pose"](
            position=self.t["geometry_msgs/msg/Point"](x=transform[0, 3], y=transform[1, 3], z=transform[2, 3]),
            orientation=self.t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))

    def pose_stamped(self, ns: int, transform: np.ndarray, frame_id: str = "map") -> Any:
        return self.t["geometry_msgs/msg/PoseStamped"](header=self.header(ns, frame_id), pose=self.pose(transform))

    def odometry(self, ns: int, transform: np.ndarray, child: str = "base_link") -> Any:
        t = self.t
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        return t["nav_msgs/msg/Odometry"](
            header=self.header(ns, "odom"), child_frame_id=child,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(transform), covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)))

    def tf(self, ns: int, edges: list[tuple[str, str, np.ndarray]]) -> Any:
        t = self.t
        items = []
        for parent, child, transform in edges:
            x, y, z, w = matrix_quaternion(transform[:3, :3])
            items.append(t["geometry_msgs/msg/TransformStamped"](
                header=self.header(ns, parent), child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=transform[0, 3], y=transform[1, 3],
                                                                 z=transform[2, 3]),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))))
        return t["tf2_msgs/msg/TFMessage"](transforms=items)


def tiny_frame(i: int, *, organized: bool = True) -> Frame:
    """A small frame with every stream: 3 x 8 LiDAR scan (one NaN), 4 x 6 camera, labels, pose, goal."""
    rng = np.random.default_rng(i)
    points = rng.normal(0, 3, (24, 3))
    points[5] = np.nan
    depth = (np.rint(rng.uniform(0.5, 4.0, (H, W)) * 1000) / 1000).astype(np.float32)
    return Frame(lidar_points=points, stamp=50.0 + 0.1 * i, rgb=rng.integers(0, 256, (H, W, 3)), depth=depth,
                 labels=rng.integers(0, 3, (H, W)), class_names=("grass", "mud", "tree"),
                 camera_points=rng.normal(0, 2, (H, W, 3)), intrinsics=K,
                 pose=make_transform(rpy_matrix(0.01 * i, -0.02, 0.3 * i), (i, 2.0 * i, 0.1)), goal=(12.0, 6.0),
                 T_base_lidar=make_transform(rpy_matrix(0.0, 0.05, 0.0), (0.1, 0.0, 0.4)),
                 meta={"lidar_shape": [3, 8]} if organized else {})


def write_frames(frames: list[Frame], path: Path, fmt: str, **options: Any) -> Path:
    """Our writer, into `fmt`."""
    if fmt == "ros1":
        return write_ros1_bag(frames, path, **options)
    return write_ros2_bag(frames, path, storage=fmt, **options)


def assert_same(got: Frame, want: Frame, *, depth: bool = True, rgb: bool = True) -> None:
    """Arrays exactly equal (NaN where NaN), transforms to float64 round-off, stamp to the nanosecond."""
    np.testing.assert_array_equal(got.lidar_points, want.lidar_points)
    for name in ("camera_points", "labels", "intrinsics", "goal") + (("depth",) if depth else ()) + \
            (("rgb",) if rgb else ()):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    for name in ("pose", "T_base_lidar", "T_base_camera"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=1e-12, err_msg=name)
    assert got.meta["stamp_ns"] == round(want.stamp * 1e9)


@pytest.mark.parametrize("fmt", FORMATS)
def test_writer_round_trip_is_exact(tmp_path: Path, fmt: str) -> None:
    frames = [tiny_frame(i) for i in range(3)]
    path = write_frames(frames, bag_path(tmp_path, fmt), fmt)
    with open_source(path, progress=False) as src:
        assert len(src) == 3
        np.testing.assert_allclose(src.stamps, [50.0, 50.1, 50.2], rtol=0, atol=1e-9)
        for i in (2, 0, 1, -1):  # random access in any order
            assert_same(src[i], frames[i])
        frame = src[1]
        assert frame.meta["lidar_shape"] == [3, 8] and frame.meta["lidar_nonfinite"] == 1
        assert frame.class_names == tuple(Config().sensors.class_names)
        report = src.describe()
    assert report["frames"] == 3 and report["extrinsics"]["lidar"]["source"] == "tf_static"
    assert set(report["streams"]) >= {"lidar", "camera_cloud", "depth", "color", "labels", "camera_info", "pose",
                                      "goal", "tf_static"}
    assert report["sync"]["dropped"] == {k: 0 for k in report["sync"]["dropped"]}


@pytest.mark.parametrize(("fmt", "color"), [("ros1", "bgr8"), ("sqlite3", "png"), ("mcap", "jpeg"), ("ros1", "png")])
def test_writer_depth_mm_and_colour_formats(tmp_path: Path, fmt: str, color: str) -> None:
    frames = [tiny_frame(i) for i in range(2)]
    path = write_frames(frames, bag_path(tmp_path, fmt), fmt, color_format=color, depth_encoding="16UC1",
                        topics={"camera_cloud": None}, compress=True)
    with open_source(path, progress=False) as src:
        got = src[1]
        assert got.camera_points is None
        np.testing.assert_array_equal(got.depth, frames[1].depth)  # whole millimetres survive 16UC1
        if color == "jpeg":
            assert np.abs(got.rgb.astype(int) - frames[1].rgb).mean() < 60  # lossy, noise image
        else:
            np.testing.assert_array_equal(got.rgb, frames[1].rgb)
        assert src.describe()["streams"]["color"]["type"].endswith("CompressedImage" if color != "bgr8" else "Image")


@pytest.mark.parametrize("fmt", FORMATS)
def test_other_layouts_and_names_read_exactly(tmp_path: Path, fmt: str) -> None:
    """The reference's real-robot names, float64 big-endian LiDAR with padding and a padded row_step, header
    stamps apart from bag times, depth 32FC1 + CameraInfo, mono8 colour with padded rows, PoseStamped."""
    m = Msgs(fmt)
    rng = np.random.default_rng(7)
    messages, truth = [], []
    for i in range(3):
        ns, log = 10**9 * (20 + i), 10**9 * (20 + i) + 5_000_000  # recorded 5 ms after the stamp
        points = rng.normal(0, 5, (2, 5, 3))
        points[0, 1] = np.nan
        grey = rng.integers(0, 256, (H, W), dtype=np.uint8)
        depth = rng.uniform(0.2, 9.0, (H, W)).astype(np.float32)
        pose = make_transform(rpy_matrix(0.0, 0.0, 0.2 * i), (i, -i, 0.0))
        truth.append((ns, points, grey, depth, pose))
        messages += [
            ("/vlp_pcl", "sensor_msgs/msg/PointCloud2", log,
             m.cloud(ns, points, dtype=np.float64, big_endian=True, point_step=40, row_step=5 * 40 + 12)),
            ("/cam/depth", "sensor_msgs/msg/Image", log, m.image(ns + 2_000_000, depth, "32FC1", pad=4)),
            ("/cam/depth_info", "sensor_msgs/msg/CameraInfo", log, m.info(ns, K, H, W)),
            ("/cam/rgb", "sensor_msgs/msg/Image", log, m.image(ns - 3_000_000, grey, "mono8", pad=2)),
            ("/slam/pose", "geometry_msgs/msg/PoseStamped", log, m.pose_stamped(ns, pose)),
        ]
    path = write_bag(bag_path(tmp_path, fmt), fmt, messages)
    with open_source(path, progress=False) as src:
        report = src.describe()
        assert {r: s["topic"] for r, s in report["streams"].items()} == {
            "lidar": "/vlp_pcl", "depth": "/cam/depth", "camera_info": "/cam/depth_info", "color": "/cam/rgb",
            "pose": "/slam/pose"}
        assert report["extrinsics"]["lidar"]["source"] == "config"
        for i, (ns, points, grey, depth, pose) in enumerate(truth):
            frame = src[i]
            assert frame.meta["stamp_ns"] == ns
            np.testing.assert_array_equal(frame.lidar_points, points.reshape(-1, 3).astype(np.float32))
            np.testing.assert_array_equal(frame.rgb, np.repeat(grey[..., None], 3, axis=2))
            np.testing.assert_array_equal(frame.depth, depth)
            np.testing.assert_array_equal(frame.intrinsics, K)
            np.testing.assert_allclose(frame.pose, pose, atol=1e-12)
            np.testing.assert_array_equal(frame.T_base_lidar, Config().sensors.base_to_lidar())


@pytest.mark.parametrize("fmt", FORMATS)
def test_depth_16uc1_big_endian_labels_mono16_and_tf_pose(tmp_path: Path, fmt: str) -> None:
    m = Msgs(fmt)
    mount = make_transform(rpy_matrix(0.0, 0.1, 0.0), (0.2, 0.0, 0.5))
    cam_mount = make_transform(rpy_matrix(-np.pi / 2, 0.0, -np.pi / 2), (0.3, 0.0, 0.2))
    messages = [("/tf_static", "tf2_msgs/msg/TFMessage", 10**9,
                 m.tf(10**9, [("base_link", "lidar", mount), ("base_link", "cam_optical", cam_mount)]))]
    truth = []
    for i in range(2):
        ns = 10**9 * (3 + i)
        mm = np.arange(H * W, dtype=np.uint16).reshape(H, W) * 37 + 400
        labels = (np.arange(H * W).reshape(H, W) % 4 * 300).astype(np.uint16)
        odom_base = make_transform(rpy_matrix(0.0, 0.0, 0.5 * i), (2.0 * i, 1.0, 0.0))
        truth.append((mm, labels, make_transform(translation=(10.0, 0, 0)) @ odom_base))
        messages += [
            ("/tf", "tf2_msgs/msg/TFMessage", ns - 10_000_000,
             m.tf(ns - 10_000_000, [("map", "odom", make_transform(translation=(10.0, 0, 0))),
                                    ("odom", "base_link", odom_base)])),
            ("/points", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.ones((10, 3)) * i, frame_id="lidar")),
            ("/camera/depth/image", "sensor_msgs/msg/Image", ns,
             m.image(ns, mm, "16UC1", "cam_optical", big_endian=True)),
            ("/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo", ns, m.info(ns, K, H, W, "cam_optical")),
            ("/segmentation/labels", "sensor_msgs/msg/Image", ns, m.image(ns, labels, "mono16", "cam_optical")),
        ]
    path = write_bag(bag_path(tmp_path, fmt), fmt, messages)
    config = with_changes(Config(), {"sensors.class_names": ["c0", "c300", "c600", "c900"]})
    with open_source(path, config=config, progress=False) as src:
        report = src.describe()
        assert report["streams"]["labels"]["topic"] == "/segmentation/labels"
        assert report["extrinsics"]["lidar"] == {"frame_id": "lidar", "source": "tf_static"}
        assert report["extrinsics"]["camera"]["source"] == "tf_static"
        for i, (mm, labels, pose) in enumerate(truth):
            frame = src[i]
            np.testing.assert_array_equal(frame.depth, (mm / 1000.0).astype(np.float32))
            np.testing.assert_array_equal(frame.labels, labels.astype(np.int32))
            assert frame.class_names == ("c0", "c300", "c600", "c900")
            np.testing.assert_allclose(frame.pose, pose, atol=1e-12)  # map <- odom <- base_link from /tf
            np.testing.assert_allclose(frame.T_base_lidar, mount, atol=1e-12)
            np.testing.assert_allclose(frame.T_base_camera, cam_mount, atol=1e-12)


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_sync_within_slop_reports_dropped_and_unmatched(tmp_path: Path, fmt: str) -> None:
    m = Msgs(fmt)
    messages = []
    for i in range(5):
        ns = 10**9 * 2 + i * 100_000_000
        messages.append(("/lidar", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.full((4, 3), float(i)))))
        if i != 2:  # frame 2 has no camera cloud; the others come 40 ms late
            cam = ns + 40_000_000
            messages.append(("/rs/points", "sensor_msgs/msg/PointCloud2", cam,
                             m.cloud(cam, np.full((H, W, 3), float(i)), rgb=np.zeros((H, W, 3)), frame_id="cam")))
        messages.append(("/odom", "nav_msgs/msg/Odometry", ns, m.odometry(ns, make_transform(translation=(i, 0, 0)))))
    extra = 10**9 * 5
    messages.append(("/rs/points", "sensor_msgs/msg/PointCloud2", extra,
                     m.cloud(extra, np.zeros((H, W, 3)), rgb=np.zeros((H, W, 3)), frame_id="cam")))
    path = write_bag(bag_path(tmp_path, fmt), fmt, messages)
    with open_source(path, progress=False) as src:
        assert len(src) == 4
        assert [float(src[k].lidar_points[0, 0]) for k in range(4)] == [0.0, 1.0, 3.0, 4.0]
        assert [float(src[k].camera_points[0, 0, 0]) for k in range(4)] == [0.0, 1.0, 3.0, 4.0]
        assert [float(src[k].pose[0, 3]) for k in range(4)] == [0.0, 1.0, 3.0, 4.0]
        sync = src.describe()["sync"]
    assert sync["dropped"]["no camera cloud within slop"] == 1 and sync["unmatched"] == {"/rs/points": 1}
    tight = with_changes(Config(), {"sensors.sync_slop_s": 0.02})
    with open_source(path, config=tight, progress=False) as src:
        assert len(src) == 0 and src.describe()["sync"]["dropped"]["no camera cloud within slop"] == 5


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_named_topics_override_the_choice_by_type(tmp_path: Path, fmt: str) -> None:
    m = Msgs(fmt)
    messages = []
    for i in range(2):
        ns = 10**9 * (1 + i)
        messages += [("/velodyne_points", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.zeros((3, 3)))),
                     ("/front/scan_cloud", "sensor_msgs/msg/PointCloud2", ns, m.cloud(ns, np.ones((5, 3))))]
    path = write_bag(bag_path(tmp_path, fmt), fmt, messages)
    with open_source(path, progress=False) as src:
        assert src.describe()["streams"]["lidar"]["alternatives"] == ["/front/scan_cloud"]
    with open_source(path, lidar_topic="/front/scan_cloud", progress=False) as src:
        assert src[0].lidar_points.shape == (5, 3)
        assert src.describe()["streams"]["lidar"]["chosen"] == "named"


def test_frame_index_out_of_range_is_an_index_error(tmp_path: Path) -> None:
    path = write_frames([tiny_frame(0)], bag_path(tmp_path, "mcap"), "mcap")
    with open_source(path, progress=False) as src:
        with pytest.raises(FrameIndexError, match=r"frame 5: no frame 5: the source has 1 frame") as info:
            src[5]
        assert isinstance(info.value, IndexError) and isinstance(info.value, SourceError)
        assert [f.index for f in src] == [0]


def test_writer_topics_can_be_renamed_and_dropped(tmp_path: Path) -> None:
    path = write_ros2_bag([tiny_frame(0)], tmp_path / "b", topics={"lidar": "/velodyne_points", "labels": None,
                                                                   "goal": None})
    with open_source(path, progress=False) as src:
        report = src.describe()
    assert "/velodyne_points" in report["topics"] and "/labels" not in report["topics"]
    assert "/goal" not in report["topics"]
    with pytest.raises(SourceError, match="unknown stream role"):
        write_ros2_bag([tiny_frame(0)], tmp_path / "c", topics={"lidr": "/x"})
