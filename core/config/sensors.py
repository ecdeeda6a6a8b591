"""Sensor mounts, class names and stream synchronization: what a source does not carry itself."""

from __future__ import annotations

import numpy as np

from ..transforms import R_LINK_OPTICAL, make_transform, rpy_matrix
from ._fields import Section, param


class SensorParams(Section):
    """Extrinsics (used when a bag has no /tf_static), label class names, synchronization slop."""

    lidar_x_m: float = param(0.0, ge=-10, le=10, step=0.01, unit="m", help="LiDAR position in the base frame, x.")
    lidar_y_m: float = param(0.0, ge=-10, le=10, step=0.01, unit="m", help="LiDAR position in the base frame, y.")
    lidar_z_m: float = param(0.322, ge=-10, le=10, step=0.01, unit="m",
                             help="LiDAR position in the base frame, z (the Jackal's VLP-16: 0.322).")
    lidar_roll_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad", help="LiDAR mount roll.")
    lidar_pitch_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad", help="LiDAR mount pitch.")
    lidar_yaw_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad", help="LiDAR mount yaw.")
    camera_x_m: float = param(0.22, ge=-10, le=10, step=0.01, unit="m",
                              help="Camera position in the base frame, x (the Jackal's RealSense: 0.22).")
    camera_y_m: float = param(0.0, ge=-10, le=10, step=0.01, unit="m", help="Camera position in the base frame, y.")
    camera_z_m: float = param(0.184, ge=-10, le=10, step=0.01, unit="m",
                              help="Camera position in the base frame, z (the Jackal's RealSense: 0.184).")
    camera_roll_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad",
                                   help="Camera link roll (x forward, z up; the optical rotation is applied on top).")
    camera_pitch_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad",
                                    help="Camera link pitch (positive looks down).")
    camera_yaw_rad: float = param(0.0, ge=-3.1416, le=3.1416, step=0.01, unit="rad", help="Camera link yaw.")
    class_names: list[str] = param(["grass", "mud", "tree"],
                                   help="Names of the label image's class ids 0, 1, 2, ... when a source has none.")
    sync_slop_s: float = param(0.1, gt=0.0, le=10.0, step=0.01, unit="s",
                               help="Streams are matched into one frame when their stamps differ by less than this "
                                    "(the reference's approximate time synchronizer: 0.1 s).")

    def base_to_lidar(self) -> np.ndarray:
        """Base <- LiDAR 4 x 4 transform."""
        rotation = rpy_matrix(self.lidar_roll_rad, self.lidar_pitch_rad, self.lidar_yaw_rad)
        return make_transform(rotation, (self.lidar_x_m, self.lidar_y_m, self.lidar_z_m))

    def base_to_camera(self) -> np.ndarray:
        """Base <- camera *optical* frame 4 x 4 transform."""
        rotation = rpy_matrix(self.camera_roll_rad, self.camera_pitch_rad, self.camera_yaw_rad) @ R_LINK_OPTICAL
        return make_transform(rotation, (self.camera_x_m, self.camera_y_m, self.camera_z_m))
