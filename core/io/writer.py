"""Frames -> rosbags: a ROS 2 bag (sqlite3 or mcap) or a ROS 1 bag, written with rosbags' own writers.

Each Frame becomes one message per stream it carries, all stamped (header and bag time) with `frame.stamp`:

  role           default topic                          type
  lidar          /mid/points                            sensor_msgs/PointCloud2 (x, y, z float32; organized
                                                          height x width when meta["lidar_shape"] says so)
  camera_cloud   /realsense/depth/color/points          sensor_msgs/PointCloud2, organized, x y z + rgb
  color          /realsense/color/image_raw             sensor_msgs/Image rgb8/bgr8, or CompressedImage
                 (/realsense/color/image_raw/compressed   for color_format jpeg/png)
  depth          /realsense/depth/image_rect_raw        sensor_msgs/Image 32FC1 (m) or 16UC1 (mm)
  camera_info    /realsense/depth/camera_info           sensor_msgs/CameraInfo (K of the depth image)
  labels         /labels                                sensor_msgs/Image mono8 (mono16 past 255 classes)
  pose           /ground_truth/state                    nav_msgs/Odometry, world -> base_link
  goal           /goal                                  geometry_msgs/PointStamped, world frame
  tf_static      /tf_static                             tf2_msgs/TFMessage base_link -> velodyne and
                                                          base_link -> realsense_depth_optical_frame (once)

These are the reference simulation's names (vg_sync_node.py), so the reference node can play our bags.
`topics={"labels": None}` drops a stream; `topics={"lidar": "/velodyne_points"}` renames one. A Frame with
`meta["lidar_shape"] = (16, 1800)` (rows, columns) is written as an organized scan. The extrinsics of the
first frame go into /tf_static.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag1 import WriterError as Ros1WriterError
from rosbags.rosbag2 import StoragePlugin, WriterError
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ..errors import SourceError
from ..frame import Frame
from ..transforms import matrix_quaternion
from .images import encode_compressed, encode_image
from .pointcloud2 import CloudData, encode_cloud

DEFAULT_TOPICS: dict[str, str] = {
    "lidar": "/mid/points",
    "camera_cloud": "/realsense/depth/color/points",
    "color": "/realsense/color/image_raw",
    "depth": "/realsense/depth/image_rect_raw",
    "camera_info": "/realsense/depth/camera_info",
    "labels": "/labels",
    "pose": "/ground_truth/state",
    "goal": "/goal",
    "tf_static": "/tf_static",
}
FRAME_IDS: dict[str, str] = {"world": "world", "base": "base_link", "lidar": "velodyne",
                             "camera": "realsense_depth_optical_frame"}
ColorFormat = Literal["rgb8", "bgr8", "jpeg", "png"]
DepthEncoding = Literal["32FC1", "16UC1"]

_TYPES = {
    "lidar": "sensor_msgs/msg/PointCloud2", "camera_cloud": "sensor_msgs/msg/PointCloud2",
    "color": "sensor_msgs/msg/Image", "depth": "sensor_msgs/msg/Image", "camera_info": "sensor_msgs/msg/CameraInfo",
    "labels": "sensor_msgs/msg/Image", "pose": "nav_msgs/msg/Odometry", "goal": "geometry_msgs/msg/PointStamped",
    "tf_static": "tf2_msgs/msg/TFMessage",
}


def ros1_typestore() -> Typestore:
    """The ROS 1 Noetic typestore plus tf2_msgs/TFMessage, which rosbags' Noetic store lacks."""
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    return store


def _stamp_ns(stamp: float) -> int:
    return round(float(stamp) * 1e9)


