"""ROS messages -> a Frame: what a bag's frame and a live robot's frame are made of, in one place.

A frame is the LiDAR cloud of one scan plus, for each camera role synchronized to it, one message (an
organized camera cloud, a colour image, a depth image, a label image), the pose and goal looked up at the
scan's stamp, the camera intrinsics and the extrinsics. `core/io/rosbag.py` reads those messages from a bag,
`core/io/foxglove/` receives them from a robot; both hand them to `build_frame`.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import FrameError, SourceError
from ..frame import Frame
from .bagtopics import COMPRESSED, ODOMETRY, POINT_STAMPED, POSE_STAMPED
from .images import compressed_labels, compressed_rgb, image_depth, image_labels, image_rgb
from .pointcloud2 import has_color, read_rgb, read_xyz
from .tf import pose_matrix


@dataclass(frozen=True)
class RoleMessage:
    """One decoded message in its role: the topic it came on, its type (ROS 2 style name) and the message."""

    topic: str
    msgtype: str
    message: Any


def stamp_ns(message: Any) -> int:
    """The header stamp of a message, ns."""
    stamp = message.header.stamp
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def pose_value(message: Any, msgtype: str) -> np.ndarray:
    """world <- base 4 x 4 of an Odometry, PoseStamped or PoseWithCovarianceStamped; FrameError for NaN/Inf."""
    pose = message.pose if msgtype == POSE_STAMPED else message.pose.pose
    value = pose_matrix(pose)
    if not np.all(np.isfinite(value)):
        raise FrameError("pose contains NaN or Inf")
    return value


def child_frame(message: Any, msgtype: str) -> str | None:
    """The base frame an Odometry names (child_frame_id), else None."""
    return str(message.child_frame_id).lstrip("/") if msgtype == ODOMETRY else None


def goal_value(message: Any, msgtype: str) -> tuple[float, float]:
    """World x, y (m) of a PointStamped or PoseStamped goal."""
    point = message.point if msgtype == POINT_STAMPED else message.pose.position
    return float(point.x), float(point.y)


@contextmanager
def _reading(source: str, topic: str, index: int) -> Iterator[None]:
    try:
        yield
    except FrameError as exc:
        raise SourceError(str(exc), path=source, topic=topic, frame=index) from None


def build_frame(messages: Mapping[str, RoleMessage], *, stamp: int, pose: np.ndarray, goal: Any,
                intrinsics: np.ndarray | None, base_to_lidar: np.ndarray, base_to_camera: np.ndarray,
                class_names: tuple[str, ...], source: str, index: int, topics: Mapping[str, str]) -> Frame:
    """The Frame of one scan (`stamp` in ns) from its messages by role (lidar, camera_cloud, color, depth,
    labels); SourceError naming the topic when a message cannot be read."""
    lidar = messages["lidar"]
    with _reading(source, lidar.topic, index):
        organized = read_xyz(lidar.message, organized=True)
    points = organized.reshape(-1, 3)
    finite = np.isfinite(points).all(axis=1)
    if not finite.any():
        raise SourceError(f"LiDAR cloud has no finite points ({points.shape[0]} points, all NaN/Inf)",
                          path=source, topic=lidar.topic, frame=index)
    meta: dict[str, Any] = {"lidar_nonfinite": int((~finite).sum()), "stamp_ns": stamp, "topics": dict(topics)}
    if organized.shape[0] > 1:
        meta["lidar_shape"] = [int(organized.shape[0]), int(organized.shape[1])]
    camera: dict[str, Any] = {}
    if (cloud := messages.get("camera_cloud")) is not None:
        with _reading(source, cloud.topic, index):
            camera["camera_points"] = read_xyz(cloud.message, organized=True)
            if has_color(cloud.message):
                camera["rgb"] = read_rgb(cloud.message)
    if (color := messages.get("color")) is not None:
        with _reading(source, color.topic, index):
            camera["rgb"] = compressed_rgb(color.message) if color.msgtype == COMPRESSED \
                else image_rgb(color.message)
    if (depth := messages.get("depth")) is not None:
        with _reading(source, depth.topic, index):
            camera["depth"] = image_depth(depth.message)
    if intrinsics is not None and ("depth" in messages or "camera_cloud" in messages):
        camera["intrinsics"] = intrinsics
    if (labels := messages.get("labels")) is not None:
        with _reading(source, labels.topic, index):
            camera["labels"] = compressed_labels(labels.message) if labels.msgtype == COMPRESSED \
                else image_labels(labels.message)
        camera["class_names"] = tuple(class_names)
    try:
        return Frame(lidar_points=points, stamp=stamp / 1e9, pose=pose, goal=goal, T_base_lidar=base_to_lidar,
                     T_base_camera=base_to_camera, source=source, index=index, meta=meta, **camera)
    except FrameError as exc:
        raise SourceError(str(exc), path=source, frame=index) from None
