"""Gazebo heightmap terrain: an image's pixels as a grid of heights, interpolated bilinearly.

Gazebo Classic (HeightmapShape, an n x n image, n = 2^k + 1) places pixel (row i, column j) at

    x = pos_x - size_x / 2 + j size_x / (n - 1)
    y = pos_y + size_y / 2 - i size_y / (n - 1)          (the image's top row is the +y edge)
    z = pos_z + size_z * p_ij / p_max

where:
    p_ij the pixel's value (first channel; 8- or 16-bit), p_max the image's largest value (Gazebo scales the
    brightest pixel to size_z; for an image that reaches 255, or 65535, that is p / 255 or p / 65535).

Between grid points the height is linear on two triangles a cell (the diagonal from its lower-left corner),
as a physics engine's heightfield is. A `<plane>` ground is the flat grid of its size.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np

from ...errors import ConfigError

MAX_SIDE = 2049
MAX_PIXELS = MAX_SIDE * MAX_SIDE     # 4.2 Mpx: its grid mesh is 8.4 M triangles, as much as ray casting should hold
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class HeightGrid:
    """Heights (rows along +y from y0, columns along +x from x0) on a regular grid (m)."""

    z: np.ndarray                  # [rows, cols] float64 m, row 0 at y0 (the -y edge)
    x0: float
    y0: float
    step: tuple[float, float]      # (dx, dy) m between grid columns and rows
    source: dict                   # what built it, for the world's description

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid, m."""
        rows, cols = self.z.shape
        return (float(self.x0), float(self.x0 + (cols - 1) * self.step[0]), float(self.y0),
                float(self.y0 + (rows - 1) * self.step[1]))

    def _cell(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        rows, cols = self.z.shape
        fx = np.clip((np.asarray(x, dtype=float) - self.x0) / self.step[0], 0.0, cols - 1.0)
        fy = np.clip((np.asarray(y, dtype=float) - self.y0) / self.step[1], 0.0, rows - 1.0)
        j = np.minimum(np.floor(fx).astype(np.intp), cols - 2)
        i = np.minimum(np.floor(fy).astype(np.intp), rows - 2)
        u, v = fx - j, fy - i
        z = self.z
        return u, v, z[i, j], z[i, j + 1], z[i + 1, j], z[i + 1, j + 1]

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Height (m) at world points (m) on the grid's triangles; the edge's height beyond the grid."""
        u, v, a, b, c, d = self._cell(x, y)
        lower = u >= v                       # triangle (a, b, d) of the cell, else (a, d, c), as `mesh` cuts it
        return a + np.where(lower, u * (b - a) + v * (d - b), u * (d - c) + v * (c - a))

    def gradient(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(dh/dx, dh/dy) (m/m) of the grid triangle holding each point."""
        u, v, a, b, c, d = self._cell(x, y)
        lower = u >= v
        return (np.where(lower, b - a, d - c) / self.step[0], np.where(lower, d - b, c - a) / self.step[1])

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows cols, 3) vertices (m) and triangles (two a cell, counter-clockwise) of the grid."""
        rows, cols = self.z.shape
        gx, gy = np.meshgrid(self.x0 + np.arange(cols) * self.step[0], self.y0 + np.arange(rows) * self.step[1])
        index = np.arange(rows * cols).reshape(rows, cols)
        a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
        c, d = index[1:, :-1].ravel(), index[1:, 1:].ravel()
        triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
        return np.stack([gx, gy, self.z], axis=-1).reshape(-1, 3), triangles


def image_size(path: Path, where: str) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's or JPEG's header, nothing decoded; ConfigError for another file."""
    try:
        with path.open("rb") as f:
            head = f.read(24)
            if head[:8] == PNG_SIGNATURE and head[12:16] == b"IHDR":
                return struct.unpack(">II", head[16:24])
            if head[:2] == b"\xff\xd8":
                return _jpeg_size(f, where, path)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read heightmap image {path} ({exc.strerror})") from None
    raise ConfigError(f"{where}: cannot read heightmap image {path} (not a PNG or JPEG file)")