class BagWriter:
    """Streams Frames into a new bag: `with BagWriter(path, fmt="ros2") as w: w.write(frame)`.

    fmt "ros2" (a folder; storage "sqlite3" or "mcap") or "ros1" (a .bag file). `compress` uses zstd chunks
    (mcap) or lz4 chunks (ROS 1); sqlite3 bags are not compressed. See the module docstring for the topics.
    """

    def __init__(self, path: str | os.PathLike[str], *, fmt: Literal["ros1", "ros2"] = "ros2",
                 storage: Literal["sqlite3", "mcap"] = "sqlite3", topics: Mapping[str, str | None] | None = None,
                 color_format: ColorFormat = "rgb8", depth_encoding: DepthEncoding = "32FC1",
                 compress: bool = False) -> None:
        self.path = Path(path)
        unknown = set(topics or {}) - set(DEFAULT_TOPICS)
        if unknown:
            raise SourceError(f"unknown stream role(s) {', '.join(sorted(unknown))} "
                              f"(known: {', '.join(DEFAULT_TOPICS)})", path=str(path))
        if color_format not in ("rgb8", "bgr8", "jpeg", "png"):
            raise SourceError(f"colour format {color_format!r} is not one of rgb8, bgr8, jpeg, png", path=str(path))
        if depth_encoding not in ("32FC1", "16UC1"):
            raise SourceError(f"depth encoding {depth_encoding!r} is not 32FC1 or 16UC1", path=str(path))
        self.topics = dict(DEFAULT_TOPICS)
        if color_format in ("jpeg", "png"):
            self.topics["color"] += "/compressed"
        self.topics.update(topics or {})
        self.color_format, self.depth_encoding, self.ros1 = color_format, depth_encoding, fmt == "ros1"
        self.typestore = ros1_typestore() if self.ros1 else get_typestore(Stores.ROS2_HUMBLE)
        self._types = self.typestore.types
        self._connections: dict[str, Any] = {}
        self._seq = 0
        self._tf_written = False
        try:
            if self.ros1:
                self._writer: Any = Ros1Writer(self.path)
                if compress:
                    self._writer.set_compression(Ros1Writer.CompressionFormat.LZ4)
            else:
                plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
                self._writer = Ros2Writer(self.path, version=9, storage_plugin=plugin)
                if compress and storage == "mcap":
                    self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._writer.open()
        except (Ros1WriterError, WriterError, OSError) as exc:
            raise SourceError(f"cannot create bag ({exc})", path=str(path)) from None
        self.frames_written = 0

    # -- message construction -------------------------------------------------------------------------------
    def _header(self, stamp_ns: int, frame_id: str) -> Any:
        time = self._types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        header_type = self._types["std_msgs/msg/Header"]
        if self.ros1:
            return header_type(seq=self._seq, stamp=time, frame_id=frame_id)
        return header_type(stamp=time, frame_id=frame_id)

    def _cloud(self, header: Any, cloud: CloudData) -> Any:
        field_type = self._types["sensor_msgs/msg/PointField"]
        fields = [field_type(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in cloud.fields]
        return self._types["sensor_msgs/msg/PointCloud2"](
            header=header, height=cloud.height, width=cloud.width, fields=fields, is_bigendian=cloud.is_bigendian,
            point_step=cloud.point_step, row_step=cloud.row_step, data=cloud.data, is_dense=cloud.is_dense)

    def _image(self, header: Any, pixels: np.ndarray, encoding: str) -> Any:
        step, data = encode_image(pixels, encoding)
        return self._types["sensor_msgs/msg/Image"](header=header, height=pixels.shape[0], width=pixels.shape[1],
                                                    encoding=encoding, is_bigendian=0, step=step, data=data)

    def _compressed(self, header: Any, rgb: np.ndarray) -> Any:
        data = np.frombuffer(encode_compressed(rgb, self.color_format), dtype=np.uint8)
        return self._types["sensor_msgs/msg/CompressedImage"](header=header, format=self.color_format, data=data)

    def _camera_info(self, header: Any, k: np.ndarray, size: tuple[int, int]) -> Any:
        p = np.zeros((3, 4))
        p[:, :3] = k
        matrices = {"d": np.zeros(5), "k": k.reshape(-1).astype(np.float64), "r": np.eye(3).reshape(-1),
                    "p": p.reshape(-1)}
        if self.ros1:
            matrices = {name.upper(): value for name, value in matrices.items()}
        roi = self._types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                               do_rectify=False)
        return self._types["sensor_msgs/msg/CameraInfo"](header=header, height=size[0], width=size[1],
                                                         distortion_model="plumb_bob", binning_x=0, binning_y=0,
                                                         roi=roi, **matrices)

    def _pose(self, transform: np.ndarray) -> Any:
        x, y, z, w = matrix_quaternion(transform[:3, :3])
        point = self._types["geometry_msgs/msg/Point"](x=float(transform[0, 3]), y=float(transform[1, 3]),
                                                       z=float(transform[2, 3]))
        quat = self._types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
        return self._types["geometry_msgs/msg/Pose"](position=point, orientation=quat)

    def _odometry(self, header: Any, pose: np.ndarray) -> Any:
        types = self._types
        vector = types["geometry_msgs/msg/Vector3"]
        twist = types["geometry_msgs/msg/Twist"](linear=vector(x=0.0, y=0.0, z=0.0),
                                                 angular=vector(x=0.0, y=0.0, z=0.0))
        return types["nav_msgs/msg/Odometry"](
            header=header, child_frame_id=FRAME_IDS["base"],
            pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=self._pose(pose), covariance=np.zeros(36)),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))

    def _transform(self, header: Any, child: str, transform: np.ndarray) -> Any:
        types = self._types
        x, y, z, w = matrix_quaternion(transform[:3, :3])
        translation = types["geometry_msgs/msg/Vector3"](x=float(transform[0, 3]), y=float(transform[1, 3]),
                                                         z=float(transform[2, 3]))
        rotation = types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
        return types["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id=child,
            transform=types["geometry_msgs/msg/Transform"](translation=translation, rotation=rotation))

    # -- writing -----------------------------------------------------------------------------------------------
    def _put(self, role: str, stamp_ns: int, message: Any) -> None:
        topic = self.topics.get(role)
        if not topic:
            return
        msgtype = "sensor_msgs/msg/CompressedImage" if role == "color" and self.color_format in ("jpeg", "png") \
            else _TYPES[role]
        if role not in self._connections:
            extra = {"latching": 1} if self.ros1 and role == "tf_static" else {}
            self._connections[role] = self._writer.add_connection(topic, msgtype, typestore=self.typestore, **extra)
        raw = self.typestore.serialize_ros1(message, msgtype) if self.ros1 \
            else self.typestore.serialize_cdr(message, msgtype)
        self._writer.write(self._connections[role], stamp_ns, raw)

    def _wants(self, role: str) -> bool:
        return bool(self.topics.get(role))

    def write(self, frame: Frame) -> None:
        """Append one Frame (its streams that have a topic)."""
        ns = _stamp_ns(frame.stamp)
        ids = FRAME_IDS
        if not self._tf_written and self._wants("tf_static"):
            transforms = [self._transform(self._header(ns, ids["base"]), ids["lidar"], frame.T_base_lidar),
                          self._transform(self._header(ns, ids["base"]), ids["camera"], frame.T_base_camera)]
            self._put("tf_static", ns, self._types["tf2_msgs/msg/TFMessage"](transforms=transforms))
        self._tf_written = True
        points = frame.lidar_points
        shape = frame.meta.get("lidar_shape")
        if shape is not None and int(np.prod(shape)) == points.shape[0] and len(shape) == 2:
            points = points.reshape(int(shape[0]), int(shape[1]), 3)
        if self._wants("lidar"):
            self._put("lidar", ns, self._cloud(self._header(ns, ids["lidar"]), encode_cloud(points)))
        camera = self._header(ns, ids["camera"])
        if frame.camera_points is not None and self._wants("camera_cloud"):
            self._put("camera_cloud", ns, self._cloud(camera, encode_cloud(frame.camera_points, rgb=frame.rgb)))
        if frame.rgb is not None and self._wants("color"):
            message = self._compressed(camera, frame.rgb) if self.color_format in ("jpeg", "png") \
                else self._image(camera, frame.rgb, self.color_format)
            self._put("color", ns, message)
        if frame.depth is not None and self._wants("depth"):
            self._put("depth", ns, self._image(camera, frame.depth, self.depth_encoding))
        if frame.intrinsics is not None and frame.image_size is not None and self._wants("camera_info"):
            self._put("camera_info", ns, self._camera_info(camera, frame.intrinsics, frame.image_size))
        if frame.labels is not None and self._wants("labels"):
            labels = frame.labels
            if labels.size and (labels.min() < 0 or labels.max() > 65535):
                raise SourceError(f"label ids {labels.min()}..{labels.max()} do not fit mono16", path=str(self.path),
                                  frame=frame.index)
            encoding = "mono8" if not labels.size or labels.max() <= 255 else "mono16"
            self._put("labels", ns, self._image(camera, labels, encoding))
        if self._wants("pose"):
            self._put("pose", ns, self._odometry(self._header(ns, ids["world"]), frame.pose))
        if frame.goal is not None and self._wants("goal"):
            point = self._types["geometry_msgs/msg/Point"](x=float(frame.goal[0]), y=float(frame.goal[1]), z=0.0)
            self._put("goal", ns, self._types["geometry_msgs/msg/PointStamped"](header=self._header(ns, ids["world"]),
                                                                                point=point))
        self._seq += 1
        self.frames_written += 1

    def close(self) -> None:
        """Finish the bag (index, metadata)."""
        self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()  # also after an error: the frames written so far stay a valid bag


