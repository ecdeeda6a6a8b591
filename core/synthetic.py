"""A synthetic frame maker for tests and demos: hand-built terrain with one feature per direction.

Seen from the robot at the origin facing +x (world = base frame by default):
  ahead  (|a| < 0.55)    flat ground; optionally a 5 m wide mud strip from 0.8 m ahead (visual only, flat)
  right  (a ~ -0.7..-1)  a wall 2.5 m high, 3.5 m away
  left   (a ~ 0.6..1.9)  a slope of 30 deg (steeper than b_max_s) rising from 2.5 m to a 2 m plateau
  behind (|a| > 2.0)     a ditch 2 m deep whose edge is 1.5 m behind the robot, across the +-pi seam
The LiDAR (VLP-16: 16 beams -15..+15 deg, 0.2 deg azimuth step) and the RGB-D camera are ray-cast against
this height field. Two camera classes: grass (navigable by default) and mud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .frame import Frame
from .transforms import apply, jackal_base_to_camera, jackal_base_to_lidar, pose_2d

CLASS_NAMES = ("grass", "mud")
GRASS_RGB = (196, 222, 142)   # inside the reference segmenter's navigable range
MUD_RGB = (112, 86, 58)


@dataclass(frozen=True)
class Scene:
    """Which features the height field has (world coordinates, metres)."""

    wall: bool = True
    slope: bool = True
    ditch: bool = True
    mud_ahead: bool = True
    slope_deg: float = 30.0
    mud_half_width_m: float = 2.5
    max_height: float = 2.5   # no terrain above this: rays climbing past it are lost to the sky

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (m) at world (x, y)."""
        h = np.zeros(np.broadcast(x, y).shape)
        if self.wall:
            h = np.where((x > 3.5) & (x < 3.9) & (y > -6.0) & (y < -3.0), 2.5, h)
        if self.slope:
            ramp = np.clip(math.tan(math.radians(self.slope_deg)) * (y - 2.5), 0.0, 2.0)
            h = np.where((x > -1.0) & (x < 3.5) & (y > 2.5), ramp, h)
        if self.ditch:
            h = np.where((x > -14.0) & (x < -1.5) & (y > -3.0) & (y < 3.0), -2.0, h)
        return h

    def labels(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Class id (0 grass, 1 mud) at world (x, y)."""
        mud = self.mud_ahead & (x > 0.8) & (x < 12.0) & (np.abs(y) < self.mud_half_width_m)
        return mud.astype(np.int32)


def _cast(scene: Scene, origins: np.ndarray, directions: np.ndarray, max_range: float,
          step: float = 0.05) -> np.ndarray:
    """Range (m) along each unit ray to the height field, NaN when nothing is hit within max_range."""
    n = directions.shape[0]
    hit_t = np.full(n, np.nan)
    active = np.ones(n, bool)
    t_prev = np.zeros(n)
    for t in np.arange(step, max_range + step, step):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        p = origins[idx] + directions[idx] * t
        below = p[:, 2] < scene.height(p[:, 0], p[:, 1])
        if below.any():
            rays = idx[below]
            lo, hi = t_prev[rays], np.full(rays.size, t)
            for _ in range(12):   # bisection to ~0.01 mm
                mid = 0.5 * (lo + hi)
                q = origins[rays] + directions[rays] * mid[:, None]
                inside = q[:, 2] < scene.height(q[:, 0], q[:, 1])
                hi, lo = np.where(inside, mid, hi), np.where(inside, lo, mid)
            hit_t[rays] = hi
            active[rays] = False
        t_prev[idx] = t
        escaped = (p[:, 2] > scene.max_height + 0.1) & (directions[idx, 2] >= 0)
        active[idx[escaped]] = False
    return hit_t


def _lidar_directions(azimuth_step_deg: float) -> tuple[np.ndarray, tuple[int, int]]:
    elevations = np.radians(np.arange(-15.0, 15.1, 2.0))
    azimuths = np.radians(np.arange(0.0, 360.0, azimuth_step_deg)) - math.pi
    bb, aa = np.meshgrid(elevations, azimuths, indexing="ij")
    d = np.stack([np.cos(bb) * np.cos(aa), np.cos(bb) * np.sin(aa), np.sin(bb)], axis=-1)
    return d.reshape(-1, 3), (elevations.size, azimuths.size)


def intrinsics_for(width: int, height: int, hfov_deg: float = 69.0) -> np.ndarray:
    """Pinhole K for an image of width x height pixels with the given horizontal field of view (deg)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


@lru_cache(maxsize=16)
def _render(scene: Scene, x: float, y: float, yaw: float, azimuth_step_deg: float, width: int, height: int,
            camera: bool) -> tuple:
    pose = pose_2d(x, y, yaw)
    T_wl = pose @ jackal_base_to_lidar()
    dirs, shape = _lidar_directions(azimuth_step_deg)
    world_dirs = dirs @ T_wl[:3, :3].T
    rng = _cast(scene, np.broadcast_to(T_wl[:3, 3], dirs.shape), world_dirs, 40.0)
    lidar = (dirs * rng[:, None]).astype(np.float32)
    if not camera:
        return pose, lidar, shape, None
    K = intrinsics_for(width, height)
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1).reshape(-1, 3)
    T_wc = pose @ jackal_base_to_camera()
    world_rays = rays @ T_wc[:3, :3].T
    norms = np.linalg.norm(world_rays, axis=1)
    t = _cast(scene, np.broadcast_to(T_wc[:3, 3], rays.shape), world_rays / norms[:, None], 12.0) / norms
    depth = t.reshape(height, width)          # along the optical axis, since rays have z = 1
    depth = np.where(depth <= 10.0, depth, np.nan)
    points = rays.reshape(height, width, 3) * depth[..., None]
    hit = apply(T_wc, np.nan_to_num(points.reshape(-1, 3)))
    labels = scene.labels(hit[:, 0], hit[:, 1]).reshape(height, width)
    labels = np.where(np.isfinite(depth), labels, 0)
    return pose, lidar, shape, (depth.astype(np.float32), points.astype(np.float32), labels, K)


def make_frame(scene: Scene | None = None, *, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
               goal: tuple[float, float] | None = (10.0, 0.0), camera: bool = True, width: int = 320,
               height: int = 240, azimuth_step_deg: float = 0.2, range_noise_m: float = 0.0,
               seed: int = 0) -> Frame:
    """A Frame of the synthetic scene seen from (x, y) m with heading yaw (rad): LiDAR, RGB-D, labels, goal."""
    scene = scene or Scene()
    pose, lidar, shape, cam = _render(scene, x, y, yaw, azimuth_step_deg, width, height, camera)
    rng = np.random.default_rng(seed)
    if range_noise_m > 0:
        norms = np.linalg.norm(lidar, axis=1, keepdims=True)
        lidar = lidar * (1.0 + rng.normal(0.0, range_noise_m, norms.shape) / np.where(norms > 0, norms, 1.0))
    kwargs: dict = {}
    if cam is not None:
        depth, points, labels, K = cam
        palette = np.array([GRASS_RGB, MUD_RGB], float)
        rgb = palette[labels] + rng.normal(0.0, 6.0, (*labels.shape, 3))
        kwargs = dict(rgb=np.clip(rgb, 0, 255).astype(np.uint8), depth=depth, labels=labels,
                      class_names=CLASS_NAMES, camera_points=points, intrinsics=K)
    return Frame(lidar_points=lidar, stamp=0.0, pose=pose, goal=None if goal is None else np.asarray(goal),
                 source="synthetic", meta={"lidar_shape": shape, "scene": scene}, **kwargs)
