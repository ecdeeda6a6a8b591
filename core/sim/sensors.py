"""Simulated sensors by ray casting one open3d scene: a VLP-16-like LiDAR and a front RGB-D camera.

RGB colours (class base colour x light shading + world-fixed texture + per-pixel noise) are chosen against
the paper's RGB range segmenter with the reference's thresholds (navigable when r in [155.55, 255],
g in [188.7, 255], b in [107.1, 175.95], see `core.config.visual.SegmenterParams`):

    grass (196, 222, 142)  inside the box with margins of about 30 grey levels; dark texture patches and
                           shaded slopes still push a few per cent of grass pixels outside it
    mud   (122, 96, 66)    outside on r and g by more than 60 grey levels
    tree  (92, 72, 54)     bark, outside on every channel but b
    sky   (172, 204, 236)  no return; outside on b

so the segmenter must cope with texture noise but separates the classes for nearly every pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import SimParams
from .mesh import WorldScene
from .world import World

GRASS_RGB = (196.0, 222.0, 142.0)
MUD_RGB = (122.0, 96.0, 66.0)
TREE_RGB = (92.0, 72.0, 54.0)
SKY_RGB = (172.0, 204.0, 236.0)
SUN_DIRECTION = np.array([0.35, 0.25, 0.90]) / np.linalg.norm([0.35, 0.25, 0.90])
UNLABELLED = 255         # label id of sky pixels: no class (the usual "ignore" id; fits mono8 label images)
_SUN32 = SUN_DIRECTION.astype(np.float32)
_BASE_RGB = np.array([SKY_RGB, GRASS_RGB, MUD_RGB, TREE_RGB], dtype=np.float32)   # by code: sky, ground, mud, trunk
_TEXTURE_TINT = np.array([0.9, 1.0, 0.7], dtype=np.float32)


def _rotate(directions: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(N, 3) directions rotated by a 3 x 3 matrix, without BLAS: OpenBLAS's threads would spin on after the
    product and take the cores open3d's ray-casting threads need (a 2-thread step ran 40 ms instead of 26)."""
    return np.einsum("ij,kj->ik", directions, rotation)


