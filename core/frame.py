"""Frame: one synchronized observation (LiDAR cloud, optional RGB-D camera and labels, pose, goal).

Loaders, the simulator and the synthetic maker all produce `Frame`s; the engine consumes them. A Frame is
validated on construction (shapes, dtypes, matching image sizes) and its arrays are read-only, so results
cached against its `uid` stay valid.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FrameError
from .transforms import apply, jackal_base_to_camera, jackal_base_to_lidar

_uids = itertools.count(1)


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _as(name: str, value: Any, dtype: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        array = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise FrameError(f"{name}: cannot be read as {np.dtype(dtype).name} array ({exc})") from None
    mismatch = array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=False))
    if mismatch:
        want = " x ".join("N" if s is None else str(s) for s in shape)
        raise FrameError(f"{name}: expected shape {want}, got {' x '.join(map(str, array.shape))}")
    return _frozen(array)


@dataclass(frozen=True, eq=False)
class Frame:
    """One observation. Units: metres, seconds, radians; LiDAR points in the LiDAR frame.

    lidar_points   (N, 3) float32, LiDAR frame (NaN/Inf rows allowed; the engine drops them)
    stamp          seconds
    pose           (4, 4) world <- base
    rgb            (H, W, 3) uint8, RGB order
    depth          (H, W) float32 metres along the optical axis (0 or NaN = no return)
    labels         (H, W) int class ids into `class_names` (ids outside that list are unlabelled)
    camera_points  (H, W, 3) float32 organized cloud in the camera optical frame, aligned with rgb
    intrinsics     (3, 3) pinhole K of the depth image
    T_base_lidar   (4, 4) base <- LiDAR
    T_base_camera  (4, 4) base <- camera optical frame
    goal           (2,) world x, y of the navigation goal, if the source carries one
    """

    lidar_points: np.ndarray
    stamp: float = 0.0
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    labels: np.ndarray | None = None
    class_names: tuple[str, ...] = ()
    camera_points: np.ndarray | None = None
    intrinsics: np.ndarray | None = None
    T_base_lidar: np.ndarray = field(default_factory=jackal_base_to_lidar)
    T_base_camera: np.ndarray = field(default_factory=jackal_base_to_camera)
    goal: np.ndarray | None = None
    source: str = ""
    index: int = 0
    meta: dict[str, Any] = field(default_factory=dict)
    uid: int = field(default_factory=lambda: next(_uids))

    def __post_init__(self) -> None:
        put = object.__setattr__
        points = _as("lidar_points", self.lidar_points, np.float32, (None, 3))
        put(self, "lidar_points", points)
        put(self, "stamp", float(self.stamp))
        for name in ("pose", "T_base_lidar", "T_base_camera"):
            put(self, name, _as(name, getattr(self, name), np.float64, (4, 4)))
        if not np.all(np.isfinite(self.pose)):
            raise FrameError("pose: contains NaN or Inf")
        put(self, "class_names", tuple(str(c) for c in self.class_names))
        if self.goal is not None:
            put(self, "goal", _as("goal", self.goal, np.float64, (2,)))
        if self.intrinsics is not None:
            put(self, "intrinsics", _as("intrinsics", self.intrinsics, np.float64, (3, 3)))
        size: tuple[int, int] | None = None
        for name, dtype, tail in (("camera_points", np.float32, (3,)), ("rgb", np.uint8, (3,)),
                                  ("depth", np.float32, ()), ("labels", np.int32, ())):
            value = getattr(self, name)
            if value is None:
                continue
            array = _as(name, value, dtype, (None, None, *tail))
            if size is not None and array.shape[:2] != size:
                raise FrameError(f"{name}: image size {array.shape[1]} x {array.shape[0]} differs from the "
                                 f"camera's {size[1]} x {size[0]} (width x height)")
            size = array.shape[:2]
            put(self, name, array)
        if self.depth is not None and self.camera_points is None and self.intrinsics is None:
            raise FrameError("depth: a depth image needs camera intrinsics (or an organized camera cloud)")
        if self.labels is not None and not self.class_names:
            raise FrameError("labels: a label image needs class_names")

    @property
    def has_camera(self) -> bool:
        """True when the frame carries a camera cloud (organized, or depth + intrinsics)."""
        return self.camera_points is not None or (self.depth is not None and self.intrinsics is not None)

    @property
    def image_size(self) -> tuple[int, int] | None:
        """(height, width) of the camera images, or None without a camera."""
        for value in (self.camera_points, self.rgb, self.depth, self.labels):
            if value is not None:
                return value.shape[:2]
        return None

    @property
    def T_lidar_camera(self) -> np.ndarray:
        """LiDAR <- camera optical frame transform."""
        return np.linalg.inv(self.T_base_lidar) @ self.T_base_camera

    @property
    def T_world_lidar(self) -> np.ndarray:
        """World <- LiDAR transform."""
        return self.pose @ self.T_base_lidar

    def camera_cloud(self) -> np.ndarray | None:
        """(H, W, 3) organized camera cloud in the optical frame (m), NaN where there is no return."""
        if self.camera_points is not None:
            return self.camera_points
        if self.depth is None or self.intrinsics is None:
            return None
        cached = self.__dict__.get("_depth_cloud")
        if cached is None:
            cached = _frozen(self._cloud_from_depth())
            self.__dict__["_depth_cloud"] = cached   # frames are immutable: compute once
        return cached

    def _cloud_from_depth(self) -> np.ndarray:
        height, width = self.depth.shape
        fx, fy, cx, cy = self.intrinsics[0, 0], self.intrinsics[1, 1], self.intrinsics[0, 2], self.intrinsics[1, 2]
        u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
        z = np.where(np.isfinite(self.depth) & (self.depth > 0), self.depth, np.nan).astype(np.float32)
        return np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=-1)

    def camera_cloud_in_lidar(self) -> np.ndarray | None:
        """(H, W, 3) organized camera cloud moved into the LiDAR frame (m)."""
        cloud = self.camera_cloud()
        return None if cloud is None else apply(self.T_lidar_camera, cloud.astype(np.float64)).astype(np.float32)
