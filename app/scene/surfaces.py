"""Where the method's spherical surfaces are drawn: on a sphere, unrolled as an (a, b) plane, or in 3D range.

All positions are in the LiDAR frame (m). The unrolled view puts each surface on a vertical sheet in front of
the robot (azimuth across, left positive as seen from behind the robot; elevation up, exaggerated), one sheet
per surface stacked in height, so S_g, S_mu_g, S_sigma_g and the N-SGP grid read like the paper's figures.
"""

from __future__ import annotations

import numpy as np
import trimesh

from core.grids import GridPrediction
from core.transforms import from_spherical

UNROLLED_DISTANCE_M = 11.0     # the sheets stand this far ahead of the LiDAR
UNROLLED_M_PER_RAD = 3.0       # azimuth scale: the full circle is about 19 m wide
UNROLLED_ELEVATION_GAIN = 2.0  # elevation is drawn this much taller than azimuth
UNROLLED_LEVEL_M = 2.4         # vertical spacing between stacked sheets
LEVELS = {"variance": 0, "mean": 1, "occupancy": 2, "n_sgp": 3}


def on_sphere(azimuth: np.ndarray, elevation: np.ndarray, radius: float) -> np.ndarray:
    """(n, 3) points at (a, b) rad on a sphere of `radius` m."""
    return from_spherical(np.asarray(azimuth), np.asarray(elevation), np.full(np.shape(azimuth), radius))


def unrolled(azimuth: np.ndarray, elevation: np.ndarray, level: str) -> np.ndarray:
    """(n, 3) points of the (a, b) plane for the sheet named `level` (see LEVELS)."""
    a, b = np.asarray(azimuth, np.float64), np.asarray(elevation, np.float64)
    z = 1.0 + UNROLLED_LEVEL_M * LEVELS[level] + UNROLLED_ELEVATION_GAIN * UNROLLED_M_PER_RAD * b
    return np.stack([np.full(a.shape, UNROLLED_DISTANCE_M), UNROLLED_M_PER_RAD * a, z], axis=-1)


def place(azimuth: np.ndarray, elevation: np.ndarray, *, projection: str, radius: float, level: str,
          rng: np.ndarray | None = None) -> np.ndarray:
    """Positions for a surface under `projection`; `rng` (m) is used by 'reconstructed' (else the sphere)."""
    if projection == "unrolled":
        return unrolled(azimuth, elevation, level)
    if projection == "reconstructed" and rng is not None:
        return from_spherical(np.asarray(azimuth), np.asarray(elevation), np.asarray(rng))
    return on_sphere(azimuth, elevation, radius)


def grid_positions(grid: GridPrediction, *, projection: str, radius: float, level: str,
                   rng: np.ndarray | None = None) -> np.ndarray:
    """(rows * cols, 3) positions of a grid's cells in row-major order (as grid.mean.ravel())."""
    points = grid.points()
    return place(points[:, 0], points[:, 1], projection=projection, radius=radius, level=level,
                 rng=None if rng is None else np.asarray(rng).ravel())


def grid_faces(rows: int, cols: int, *, wrap: bool) -> np.ndarray:
    """(F, 3) triangles joining neighbouring cells of a row-major (rows, cols) grid; `wrap` closes azimuth."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols if wrap else cols - 1), indexing="ij")
    a = r * cols + c
    b = r * cols + (c + 1) % cols
    d, e = a + cols, b + cols
    return np.concatenate([np.stack([a, b, e], -1).reshape(-1, 3), np.stack([a, e, d], -1).reshape(-1, 3)])


def grid_mesh(positions: np.ndarray, colors: np.ndarray, shape: tuple[int, int], *, wrap: bool) -> trimesh.Trimesh:
    """A vertex-coloured mesh over a grid's cell positions (m) and colours (n, 3) uint8."""
    rows, cols = shape
    faces = grid_faces(rows, cols, wrap=wrap)
    rgba = np.concatenate([colors, np.full((colors.shape[0], 1), 255, np.uint8)], axis=1)
    return trimesh.Trimesh(vertices=positions, faces=faces, vertex_colors=rgba, process=False)


def full_circle(grid: GridPrediction) -> bool:
    """True when the grid's columns cover the whole azimuth circle (so a mesh should wrap at +-pi)."""
    if grid.azimuth.size < 2:
        return False
    step = float(grid.azimuth[1] - grid.azimuth[0])
    return abs(grid.azimuth.size * step - 2 * np.pi) < 1.5 * step


def threshold_crossings(grid: GridPrediction, v_th: float) -> tuple[np.ndarray, np.ndarray]:
    """The iso-level var = V_th per column: (azimuths, elevations) rad where variance crosses V_th going up.

    In each column, every pair of neighbouring rows whose variance straddles V_th gives one crossing, placed by
    linear interpolation; columns without a crossing give none.
    """
    var = grid.var
    lo, hi = var[:-1], var[1:]                                   # (rows-1, cols)
    cross = (lo - v_th) * (hi - v_th) < 0
    rows, cols = np.nonzero(cross)
    t = (v_th - lo[rows, cols]) / (hi[rows, cols] - lo[rows, cols])
    elevation = grid.elevation[rows] + t * (grid.elevation[rows + 1] - grid.elevation[rows])
    return grid.azimuth[cols], elevation