def _jpeg_size(f: BinaryIO, where: str, path: Path) -> tuple[int, int]:
    """(width, height) of the JPEG open at byte 2: its first start-of-frame segment's."""
    f.seek(2)
    while True:
        marker = f.read(4)
        if len(marker) < 4 or marker[0] != 0xFF:
            raise ConfigError(f"{where}: cannot read heightmap image {path} (a JPEG without a frame header)")
        kind, length = marker[1], struct.unpack(">H", marker[2:4])[0]
        if 0xC0 <= kind <= 0xCF and kind not in (0xC4, 0xC8, 0xCC):           # SOFn: precision, height, width
            height, width = struct.unpack(">xHH", f.read(5))
            return width, height
        f.seek(length - 2, 1)


def read_pixels(path: Path, where: str) -> tuple[np.ndarray, int]:
    """The first channel of an 8- or 16-bit image as [rows, cols] pixel values (its own integer type), and its bit
    depth. Its size is checked from the header first: an image over MAX_PIXELS is refused before decoding."""
    width, height = image_size(path, where)
    if width * height > MAX_PIXELS:
        raise ConfigError(f"{where}: heightmap {path} is {width} x {height} px, over the limit of {MAX_PIXELS:,} px "
                          f"({MAX_SIDE} x {MAX_SIDE}, Gazebo's largest usual 2^k + 1 size)")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ConfigError(f"{where}: cannot read heightmap image {path}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ConfigError(f"{where}: heightmap {path} is {image.dtype}, not an 8- or 16-bit image")
    if image.ndim == 3:
        image = image[..., 2 if image.shape[2] >= 3 else 0]    # OpenCV orders colour as BGR: the red channel
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise ConfigError(f"{where}: heightmap {path} is {image.shape[1]} x {image.shape[0]} px, too small")
    return image, 8 * image.dtype.itemsize


def heightmap_grid(path: Path, size: tuple[float, ...], pos: tuple[float, ...], origin: np.ndarray,
                   where: str) -> HeightGrid:
    """The heightmap's grid in the world: `origin` (4 x 4) is the geometry's pose (translation only used)."""
    pixels, bits = read_pixels(path, where)
    if abs(origin[2, 0]) + abs(origin[2, 1]) + abs(origin[0, 1]) > 1e-9:
        raise ConfigError(f"{where}: a rotated heightmap is not supported (Gazebo ignores its rotation too)")
    rows, cols = pixels.shape
    peak = int(pixels.max())
    # z = pos_z + size_z p / p_max, row 0 at the -y edge: one float64 array, made from the flipped integer pixels
    # and scaled in place (the same float operations, in the same order, as on a float64 copy of the image).
    z = pixels[::-1].astype(np.float64)
    if peak > 0:
        z *= size[2]
        z /= peak
    else:
        z[:] = 0.0
    z += pos[2] + origin[2, 3]
    step = (size[0] / (cols - 1), size[1] / (rows - 1))
    x0 = pos[0] + origin[0, 3] - size[0] / 2
    y0 = pos[1] + origin[1, 3] - size[1] / 2
    source = {"kind": "heightmap", "file": str(path), "pixels": [cols, rows], "size": list(size), "pos": list(pos),
              "bit_depth": bits, "max_pixel": float(peak)}
    return HeightGrid(z=z, x0=x0, y0=y0, step=step, source=source)


def plane_grid(size: tuple[float, float], origin: np.ndarray) -> HeightGrid:
    """A flat ground plane of `size` (m) centred at the geometry pose's x, y, at its z."""
    x0, y0 = origin[0, 3] - size[0] / 2, origin[1, 3] - size[1] / 2
    return HeightGrid(z=np.full((2, 2), float(origin[2, 3])), x0=x0, y0=y0, step=(size[0], size[1]),
                      source={"kind": "plane", "size": list(size), "z": float(origin[2, 3])})
