"""What lay along a line toward an LNP, as the camera labelled it: the ground the robot would drive over.

A `Line` is a horizontal ray in the world frame from the LiDAR toward a point (the selected or a clicked LNP),
sampled every `step_m`. `camera_along` bins the camera's labelled points (the whole organized cloud, no stride)
that lie within `half_width_m` of the line by their distance along it (a pixel's navigability read from the
navigability image, which may be a downsampled one): each sample takes the most common
navigability (and class) of its bin and the median height of its points. Far out the image rows meet the ground
farther apart than a step, so a gap of at most `fill_m` between seen samples takes its nearer side's labels;
longer gaps, and the line beyond the last point seen, are "no data". The world's truth along the same line
(simulation only) is `core.sim.along`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .frame import Frame
from .transforms import apply
from .visual import NAVIGABLE, NavImage

NO_DATA = -1


@dataclass(frozen=True)
class Line:
    """A horizontal world ray from origin_xy (m) at heading_rad, sampled every step_m out to reach_m."""

    origin_xy: tuple[float, float]
    origin_z: float          # m, the LiDAR's height (where the line's drawing starts without data)
    heading_rad: float
    reach_m: float
    step_m: float

    @classmethod
    def toward(cls, T_world_lidar: np.ndarray, target_world: np.ndarray, *, step_m: float = 0.1) -> Line:
        """The line from the LiDAR (pose T_world_lidar) toward the world point `target_world` (m), out to it."""
        o = T_world_lidar[:3, 3]
        dx, dy = float(target_world[0] - o[0]), float(target_world[1] - o[1])
        return cls((float(o[0]), float(o[1])), float(o[2]), math.atan2(dy, dx), math.hypot(dx, dy), step_m)

    @property
    def s(self) -> np.ndarray:
        """(n,) m: distance of each sample from the origin (0, step, ..., reach)."""
        return np.arange(0.0, self.reach_m + self.step_m / 2, self.step_m)

    def xy(self, s: np.ndarray | None = None) -> np.ndarray:
        """(n, 2) world x, y (m) of the samples (or of the distances `s`, m)."""
        s = self.s if s is None else np.asarray(s, np.float64)
        return np.stack([self.origin_xy[0] + s * math.cos(self.heading_rad),
                         self.origin_xy[1] + s * math.sin(self.heading_rad)], axis=1)


@dataclass(frozen=True)
class CameraAlong:
    """The camera's labels per sample of a line: navigability 1 / 0 / NO_DATA, class id or NO_DATA, ground z (m)."""

    line: Line
    navigable: np.ndarray    # (n,) int8
    class_id: np.ndarray     # (n,) int, index into class_names; NO_DATA without points or without a label image
    z: np.ndarray            # (n,) m, world height of the points seen there; NaN without points
    class_names: tuple[str, ...]

    def intervals(self) -> list[tuple[float, float, str]]:
        """Runs of samples with the same label: (from m, to m, class name or 'navigable' / 'not navigable' /
        'no data'), from the first sample's distance to the last's."""
        names = np.array([self._name(n, c) for n, c in zip(self.navigable, self.class_id, strict=True)], object)
        s = self.line.s
        return [(round(float(s[a]), 2), round(float(s[b - 1]), 2), str(names[a])) for a, b, _ in runs(names)]

    def _name(self, navigable: int, class_id: int) -> str:
        if navigable == NO_DATA:
            return "no data"
        if class_id != NO_DATA:
            return self.class_names[class_id]
        return "navigable" if navigable else "not navigable"


def runs(values: np.ndarray) -> list[tuple[int, int, object]]:
    """Maximal runs of equal consecutive values: (start index, end index exclusive, value)."""
    values = np.asarray(values)
    if values.size == 0:
        return []
    change = np.flatnonzero(values[1:] != values[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [values.size]])
    return [(int(a), int(b), values[a]) for a, b in zip(starts, ends, strict=True)]


def camera_along(frame: Frame, nav: NavImage, line: Line, *, half_width_m: float = 0.15,
                 fill_m: float = 0.6) -> CameraAlong:
    """The labels of the camera points (world frame) within half_width_m (m) of the line, per sample; gaps of at
    most fill_m (m) between seen samples filled from their nearer side."""
    s = line.s
    n = s.size
    navigable, class_id, z = np.full(n, NO_DATA, np.int8), np.full(n, NO_DATA, np.int64), np.full(n, np.nan)
    names = tuple(frame.class_names)
    cloud = frame.camera_cloud()
    if cloud is None:
        return CameraAlong(line, navigable, class_id, z, names)
    flat = cloud.reshape(-1, 3)
    valid = np.flatnonzero(np.all(np.isfinite(flat), axis=1))
    points = apply(frame.T_world_lidar @ frame.T_lidar_camera, flat[valid].astype(np.float64))     # (m, 3) world
    u = np.array([math.cos(line.heading_rad), math.sin(line.heading_rad)])
    rel = points[:, :2] - np.asarray(line.origin_xy)
    along, across = rel @ u, np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    bins = np.floor(along / line.step_m + 0.5).astype(np.int64)
    near = (across <= half_width_m) & (bins >= 0) & (bins < n)
    if not near.any():
        return CameraAlong(line, navigable, class_id, z, names)
    bins, pixels, heights = bins[near], valid[near], points[near, 2]
    height, width = cloud.shape[:2]
    step = max(1, height // nav.image.shape[0])               # the navigability image may be a downsampled one
    nav_pixels = (pixels // width // step) * nav.image.shape[1] + (pixels % width) // step
    nav_values = (nav.image.ravel()[nav_pixels] == NAVIGABLE).astype(np.int64)
    seen = np.bincount(bins, minlength=n) > 0
    navigable[seen] = (np.bincount(bins, weights=nav_values, minlength=n)[seen] * 2 >=
                       np.bincount(bins, minlength=n)[seen]).astype(np.int8)          # majority; ties navigable
    if frame.labels is not None and names:
        labels = frame.labels.ravel()[pixels].astype(np.int64)
        known = (labels >= 0) & (labels < len(names))
        counts = np.zeros((n, len(names)), np.int64)
        np.add.at(counts, (bins[known], labels[known]), 1)
        has = counts.sum(axis=1) > 0
        class_id[has] = counts[has].argmax(axis=1)
    order = np.argsort(bins, kind="stable")
    split = np.flatnonzero(np.diff(bins[order])) + 1
    for group in np.split(order, split):
        z[bins[group[0]]] = float(np.median(heights[group]))
    _fill_gaps(seen, (navigable, class_id, z), max_samples=int(fill_m / line.step_m + 1e-9))
    return CameraAlong(line, navigable, class_id, z, names)


def _fill_gaps(seen: np.ndarray, arrays: tuple[np.ndarray, ...], *, max_samples: int) -> None:
    """In place: each unseen run of at most max_samples between two seen samples takes its nearer side's values."""
    for a, b, value in runs(seen):
        if value or a == 0 or b == seen.size or b - a > max_samples:
            continue
        nearer = np.where(np.arange(a, b) - (a - 1) <= b - np.arange(a, b), a - 1, b)
        for array in arrays:
            array[a:b] = array[nearer]
