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


def _rotate_into(out: np.ndarray, columns: tuple[np.ndarray, np.ndarray, np.ndarray], rotation: np.ndarray) -> None:
    """Write rotation @ d for each direction d given by its three (N,) component columns into out (N, 3).

    Column by column, with the same products and sums in the same order as a row-by-row 3 x 3 product: an
    (N, 3) einsum or broadcast runs inner loops of length 3 and is several times slower. No BLAS: OpenBLAS's
    threads would spin on after the product and take the cores open3d's ray-casting threads need.
    """
    dx, dy, dz = columns
    for k in range(3):
        np.add(dx * rotation[k, 0], dy * rotation[k, 1], out=out[:, k])
        out[:, k] += dz * rotation[k, 2]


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

    def skip(self, rng: np.random.Generator, n: int) -> None:
        """Advance `rng` exactly as take(rng, n) would, without the values (a product nobody reads)."""
        if n > self._values.size:
            rng.standard_normal(n, dtype=np.float32)
        else:
            rng.integers(0, self._values.size - n + 1)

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
        self._columns = tuple(np.ascontiguousarray(self.directions[:, k]) for k in range(3))  # 3 x [16 C]
        self.noise_m = params.lidar_range_noise_m
        self.max_range_m = params.lidar_max_range_m
        self.threads = params.raycast_threads
        self._noise = NoisePool(seed=3)
        self._subsets: dict[int, tuple[np.ndarray, tuple[np.ndarray, ...]]] = {}

    def scan(self, scene: WorldScene, T_world_lidar: np.ndarray, rng: np.random.Generator, *,
             stride: int = 1) -> np.ndarray:
        """(16 C, 3) float32 points in the LiDAR frame (m), ring-major; NaN rows where nothing returns.

        `stride` > 1 casts only every stride-th column (from the first; the others are NaN rows), for a reader
        that keeps only those (the occupancy surface's azimuth stride); the noise drawn and the cast columns'
        points are the same as in the full scan."""
        rays_dir, columns = self._subset(stride)
        rotation, origin = T_world_lidar[:3, :3].astype(np.float32), T_world_lidar[:3, 3].astype(np.float32)
        rays = np.empty((len(columns[0]), 6), dtype=np.float32)
        for k in range(3):
            rays[:, k] = origin[k]
        _rotate_into(rays[:, 3:], columns, rotation)
        t_hit = scene.cast(rays, self.threads)["t_hit"]
        if self.noise_m > 0:
            noise = self._noise.take(rng, len(self.directions))
            t_hit = t_hit + (noise if rays_dir is None else noise[rays_dir]) * np.float32(self.noise_m)
        t_hit[~(t_hit <= self.max_range_m) | (t_hit <= 0)] = np.nan
        points = np.empty((len(t_hit), 3), dtype=np.float32)
        for k, column in enumerate(columns):
            np.multiply(column, t_hit, out=points[:, k])
        if rays_dir is None:
            return points
        full = np.full_like(self.directions, np.nan)
        full[rays_dir] = points
        return full

    def _subset(self, stride: int) -> tuple[np.ndarray | None, tuple[np.ndarray, ...]]:
        """(row indices of the cast rays or None for all, their direction columns) for a column stride."""
        if stride <= 1:
            return None, self._columns
        cached = self._subsets.get(stride)
        if cached is None:
            rows = np.flatnonzero(np.tile(np.arange(self.shape[1]) % stride == 0, self.shape[0]))
            cached = self._subsets[stride] = (rows, tuple(np.ascontiguousarray(c[rows]) for c in self._columns))
        return cached


@dataclass(frozen=True)
class CameraImage:
    """One RGB-D render: images aligned pixel for pixel, and the organized cloud in the optical frame."""

    rgb: np.ndarray | None     # (H, W, 3) uint8; None when not asked for
    depth: np.ndarray          # (H, W) float32 m, 0 = no return
    labels: np.ndarray         # (H, W) int32 class ids, UNLABELLED for sky
    points: np.ndarray         # (H, W, 3) float32 m, optical frame, NaN = no return


def _spread(values: np.ndarray, size: tuple[int, int], step: int, fill: float) -> np.ndarray:
    """The (H, W, ...) image whose every step-th row and column (from the first) holds `values` (h w, ...) in
    row-major order and the other pixels `fill`; `values` itself, reshaped, when step is 1."""
    h, w = size
    part = values.reshape(len(range(0, h, step)), len(range(0, w, step)), *values.shape[1:])
    if step == 1:
        return part
    image = np.full((h, w, *values.shape[1:]), fill, dtype=values.dtype)
    image[::step, ::step] = part
    return image