class NoisePool:
    """Standard normal noise drawn once; each frame takes a window at a random offset (fast, seeded)."""

    def __init__(self, size: int = 1 << 21, seed: int = 5) -> None:
        self._values = np.random.default_rng(seed).standard_normal(size, dtype=np.float32)

    def take(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n standard normal values (float32), from an offset drawn from `rng`."""
        if n > self._values.size:
            return rng.standard_normal(n, dtype=np.float32)
        start = int(rng.integers(0, self._values.size - n + 1))
        return self._values[start:start + n]

_VLP16_ELEVATIONS_DEG = np.arange(-15.0, 16.0, 2.0)


class Lidar:
    """A 16-ring spinning LiDAR: ring r at elevation -15 + 2 r deg, columns from azimuth -pi upward."""

    def __init__(self, params: SimParams) -> None:
        columns = int(round(360.0 / params.lidar_azimuth_step_deg))
        azimuth = -np.pi + np.arange(columns) * (2 * np.pi / columns)
        elevation = np.radians(_VLP16_ELEVATIONS_DEG)
        b, a = np.meshgrid(elevation, azimuth, indexing="ij")                     # [16, C]
        self.shape = (elevation.size, columns)
        self.directions = np.stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)],
                                   axis=-1).reshape(-1, 3).astype(np.float32)     # [16 C, 3] unit, LiDAR frame
        self.noise_m = params.lidar_range_noise_m
        self.max_range_m = params.lidar_max_range_m
        self.threads = params.raycast_threads
        self._noise = NoisePool(seed=3)

    def scan(self, scene: WorldScene, T_world_lidar: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(16 C, 3) float32 points in the LiDAR frame (m), ring-major; NaN rows where nothing returns."""
        rotation, origin = T_world_lidar[:3, :3].astype(np.float32), T_world_lidar[:3, 3].astype(np.float32)
        rays = np.empty((len(self.directions), 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = _rotate(self.directions, rotation)
        t_hit = scene.cast(rays, self.threads)["t_hit"]
        if self.noise_m > 0:
            t_hit = t_hit + self._noise.take(rng, t_hit.size) * np.float32(self.noise_m)
        t_hit[~(t_hit <= self.max_range_m) | (t_hit <= 0)] = np.nan
        return self.directions * t_hit[:, None]


@dataclass(frozen=True)
class CameraImage:
    """One RGB-D render: images aligned pixel for pixel, and the organized cloud in the optical frame."""

    rgb: np.ndarray            # (H, W, 3) uint8
    depth: np.ndarray          # (H, W) float32 m, 0 = no return
    labels: np.ndarray         # (H, W) int32 class ids, UNLABELLED for sky
    points: np.ndarray         # (H, W, 3) float32 m, optical frame, NaN = no return


def _texture(seed: int, size: int, smooth: int) -> np.ndarray:
    """A tileable (size, size) noise field of unit standard deviation (box-smoothed white noise)."""
    noise = np.random.default_rng(seed).normal(size=(size, size))
    spectrum = np.fft.fft2(noise)
    k = np.fft.fftfreq(size)
    kernel = np.sinc(k[:, None] * smooth) * np.sinc(k[None, :] * smooth)     # box filter, wraps around
    field = np.real(np.fft.ifft2(spectrum * kernel))
    return (field / field.std()).astype(np.float32)


class Camera:
    """A pinhole RGB-D camera; depth along the optical axis, colours from the class of the surface hit."""

    def __init__(self, params: SimParams) -> None:
        w, h = params.camera_width_px, params.camera_height_px
        fx = (w / 2) / np.tan(np.radians(params.camera_hfov_deg) / 2)
        fy = (h / 2) / np.tan(np.radians(params.camera_vfov_deg) / 2)
        cx, cy = (w - 1) / 2, (h - 1) / 2
        self.size = (h, w)
        self.intrinsics = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        self.directions = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)],
                                   -1).reshape(-1, 3).astype(np.float32)                  # z = 1
        self.depth_range_m = (params.camera_depth_min_m, params.camera_depth_max_m)
        self.depth_noise_m = params.camera_depth_noise_m
        self.rgb_noise = params.camera_rgb_noise
        self.texture_strength = params.camera_texture
        self.shading = params.camera_shading
        self.threads = params.raycast_threads
        self._fine = _texture(11, 512, 3)        # texel 4 cm: blades and clods
        self._coarse = _texture(23, 256, 6)      # texel 40 cm: patches
        self._noise = NoisePool()

    def _texture_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        fine = self._fine[(y * 25.0).astype(np.int32) & 511, (x * 25.0).astype(np.int32) & 511]   # 4 cm texels
        coarse = self._coarse[(y * 2.5).astype(np.int32) & 255, (x * 2.5).astype(np.int32) & 255]  # 40 cm
        return 0.6 * fine + 0.8 * coarse

    def render(self, scene: WorldScene, world: World, T_world_camera: np.ndarray, class_ids: dict[str, int],
               rng: np.random.Generator) -> CameraImage:
        """Render one RGB-D frame from the optical frame pose T_world_camera (4 x 4)."""
        h, w = self.size
        rotation, origin = T_world_camera[:3, :3].astype(np.float32), T_world_camera[:3, 3].astype(np.float32)
        rays = np.empty((h * w, 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = _rotate(self.directions, rotation)
        hit = scene.cast(rays, self.threads)
        t = hit["t_hit"]                                       # = depth, since the directions have z = 1
        found = np.isfinite(t)
        idx = np.flatnonzero(found)
        p = origin + rays[idx, 3:] * t[idx, None]              # world points of the hits
        code = np.zeros(h * w, dtype=np.int64)                 # 0 sky, 1 ground, 2 mud, 3 trunk
        trunk = hit["geometry_ids"][idx] == scene.trunk_id
        mud = ~trunk & world.in_mud(p[:, 0], p[:, 1], z=p[:, 2])
        code[idx] = np.where(trunk, 3, np.where(mud, 2, 1))
        labels = np.array([UNLABELLED, class_ids["terrain"], class_ids["mud"], class_ids["trees"]],
                          dtype=np.int32)[code]

        light = np.clip(np.einsum("ij,j->i", hit["primitive_normals"][idx], _SUN32), 0.0, 1.0) - _SUN32[2]
        shade = np.ones(h * w, dtype=np.float32)
        shade[idx] = np.clip(1.0 + self.shading * light, 0.6, 1.25)
        texture = np.zeros(h * w, dtype=np.float32)
        texture[idx] = self._texture_at(p[:, 0], p[:, 1]) * self.texture_strength
        rgb = _BASE_RGB[code] * shade[:, None] + texture[:, None] * _TEXTURE_TINT
        if self.rgb_noise > 0:
            rgb += self._noise.take(rng, rgb.size).reshape(rgb.shape) * self.rgb_noise
        rgb = np.clip(rgb + 0.5, 0, 255).astype(np.uint8)

        depth = np.zeros(h * w, dtype=np.float32)
        depth[idx] = t[idx]
        if self.depth_noise_m > 0:
            depth[idx] += self._noise.take(rng, idx.size) * (self.depth_noise_m * t[idx] ** 2)
        valid = (depth >= self.depth_range_m[0]) & (depth <= self.depth_range_m[1])
        depth[~valid] = 0.0
        points = self.directions * depth[:, None]
        points[~valid] = np.nan
        return CameraImage(rgb=rgb.reshape(h, w, 3), depth=depth.reshape(h, w), labels=labels.reshape(h, w),
                           points=points.reshape(h, w, 3))
