"""Angular grids and the GP predictions on them (surfaces S_mu_g, S_sigma_g, the N-SGP and D-SGP grids)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import AngleGrid, VisualGrid
from .config.geometry import step_count


def _steps(start: float, stop: float, step: float) -> np.ndarray:
    return start + step * np.arange(step_count(start, stop, step))


def grid_axes(grid: AngleGrid | VisualGrid) -> tuple[np.ndarray, np.ndarray]:
    """Azimuths (columns) and elevations (rows, lowest first) of a grid, in rad."""
    if isinstance(grid, VisualGrid):
        half, step = grid.azimuth_half_width_rad, grid.azimuth_step_rad
        # exclusive: numpy's arange(-w, w, step), as the node builds its grid (47 columns for 0.47 / 0.02)
        azimuth = _steps(-half, half, step) if grid.azimuth_end == "inclusive" else np.arange(-half, half, step)
    else:
        count = max(int(math.ceil((grid.azimuth_end_rad + math.pi) / grid.azimuth_step_rad - 1e-9)), 1)
        azimuth = -math.pi + grid.azimuth_step_rad * np.arange(count)
    elevation = _steps(grid.elevation_min_rad, grid.elevation_max_rad, grid.elevation_step_rad)
    return azimuth, elevation


def grid_points(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """(rows * cols, 2) query points [a, b], row-major: row = elevation index, column = azimuth index."""
    aa, bb = np.meshgrid(azimuth, elevation)
    return np.stack([aa.ravel(), bb.ravel()], axis=1)


@dataclass(frozen=True)
class GridPrediction:
    """A GP's posterior on an angular grid: `mean` and `var` are (rows, cols), rows = elevations."""

    azimuth: np.ndarray     # (cols,) rad
    elevation: np.ndarray   # (rows,) rad, lowest first
    mean: np.ndarray        # (rows, cols) in the GP's output units
    var: np.ndarray | None  # (rows, cols) squared output units, or None where only the mean was needed

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.mean.shape

    def points(self) -> np.ndarray:
        """(rows * cols, 2) grid points [a, b] in the same order as mean.ravel()."""
        return grid_points(self.azimuth, self.elevation)

    def mean_at(self, azimuth: float, elevation: float) -> float:
        """The mean bilinearly interpolated at (a, b) rad; azimuth wraps on full-circle grids, b is clamped."""
        a, b = self.azimuth, self.elevation
        step = a[1] - a[0] if a.size > 1 else 1.0
        full_circle = a.size > 1 and abs(a.size * step - 2 * math.pi) < 1e-6
        x = ((azimuth - a[0]) % (2 * math.pi) if full_circle else np.clip(azimuth - a[0], 0, a[-1] - a[0])) / step
        i0 = int(np.floor(x))
        fx = x - i0
        i1 = (i0 + 1) % a.size if full_circle else min(i0 + 1, a.size - 1)
        i0 = i0 % a.size if full_circle else min(i0, a.size - 1)
        y = np.interp(elevation, b, np.arange(b.size, dtype=float)) if b.size > 1 else 0.0
        j0 = int(np.floor(y))
        fy = y - j0
        j1 = min(j0 + 1, b.size - 1)
        m = self.mean
        top = (1 - fx) * m[j1, i0] + fx * m[j1, i1]
        bottom = (1 - fx) * m[j0, i0] + fx * m[j0, i1]
        return float((1 - fy) * bottom + fy * top)


def split_predictions(grids: list[tuple[np.ndarray, np.ndarray]], mean: np.ndarray,
                      var: np.ndarray | None) -> list[GridPrediction]:
    """Cut one stacked prediction (from grid_points of each grid, concatenated) back into GridPredictions."""
    out, start = [], 0
    for azimuth, elevation in grids:
        size = azimuth.size * elevation.size
        shape = (elevation.size, azimuth.size)
        out.append(GridPrediction(azimuth, elevation, mean[start:start + size].reshape(shape),
                                  None if var is None else var[start:start + size].reshape(shape)))
        start += size
    return out
