"""The metric ground memory: labelled ground and heights in x-y cells of the odometry (world) frame.

One frame's camera pixels (each with its 3-D point and its navigability 0/255) and LiDAR returns are binned
into square cells of `cell_m` round the robot (`observe`); the memory adds them to what earlier frames left,
decayed by 0.5 ** (dt / half_life), in a fixed window of `window_m` centred near the robot (`remember`), so mud
that falls below the camera's near limit or leaves its field stays known while the memory's size is bounded.

Per cell (i, j) (x index, y index; cell (i, j) spans x in [(ox + i) c, (ox + i + 1) c), likewise y):
    nav, non      label evidence: navigable and non-navigable camera points (per frame at most cell_cap)
    w, z, zz      height evidence: point weight, weighted sums of z and z^2 (camera and LiDAR points)

`cell_states` turns them into what the planner reads: seen (nav + non >= min_evidence), non-navigable (seen and
non / (nav + non) >= mud_share), obstacle (height std > obstacle_std_m) and steep (the slope of a plane fitted
to the known cell heights within slope_window_cells exceeds slope_max_deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage

from ..config import MemoryParams
from ..frame import Frame
from ..transforms import apply

_FIELDS = ("nav", "non", "w", "z", "zz")


@dataclass(frozen=True)
class CellGrid:
    """Per-cell sums over a square window of `size` cells of `cell_m` whose cell (0, 0) is world cell `origin`."""

    cell_m: float
    origin: tuple[int, int]          # world cell index (floor(x / cell_m), floor(y / cell_m)) of cell (0, 0)
    size: int
    nav: np.ndarray                  # (size, size) float32 navigable label points
    non: np.ndarray                  # (size, size) float32 non-navigable label points
    w: np.ndarray                    # (size, size) float32 height points
    z: np.ndarray                    # (size, size) float32 sum of z (m)
    zz: np.ndarray                   # (size, size) float32 sum of z^2 (m^2)

    @classmethod
    def empty(cls, cell_m: float, origin: tuple[int, int], size: int) -> CellGrid:
        """A window with no evidence."""
        zeros = [np.zeros((size, size), np.float32) for _ in _FIELDS]
        return cls(cell_m, origin, size, *zeros)

    def centre_xy(self) -> np.ndarray:
        """(2,) world x, y (m) of the window's centre."""
        return (np.asarray(self.origin, float) + self.size / 2) * self.cell_m

    def cell_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Window indices (i, j) of world points (m) and whether each lies inside the window."""
        i = np.floor(np.asarray(x) / self.cell_m).astype(np.int64) - self.origin[0]
        j = np.floor(np.asarray(y) / self.cell_m).astype(np.int64) - self.origin[1]
        inside = (i >= 0) & (i < self.size) & (j >= 0) & (j < self.size)
        return i, j, inside

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(size,) world x and y (m) of the cell centres along each axis."""
        k = np.arange(self.size) + 0.5
        return (self.origin[0] + k) * self.cell_m, (self.origin[1] + k) * self.cell_m


@dataclass(frozen=True)
class GroundMemory:
    """The memory the planner state carries from frame to frame: the decayed cell sums and when they were made."""

    cells: CellGrid
    stamp: float                     # s, frame time of the last frame added
    frames: int                      # frames added since the memory was (re)started
    source: str = ""                 # the frames' source (a frame from another source restarts the memory)
    index: int = -1                  # the last frame's index in its source
    token: str = field(default="")   # identity for the stage cache (set by the state)