def write_ros2_bag(frames: Iterable[Frame], path: str | os.PathLike[str], *,
                   storage: Literal["sqlite3", "mcap"] = "sqlite3", topics: Mapping[str, str | None] | None = None,
                   color_format: ColorFormat = "rgb8", depth_encoding: DepthEncoding = "32FC1",
                   compress: bool = False) -> Path:
    """Write Frames to a new ROS 2 bag folder at `path` (sqlite3 or mcap storage); returns the folder."""
    with BagWriter(path, fmt="ros2", storage=storage, topics=topics, color_format=color_format,
                   depth_encoding=depth_encoding, compress=compress) as writer:
        for frame in frames:
            writer.write(frame)
    return Path(path)


def write_ros1_bag(frames: Iterable[Frame], path: str | os.PathLike[str], *,
                   topics: Mapping[str, str | None] | None = None, color_format: ColorFormat = "rgb8",
                   depth_encoding: DepthEncoding = "32FC1", compress: bool = False) -> Path:
    """Write Frames to a new ROS 1 `.bag` file at `path`; returns the file."""
    with BagWriter(path, fmt="ros1", topics=topics, color_format=color_format, depth_encoding=depth_encoding,
                   compress=compress) as writer:
        for frame in frames:
            writer.write(frame)
    return Path(path)