def _texture(seed: int, size: int, smooth: int) -> np.ndarray:
    """A tileable (size, size) noise field of unit standard deviation (box-smoothed white noise)."""
    noise = np.random.default_rng(seed).normal(size=(size, size))
    spectrum = np.fft.fft2(noise)
    k = np.fft.fftfreq(size)
    kernel = np.sinc(k[:, None] * smooth) * np.sinc(k[None, :] * smooth)     # box filter, wraps around
    field = np.real(np.fft.ifft2(spectrum * kernel))
    return (field / field.std()).astype(np.float32)


class Camera:
    """A pinhole RGB-D camera; depth along the optical axis, colours from the class of the surface hit.

    A render works on flat (h w,) arrays over every cast pixel, a miss standing at the camera (t = 0) until the
    class code masks it out: cheaper than gathering the hits' rows and scattering the results back.
    """

    def __init__(self, params: SimParams) -> None:
        w, h = params.camera_width_px, params.camera_height_px
        fx = (w / 2) / np.tan(np.radians(params.camera_hfov_deg) / 2)
        fy = (h / 2) / np.tan(np.radians(params.camera_vfov_deg) / 2)
        cx, cy = (w - 1) / 2, (h - 1) / 2
        self.size = (h, w)
        self.intrinsics = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        self._u = ((np.arange(w, dtype=np.float64) - cx) / fx).astype(np.float32)     # [W] x / z of a column
        self._v = ((np.arange(h, dtype=np.float64) - cy) / fy).astype(np.float32)     # [H] y / z of a row
        self.depth_range_m = (params.camera_depth_min_m, params.camera_depth_max_m)
        self.depth_noise_m = params.camera_depth_noise_m
        self.rgb_noise = params.camera_rgb_noise
        self.texture_strength = params.camera_texture
        self.shading = params.camera_shading
        self.threads = params.raycast_threads
        self._fine = (0.6 * _texture(11, 512, 3)).ravel()        # texel 4 cm: blades and clods, weighted
        self._coarse = (0.8 * _texture(23, 256, 6)).ravel()      # texel 40 cm: patches, weighted
        self._noise = NoisePool()

    def _texture_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Texture value (unit-free, before camera_texture) at world (x, y) (m), float32."""
        fine = (y * 25.0).astype(np.int32) & 511                 # 4 cm texels, wrapping every 20.48 m
        fine <<= 9
        fine |= (x * 25.0).astype(np.int32) & 511
        coarse = (y * 2.5).astype(np.int32) & 255                # 40 cm texels
        coarse <<= 8
        coarse |= (x * 2.5).astype(np.int32) & 255
        return np.take(self._fine, fine) + np.take(self._coarse, coarse)

    @staticmethod
    def _rays(rotation: np.ndarray, origin: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(h, w, 6) float32 rays: d = u R[:, 0] + v R[:, 1] + R[:, 2] for the pixels (u[j], v[i], 1)."""
        rays = np.empty((v.size, u.size, 6), dtype=np.float32)
        for k in range(3):                                   # component by component: long inner loops
            rays[..., k] = origin[k]
            np.add(u * rotation[k, 0], (v * rotation[k, 1])[:, None], out=rays[..., 3 + k])
            rays[..., 3 + k] += rotation[k, 2]
        return rays

    def _noise_at(self, rng: np.random.Generator, channels: int, step: int) -> np.ndarray:
        """(h w, channels) float32 standard normal noise of the rendered pixels (every step-th row and column):
        one window of H W channels values is drawn whatever the step and each pixel takes its own entries."""
        h, w = self.size
        window = self._noise.take(rng, h * w * channels).reshape(h, w, channels)
        return window[::step, ::step].reshape(-1, channels)

    def render(self, scene: WorldScene, world: World, T_world_camera: np.ndarray, class_ids: dict[str, int],
               rng: np.random.Generator, *, rgb: bool = True, step: int = 1) -> CameraImage:
        """Render one RGB-D frame from the optical frame pose T_world_camera (4 x 4); `rgb=False` leaves the
        colours out (labels, depth and cloud only). `step` > 1 casts only every step-th row and column (from the
        first) for a reader that keeps only those: the other pixels are empty (no return, UNLABELLED, black) and
        the cast ones are the full render's, noise included (pixel-indexed draws, the same whatever rgb and step)."""
        h, w = self.size
        u, v = self._u[::step], self._v[::step]
        rotation, origin = T_world_camera[:3, :3].astype(np.float32), T_world_camera[:3, 3].astype(np.float32)
        rays = self._rays(rotation, origin, u, v).reshape(-1, 6)
        hit = scene.cast(rays, self.threads)
        t = hit["t_hit"]                                       # = depth, since the directions have z = 1
        found = np.isfinite(t)
        t0 = np.where(found, t, np.float32(0.0))               # [h w] m; misses at the camera
        x, y, z = (origin[k] + rays[:, 3 + k] * t0 for k in range(3))   # [h w] world points of the hits
        code = self._codes(scene, world, hit, found, x, y, z)
        labels = np.take(np.array([UNLABELLED, class_ids["terrain"], class_ids["mud"], class_ids["trees"]],
                                  dtype=np.int32), code)
        colours = None
        if rgb:
            noise = self._noise_at(rng, 3, step) if self.rgb_noise > 0 else None
            colours = _spread(self._colours(code, hit["primitive_normals"], found, x, y, noise), self.size, step, 0)
        elif self.rgb_noise > 0:
            self._noise.skip(rng, 3 * h * w)
        depth, points = self._depth(t0, rng, u, v, step)
        return CameraImage(rgb=colours, depth=_spread(depth.ravel(), self.size, step, 0.0),
                           labels=_spread(labels, self.size, step, UNLABELLED),
                           points=_spread(points.reshape(-1, 3), self.size, step, np.nan))

    @staticmethod
    def _codes(scene: WorldScene, world: World, hit: dict[str, np.ndarray], found: np.ndarray, x: np.ndarray,
               y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """[n] intp class code of each cast pixel: 0 sky, 1 ground, 2 mud, 3 trunk."""
        trunk = np.zeros_like(found) if scene.trunk_id is None else hit["geometry_ids"] == scene.trunk_id
        mud = world.in_mud(x, y, z=z)
        mud &= found
        mud &= ~trunk
        code = found.astype(np.intp)
        code += mud
        code += 2 * trunk
        return code

    def _colours(self, code: np.ndarray, normals: np.ndarray, found: np.ndarray, x: np.ndarray, y: np.ndarray,
                 noise: np.ndarray | None) -> np.ndarray:
        """[n, 3] uint8 RGB: class colour x sun shading + texture + noise (n, 3), computed channel by channel."""
        n = code.size
        light = normals[:, 0] * _SUN32[0]
        light += normals[:, 1] * _SUN32[1]
        light += normals[:, 2] * _SUN32[2]
        light = np.clip(light, 0.0, 1.0) - _SUN32[2]
        shade = np.where(found, np.clip(1.0 + self.shading * light, 0.6, 1.25), np.float32(1.0))
        texture = self._texture_at(x, y) * self.texture_strength
        texture *= found
        rgb = np.empty((n, 3), dtype=np.uint8)
        for c in range(3):
            channel = np.take(_BASE_RGB[:, c], code)
            channel *= shade
            channel += texture * _TEXTURE_TINT[c]
            if noise is not None:
                channel += noise[:, c] * self.rgb_noise
            channel += 0.5
            np.clip(channel, 0, 255, out=channel)
            rgb[:, c] = channel
        return rgb

    def _depth(self, t0: np.ndarray, rng: np.random.Generator, u: np.ndarray, v: np.ndarray,
               step: int) -> tuple[np.ndarray, np.ndarray]:
        """(h, w) float32 depth (m, 0 = no return) of the pixels (u[j], v[i]) from their hit distances t0 [h w]
        (0 = miss) with range noise, and their (h, w, 3) organized cloud (NaN)."""
        depth = t0
        if self.depth_noise_m > 0:
            noise = self._noise_at(rng, 1, step)[:, 0]
            depth = depth + noise * (self.depth_noise_m * depth ** 2)      # a miss stays at 0
        depth = depth.reshape(v.size, u.size)
        valid = (depth >= self.depth_range_m[0]) & (depth <= self.depth_range_m[1])
        ranged = np.where(valid, depth, np.float32(np.nan))   # [h, w] m, NaN = no return
        points = np.empty((*depth.shape, 3), dtype=np.float32)
        np.multiply(u, ranged, out=points[..., 0])
        np.multiply(v[:, None], ranged, out=points[..., 1])
        points[..., 2] = ranged
        return np.where(valid, depth, np.float32(0.0)), points