def window_origin(x: float, y: float, cell_m: float, size: int) -> tuple[int, int]:
    """World cell index of cell (0, 0) of a window of `size` cells centred on (x, y) m."""
    return (int(math.floor(x / cell_m)) - size // 2, int(math.floor(y / cell_m)) - size // 2)


def window_size(params: MemoryParams) -> int:
    """Cells per side of the memory window."""
    return max(4, int(round(params.window_m / params.cell_m)))


def observe(frame: Frame, nav_image: np.ndarray | None, params: MemoryParams) -> CellGrid:
    """One frame's evidence in a window centred on the robot: camera labels (when `nav_image`, the (H, W) 0/255
    navigability image, is given) and heights of camera and LiDAR points, all in world x-y cells."""
    size = window_size(params)
    cell = params.cell_m
    robot = frame.pose[:2, 3]
    grid = CellGrid.empty(cell, window_origin(robot[0], robot[1], cell, size), size)
    xyz: list[np.ndarray] = []                      # points (m, world) that give heights
    if params.lidar_range_m > 0:
        pts = frame.lidar_points[np.isfinite(frame.lidar_points).all(axis=1)].astype(np.float64)
        pts = pts[np.einsum("ij,ij->i", pts, pts) < params.lidar_range_m ** 2]
        xyz.append(apply(frame.T_world_lidar, pts))
    cloud = frame.camera_cloud() if frame.has_camera else None
    if cloud is not None:
        cam = cloud[:, ::params.column_stride]                                      # (H, Wc, 3) optical frame
        with np.errstate(invalid="ignore"):
            ok = np.einsum("ijk,ijk->ij", cam, cam) < params.camera_range_m ** 2   # False for NaN (no return)
        world = apply(frame.pose @ frame.T_base_camera, np.where(ok[..., None], cam, 0).astype(np.float64))
        labels = None if nav_image is None else nav_image[:, ::params.column_stride] > 0
        between, between_labels = _between_rows(world, ok, labels, params)
        xyz += [world[ok], between]
        if labels is not None:
            _add_labels(grid, np.concatenate([world[ok], between]),
                        np.concatenate([labels[ok], between_labels]), params.cell_cap)
    if xyz:
        _add_heights(grid, np.concatenate(xyz), params.cell_cap)
    return grid


_BETWEEN = (np.arange(8) + 0.5) / 8      # where the ground between two image rows is sampled (fractions)


def _between_rows(world: np.ndarray, ok: np.ndarray, labels: np.ndarray | None, params: MemoryParams
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Points on the ground between two neighbouring image rows of one column (far ground is a row every
    0.3-1 m along the range): 8 samples on the segment between them where both carry the same label, lie
    more than a cell and at most row_gap_m apart (horizontally) and rise at most 0.5 m per metre between."""
    a, b = world[:-1], world[1:]                                     # (H-1, Wc, 3)
    flat = np.hypot(b[..., 0] - a[..., 0], b[..., 1] - a[..., 1])
    pair = ok[:-1] & ok[1:] & (flat > params.cell_m) & (flat <= params.row_gap_m) & \
        (np.abs(b[..., 2] - a[..., 2]) <= 0.5 * flat)
    if labels is not None:
        pair &= labels[:-1] == labels[1:]
    a, b = a[pair], b[pair]                                          # (n, 3)
    points = (a[:, None, :] + _BETWEEN[None, :, None] * (b - a)[:, None, :]).reshape(-1, 3)
    same = np.repeat(labels[:-1][pair], _BETWEEN.size) if labels is not None else np.zeros(0, bool)
    return points, same


def _flat_cells(grid: CellGrid, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i, j, inside = grid.cell_of(xyz[:, 0], xyz[:, 1])
    return (i * grid.size + j)[inside], inside


def _add_labels(grid: CellGrid, xyz: np.ndarray, navigable: np.ndarray, cap: float) -> None:
    flat, inside = _flat_cells(grid, xyz)
    n = grid.size * grid.size
    nav = np.bincount(flat, weights=navigable[inside].astype(np.float64), minlength=n)
    total = np.bincount(flat, minlength=n).astype(np.float64)
    scale = np.minimum(1.0, cap / np.maximum(total, 1.0))           # at most `cap` points a frame per cell
    grid.nav[...] = (nav * scale).reshape(grid.size, grid.size)
    grid.non[...] = ((total - nav) * scale).reshape(grid.size, grid.size)


def _add_heights(grid: CellGrid, xyz: np.ndarray, cap: float) -> None:
    flat, inside = _flat_cells(grid, xyz)
    n = grid.size * grid.size
    z = xyz[inside, 2]
    total = np.bincount(flat, minlength=n).astype(np.float64)
    zsum = np.bincount(flat, weights=z, minlength=n)
    zzsum = np.bincount(flat, weights=z * z, minlength=n)
    scale = np.minimum(1.0, cap / np.maximum(total, 1.0))          # the mean and spread of the frame's points
    grid.w[...] = (total * scale).reshape(grid.size, grid.size)
    grid.z[...] = (zsum * scale).reshape(grid.size, grid.size)
    grid.zz[...] = (zzsum * scale).reshape(grid.size, grid.size)


def shifted(grid: CellGrid, origin: tuple[int, int], size: int) -> CellGrid:
    """The same evidence in a window of `size` cells whose cell (0, 0) is world cell `origin`; cells outside
    the new window are forgotten, new cells are empty."""
    if origin == grid.origin and size == grid.size:
        return grid
    out = CellGrid.empty(grid.cell_m, origin, size)
    di, dj = grid.origin[0] - origin[0], grid.origin[1] - origin[1]     # old (0, 0) in new indices
    src_i, dst_i = _overlap(di, grid.size, size)
    src_j, dst_j = _overlap(dj, grid.size, size)
    if src_i is not None and src_j is not None:
        for name in _FIELDS:
            getattr(out, name)[dst_i, dst_j] = getattr(grid, name)[src_i, src_j]
    return out


def _overlap(offset: int, old: int, new: int) -> tuple[slice | None, slice | None]:
    lo, hi = max(0, offset), min(new, offset + old)
    if hi <= lo:
        return None, None
    return slice(lo - offset, hi - offset), slice(lo, hi)


def remember(memory: GroundMemory | None, obs: CellGrid, frame: Frame, params: MemoryParams) -> GroundMemory:
    """The memory after adding one frame's evidence: old sums decayed by 0.5 ** (dt / half_life), the window
    re-centred on the robot once it has moved a quarter window from the centre."""
    size = window_size(params)
    robot = frame.pose[:2, 3]
    fresh = memory is None or memory.cells.cell_m != params.cell_m or frame.stamp < memory.stamp
    if fresh:
        cells = CellGrid.empty(params.cell_m, obs.origin, size)
        frames = 0
    else:
        cells = memory.cells
        if np.max(np.abs(robot - cells.centre_xy())) > params.window_m / 4 or cells.size != size:
            cells = shifted(cells, window_origin(robot[0], robot[1], params.cell_m, size), size)
        decay = np.float32(0.5 ** ((frame.stamp - memory.stamp) / params.half_life_s))
        cells = replace(cells, **{name: getattr(cells, name) * decay for name in _FIELDS})
        frames = memory.frames
    added = shifted(obs, cells.origin, cells.size)
    cells = replace(cells, **{name: getattr(cells, name) + getattr(added, name) for name in _FIELDS})
    return GroundMemory(cells, frame.stamp, frames + 1, frame.source, frame.index)


@dataclass(frozen=True)
class CellStates:
    """What the planner reads of a memory window (all (size, size) bool, or float where said)."""

    grid: CellGrid
    seen: np.ndarray                 # the camera labelled it (label evidence >= min_evidence)
    non_navigable: np.ndarray        # seen, with a non-navigable share >= mud_share
    obstacle: np.ndarray             # heights spread > obstacle_std_m
    steep: np.ndarray                # fitted slope > slope_max_deg
    height_known: np.ndarray
    slope_deg: np.ndarray            # float, NaN where unknown
    nav_share: np.ndarray            # float in [0, 1], NaN where unseen

    @property
    def blocked_geometry(self) -> np.ndarray:
        """Obstacle or steep."""
        return self.obstacle | self.steep


def cell_states(cells: CellGrid, params: MemoryParams) -> CellStates:
    """Seen, non-navigable, obstacle and steep cells of a memory window (see the module's docstring)."""
    total = cells.nav + cells.non
    seen = total >= params.min_evidence
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, cells.nav / np.maximum(total, 1e-9), np.nan)
        known = cells.w >= params.min_height_points
        mean = np.where(known, cells.z / np.maximum(cells.w, 1e-9), 0.0)
        var = np.where(known, cells.zz / np.maximum(cells.w, 1e-9) - mean * mean, 0.0)
    obstacle = known & (np.sqrt(np.maximum(var, 0.0)) > params.obstacle_std_m)
    slope = _plane_slope_deg(mean, known, params.slope_window_cells, cells.cell_m)
    steep = np.isfinite(slope) & (slope > params.slope_max_deg)
    non_nav = seen & (1.0 - np.nan_to_num(share, nan=1.0) >= params.mud_share)
    return CellStates(cells, seen, non_nav, obstacle, steep, known, slope, np.where(seen, share, np.nan))


def _plane_slope_deg(height: np.ndarray, known: np.ndarray, k: int, cell_m: float) -> np.ndarray:
    """Slope (deg) of the least-squares plane z = a + gx dx + gy dy through the known cell heights within k
    cells of each cell (NaN where fewer than 4 are known or they are collinear); dx, dy in m."""
    size = 2 * k + 1
    offs = (np.arange(size) - k) * cell_m
    ones = np.ones(size)
    w = known.astype(np.float64)
    zw = height * w

    def box(a: np.ndarray, along_x: np.ndarray, along_y: np.ndarray) -> np.ndarray:
        """sum over the (2k + 1)^2 patch of a * along_x[dx] * along_y[dy] (separable; axis 0 is x, 1 is y)."""
        out = ndimage.correlate1d(a, along_x, axis=0, mode="constant", cval=0.0)
        return ndimage.correlate1d(out, along_y, axis=1, mode="constant", cval=0.0)

    s = box(w, ones, ones)
    sx, sy = box(w, offs, ones), box(w, ones, offs)
    sxx, syy, sxy = box(w, offs * offs, ones), box(w, ones, offs * offs), box(w, offs, offs)
    sz, sxz, syz = box(zw, ones, ones), box(zw, offs, ones), box(zw, ones, offs)
    # Centre the moments: the plane's gradient solves [[cxx, cxy], [cxy, cyy]] g = [cxz, cyz].
    with np.errstate(invalid="ignore", divide="ignore"):
        mx, my, mz = sx / s, sy / s, sz / s
        cxx, cyy, cxy = sxx / s - mx * mx, syy / s - my * my, sxy / s - mx * my
        cxz, cyz = sxz / s - mx * mz, syz / s - my * mz
        det = cxx * cyy - cxy * cxy
        gx = (cyy * cxz - cxy * cyz) / det
        gy = (cxx * cyz - cxy * cxz) / det
        slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    ok = (s >= 4) & (det > 1e-6 * cell_m ** 4) & known
    return np.where(ok, slope, np.nan)
