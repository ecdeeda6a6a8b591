"""Frames and angles: spherical coordinates in the LiDAR frame, rigid transforms, the Jackal's mounts.

Conventions (REP-103): base and LiDAR x forward, y left, z up; camera optical z forward, x right, y down.
Azimuth a = atan2(y, x) in [-pi, pi), elevation b = atan2(z, hypot(x, y)), range r = |p|. The reference
code uses the polar angle pi/2 - b.
"""

from __future__ import annotations

import numpy as np

# Rotation taking camera-optical coordinates to camera-link (REP-103 body) coordinates.
R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

# The Jackal's mounts (worlds/grass_mud/world.json): LiDAR 0.322 m above base, camera 0.22 m ahead, 0.184 up.
JACKAL_BASE_TO_LIDAR_M = (0.0, 0.0, 0.322)
JACKAL_BASE_TO_CAMERA_M = (0.22, 0.0, 0.184)


def to_spherical(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 3) Cartesian points (m) -> azimuth (rad), elevation (rad), range (m)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    horizontal = np.hypot(x, y)
    return np.arctan2(y, x), np.arctan2(z, horizontal), np.sqrt(horizontal * horizontal + z * z)


def from_spherical(azimuth: np.ndarray, elevation: np.ndarray, rng: np.ndarray) -> np.ndarray:
    """Azimuth (rad), elevation (rad), range (m) -> (N, 3) Cartesian points (m)."""
    cos_b = np.cos(elevation)
    return np.stack([rng * cos_b * np.cos(azimuth), rng * cos_b * np.sin(azimuth), rng * np.sin(elevation)],
                    axis=-1)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def make_transform(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A 4 x 4 homogeneous transform from a 3 x 3 rotation and a translation (m)."""
    transform = np.eye(4)
    if rotation is not None:
        transform[:3, :3] = rotation
    transform[:3, 3] = translation
    return transform


def pose_2d(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """World <- base transform of a robot at (x, y, z) m with heading yaw (rad), level."""
    c, s = np.cos(yaw), np.sin(yaw)
    return make_transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), (x, y, z))


def planar(transform: np.ndarray) -> np.ndarray:
    """The 4 x 4 transform with its translation and its yaw alone (roll and pitch dropped), as a 2-D pose."""
    yaw = np.arctan2(transform[1, 0], transform[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return make_transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), transform[:3, 3])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (rad)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w), as ROS orders it."""
    q = np.array([w, x, y, z], dtype=float)
    norm = np.linalg.norm(q)
    if norm == 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = q / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return float(x), float(y), float(z), float(w)


def jackal_base_to_lidar() -> np.ndarray:
    """Base <- LiDAR transform of the Jackal's VLP-16 mount."""
    return make_transform(translation=JACKAL_BASE_TO_LIDAR_M)


def jackal_base_to_camera() -> np.ndarray:
    """Base <- camera *optical* frame transform of the Jackal's RealSense mount."""
    return make_transform(R_LINK_OPTICAL, JACKAL_BASE_TO_CAMERA_M)


def apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4 x 4 transform to (..., 3) points."""
    return points @ transform[:3, :3].T + transform[:3, 3]
