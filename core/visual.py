"""Visual navigable space (paper II-B) and the joint model (II-D).

The label image (or a colour range test) gives the navigability image I_nav (255 navigable, 0 not); the
organized camera cloud carries it, moved into the LiDAR frame, as the navigability cloud P_v. The N-SGP
regresses iota in {0, 255} over (a, b) and a cell is navigable where its mean exceeds Omega_v_th; the
D-SGP regresses rho_v - r over the points nearer than rho_d and predicts depth where the camera had none.
VG-Nav asks the N-SGP whether each G-LNP inside the camera's FoV is navigable; V-Nav builds its own
candidates (V-LNPs) from the D-SGP without any geometric check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .config import GeometryParams, SegmenterParams, VisualParams
from .errors import FrameError
from .frame import Frame
from .grids import GridPrediction
from .lnp import LNPSet, make_lnps
from .transforms import R_LINK_OPTICAL, apply, make_transform, to_spherical

NAVIGABLE = 255
SUPPORT_SEARCH_RAD = 0.25    # the support's nearest-point search stops at this angle (rad): cells farther get inf


@dataclass(frozen=True)
class NavImage:
    """I_nav (H, W) uint8 in {0, 255}, how it was made, and class names asked for but absent."""

    image: np.ndarray
    method: str
    unknown_classes: tuple[str, ...]


def navigability_image(frame: Frame, params: SegmenterParams, *, downsample: int = 1) -> NavImage:
    """I_nav from the frame's label image and navigable classes, or from an RGB / HSV range test, made on every
    `downsample`-th row and column of the images (the node segments its sync node's halved image)."""
    method = params.method
    if method == "auto":
        method = "labels" if frame.labels is not None else "rgb_range"
    if method == "labels":
        if frame.labels is None:
            raise FrameError("segmenter 'labels' needs a label image; this frame has none (use rgb_range)")
        names = list(frame.class_names)
        wanted = set(params.navigable_classes)
        lut = np.zeros(len(names) + 1, np.uint8)
        lut[[i for i, name in enumerate(names) if name in wanted]] = NAVIGABLE
        labels = frame.labels[::downsample, ::downsample]
        ids = np.where((labels >= 0) & (labels < len(names)), labels, len(names))
        unknown = tuple(sorted(wanted - set(names)))
        return NavImage(lut[ids], "labels", unknown)
    if frame.rgb is None:
        raise FrameError(f"segmenter '{method}' needs an RGB image; this frame has none")
    rgb = np.ascontiguousarray(frame.rgb[::downsample, ::downsample])
    if method == "rgb_range":
        # channels of the image are R, G, B; the node's segmenter tests them against (blue, green, red) limits
        first, last = ("blue", "red") if params.red_blue_swapped else ("red", "blue")
        low = (getattr(params, f"min_{first}"), params.min_green, getattr(params, f"min_{last}"))
        high = (getattr(params, f"max_{first}"), params.max_green, getattr(params, f"max_{last}"))
        mask = cv2.inRange(rgb, low, high)
    else:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        low = (params.min_hue, params.min_saturation, params.min_value)
        high = (params.max_hue, params.max_saturation, params.max_value)
        mask = cv2.inRange(hsv, low, high)
    if params.close_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (params.close_px, params.close_px))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    return NavImage(mask, method, ())


@dataclass(frozen=True)
class CameraCloud:
    """The camera's valid points, after the downsample, the range filter and the stride."""

    points: np.ndarray     # (n, 3) m, LiDAR frame
    azimuth: np.ndarray    # (n,) rad, LiDAR frame (the D-SGP's inputs)
    elevation: np.ndarray  # (n,) rad, LiDAR frame
    rng: np.ndarray        # (n,) m, from the LiDAR
    pixels: np.ndarray     # (n,) flat pixel index into the downsampled (H / k, W / k) image (NavImage's size)
    n_valid: int           # points inside the range filter before the stride
    n_inputs: np.ndarray   # (n, 2) [a, b] rad: the N-SGP's inputs, in the frame visual.angle_frame names
    # (n_valid, 2) [a, b] rad in the same frame: every point inside the range filter before the stride (the data
    # the N-SGP's inputs sample): the data's angular support
    support_inputs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def angle_frame_transform(frame: Frame, angle_frame: str) -> np.ndarray:
    """(4, 4) angle frame <- LiDAR: identity for "lidar"; for "camera_link" the camera's body frame (x forward, y left,
    z up; origin at the camera), in which the node takes the N-SGP's angles."""
    if angle_frame == "lidar":
        return np.eye(4)
    return make_transform(R_LINK_OPTICAL) @ np.linalg.inv(frame.T_lidar_camera)


def lnp_angles(lnps: LNPSet, frame: Frame, angle_frame: str) -> np.ndarray:
    """(k, 2) [a, b] rad of each LNP's point seen from the N-SGP's angle frame (its own angles in "lidar")."""
    if angle_frame == "lidar":
        return np.stack([lnps.azimuth, lnps.elevation], axis=1)
    azimuth, elevation, _ = to_spherical(apply(angle_frame_transform(frame, angle_frame), lnps.xyz_lidar))
    return np.stack([azimuth, elevation], axis=1)


def camera_cloud(frame: Frame, params: VisualParams) -> CameraCloud:
    """Camera points (every image_downsample-th row and column) with r_min < r < r_max from the camera or the LiDAR,
    every cloud_stride-th (as the node)."""
    cloud = frame.camera_cloud()
    if cloud is None:
        raise FrameError("frame has no camera cloud (neither an organized cloud nor depth + intrinsics)")
    step = params.image_downsample
    flat = np.ascontiguousarray(cloud[::step, ::step]).reshape(-1, 3)
    finite = np.flatnonzero(np.isfinite(flat @ np.ones(3, flat.dtype)))   # a NaN/Inf in x, y or z spoils the sum
    p = flat[finite]
    T = frame.T_lidar_camera
    r2 = np.einsum("ij,ij->i", p, p)
    if params.cloud_range_origin == "lidar":
        # |R p + t|^2 = |p|^2 + 2 (R^T t) . p + |t|^2: the LiDAR-frame range without transforming every point
        rt = (T[:3, :3].T @ T[:3, 3]).astype(np.float32)
        r2 = r2 + 2.0 * (p @ rt) + np.float32(T[:3, 3] @ T[:3, 3])
    valid = np.flatnonzero((r2 > params.cloud_r_min_m ** 2) & (r2 < params.cloud_r_max_m ** 2))
    keep = valid[::params.cloud_stride]
    points = apply(T, p[keep].astype(np.float64))
    azimuth, elevation, rng = to_spherical(points)
    inputs = _angles(p[keep], T, params.angle_frame) if params.angle_frame != "lidar" else \
        np.stack([azimuth, elevation], axis=1)
    return CameraCloud(points.astype(np.float32), azimuth, elevation, rng, finite[keep], int(valid.size), inputs,
                       _angles(p[valid], T, params.angle_frame))


def _angles(optical: np.ndarray, T_lidar_camera: np.ndarray, angle_frame: str) -> np.ndarray:
    """(n, 2) [a, b] rad of optical-frame points (n, 3) in the angle frame: the LiDAR's or the camera link's."""
    points = optical.astype(np.float64)
    points = apply(T_lidar_camera, points) if angle_frame == "lidar" else points @ R_LINK_OPTICAL.T
    azimuth, elevation, _ = to_spherical(points)
    return np.stack([azimuth, elevation], axis=1)


def navigability_values(cloud: CameraCloud, nav: NavImage) -> np.ndarray:
    """iota (n,) in {0, 255}: the navigability image sampled at each camera point's pixel."""
    return nav.image.ravel()[cloud.pixels].astype(np.float64)


NODE_FOV_MARKER = 38.0   # the score the node gives LNPs outside the FoV (its grid's row count) and costs as such


@dataclass(frozen=True)
class CameraSupport:
    """The camera data's angular support on the N-SGP grid: how far each cell lies from the camera's data (every
    point the N-SGP's inputs are sampled from). Only the drawing, the click details and the trace read it, so the
    nearest-point search runs when `distance` is first read, not with every frame."""

    azimuth: np.ndarray     # (cols,) rad, the grid's columns
    elevation: np.ndarray   # (rows,) rad, lowest first
    inputs: np.ndarray = field(repr=False)     # (n, 2) [a, b] rad: the data points (CameraCloud.support_inputs)

    @cached_property
    def distance(self) -> np.ndarray:
        """(rows, cols) rad to the nearest data point in (a, b); inf beyond SUPPORT_SEARCH_RAD (computed once)."""
        aa, bb = np.meshgrid(self.azimuth, self.elevation)
        if self.inputs.shape[0] == 0:
            return np.full(aa.shape, np.inf)
        cells = np.stack([aa.ravel(), bb.ravel()], axis=1)
        tree = cKDTree(self.inputs, balanced_tree=False, compact_nodes=False)   # cheaper to build; one query follows
        distance, _ = tree.query(cells, distance_upper_bound=SUPPORT_SEARCH_RAD)
        return distance.reshape(aa.shape)

    def supported(self, radius_rad: float) -> np.ndarray:
        """(rows, cols) bool: a data point lies within `radius_rad` (rad) of the cell."""
        return self.distance <= radius_rad


def camera_support(inputs: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray) -> CameraSupport:
    """The support of data points (n, 2) [a, b] rad (CameraCloud.support_inputs) on the grid with these axes (its
    distances computed when first read)."""
    return CameraSupport(azimuth, elevation, inputs)


@dataclass(frozen=True)
class StripSupport:
    """What the VG strips' camera-supported row counts are made of; the counts are computed when first read
    (`LNPSet.supported_rows`), since only the drawing, the click details and the trace read them."""

    columns: np.ndarray     # (k, 2) [first, stop) the strips' N-SGP grid columns
    in_fov: np.ndarray      # (k,) bool
    navigable: np.ndarray   # (rows, cols) bool: N-SGP mean above the threshold
    support: CameraSupport
    radius_rad: float       # visual.support_radius_rad

    @cached_property
    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(k,) supported rows and (k,) navigable supported rows per strip (strip means; NaN outside the FoV)."""
        supported = self.support.supported(self.radius_rad)
        rows = strip_rows(self.columns, supported), strip_rows(self.columns, self.navigable & supported)
        return tuple(np.where(self.in_fov, r, np.nan) for r in rows)  # type: ignore[return-value]


def strip_columns(azimuth: np.ndarray, in_fov: np.ndarray, columns: np.ndarray, *, params: VisualParams,
                  lnp_grid_azimuth: np.ndarray, strip_width_rad: float) -> np.ndarray:
    """(k, 2) int [first, stop) N-SGP grid columns of each LNP's strip; [0, 0) outside the FoV.

    `azimuth` (k,) rad: each LNP's direction in the grid's frame (own_azimuth) or its LNP-grid azimuth
    (node_order); `columns` (cols,) rad: the N-SGP grid's column azimuths. node_order: the LNP at the i-th in-FoV
    azimuth of `lnp_grid_azimuth` (counted whether or not it holds an LNP) gets [w i, min(w i + w, cols)) with
    w = strip_width_columns; own_azimuth: the columns within strip_width_rad / 2 of its azimuth (the nearest
    column when none is).
    """
    k, cols = azimuth.size, columns.size
    out = np.zeros((k, 2), dtype=np.int64)
    if params.strip_columns == "node_order":
        grid = lnp_grid_azimuth[np.abs(lnp_grid_azimuth) < params.fov_half_azimuth_rad]       # ascending
        if grid.size:
            order = np.argmin(np.abs(grid[None, :] - azimuth[:, None]), axis=1)             # (k,)
            width = params.strip_width_columns
            out[:, 0] = np.minimum(width * order, cols)
            out[:, 1] = np.minimum(width * (order + 1), cols)
    else:
        out = _near_columns(azimuth, columns, strip_width_rad)
    out[~in_fov] = 0
    return out


def _near_columns(azimuth: np.ndarray, columns: np.ndarray, width_rad: float) -> np.ndarray:
    """(k, 2) [first, stop) of the (sorted) columns within width / 2 of each azimuth, else the nearest column."""
    distance = np.abs(columns[None, :] - azimuth[:, None])                                  # (k, cols)
    in_strip = distance <= width_rad / 2 + 1e-9
    nearest = np.argmin(distance, axis=1)
    has = in_strip.any(axis=1)
    first = np.where(has, np.argmax(in_strip, axis=1), nearest)
    stop = np.where(has, columns.size - np.argmax(in_strip[:, ::-1], axis=1), nearest + 1)
    return np.stack([first, stop], axis=1).astype(np.int64)


def strip_rows(columns: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(k,) per strip [first, stop) of `columns` (k, 2): the mean over its columns of the number of True `cells`
    (rows, cols) in each; NaN for an empty strip."""
    per_column = cells.sum(axis=0).astype(np.float64)                                       # (cols,)
    total = np.concatenate([[0.0], np.cumsum(per_column)])
    width = (columns[:, 1] - columns[:, 0]).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(width > 0, (total[columns[:, 1]] - total[columns[:, 0]]) / width, np.nan)


def strip_scores(columns: np.ndarray, n_grid: GridPrediction, nav_threshold: float) -> np.ndarray:
    """(k,) per strip [first, stop) of `columns` (k, 2): the mean over its columns of the number of rows whose
    N-SGP mean exceeds `nav_threshold` (of 0..255); NaN for an empty strip."""
    return strip_rows(columns, n_grid.mean > nav_threshold)


def strip_navigability(azimuths: np.ndarray, n_grid: GridPrediction, nav_threshold: float,
                       strip_width_rad: float) -> np.ndarray:
    """Per direction a_i (rad): mean over the N-SGP grid columns within strip_width / 2 of it of the number of
    navigable rows (a direction beyond the grid's edge takes the nearest column)."""
    return strip_scores(_near_columns(azimuths, n_grid.azimuth, strip_width_rad), n_grid, nav_threshold)


def judge_lnps(lnps: LNPSet, *, nav_score: np.ndarray, params: VisualParams, point_test: bool,
               columns: np.ndarray | None = None, navigable_cells: np.ndarray | None = None,
               support: CameraSupport | None = None, support_radius_rad: float = 0.0) -> LNPSet:
    """VG-LNPs: the G-LNPs with in_fov, navigable, nav_score, costed_as (and strip_columns, and, given the grid's
    navigable cells (rows, cols) and the camera's support, the strip's camera-supported rows and the navigable ones
    among them, NaN outside the FoV, counted when first read) set from the N-SGP.

    navigable = score above the threshold; costed_as follows the node's rule (see full_strip_as_outside_fov and
    score_at_threshold): a score neither above nor below the threshold is "undecided" (cost 0) or "non-navigable".
    """
    in_fov = np.abs(lnps.azimuth) < params.fov_half_azimuth_rad
    threshold = params.nav_threshold if point_test else params.nav_rows_threshold
    above, below = nav_score > threshold, nav_score < threshold
    neither = "undecided" if params.score_at_threshold == "zero_cost" else "non-navigable"
    costed = np.where(above, "navigable", np.where(below, "non-navigable", neither)).astype(object)
    if not point_test and params.full_strip_as_outside_fov:
        costed[nav_score == NODE_FOV_MARKER] = "outside-fov"
    costed[~in_fov] = "outside-fov"
    columns = np.zeros((len(lnps), 2), np.int64) if columns is None else columns
    strips = None if support is None or navigable_cells is None else \
        StripSupport(columns, in_fov, navigable_cells, support, support_radius_rad)
    return lnps.with_(kind="VG", in_fov=in_fov, navigable=np.where(in_fov, above, True),
                      nav_score=np.where(in_fov, nav_score, np.nan), costed_as=costed.astype(str),
                      strip_columns=columns, strip_support=strips)


def find_v_lnps(d_grid: GridPrediction, n_grid: GridPrediction, *, azimuths: np.ndarray,
                geometry: GeometryParams, params: VisualParams, T_world_lidar: np.ndarray) -> LNPSet:
    """V-LNPs: certain D-SGP cells inside the safe elevations, in the FoV columns nearest `azimuths` (rad).

    Certain: D-SGP variance below V_d_th and predicted range rho_v - mean within rho_d. With
    v_lnp_candidates = "cells" every such cell of those columns is a candidate (the paper); with "farthest"
    only the farthest per column. No geometric check: a grassy slope is as good as flat grass.
    Navigability is the N-SGP mean at the cell.
    """
    in_fov = azimuths[np.abs(azimuths) < params.fov_half_azimuth_rad]
    rng = params.rho_v_m - d_grid.mean                                                      # (rows, cols)
    certain = (d_grid.var < params.d_var_threshold) & (rng > 0) & (rng <= params.rho_d_m)
    safe = (d_grid.elevation >= geometry.b_min_s_rad) & (d_grid.elevation <= geometry.b_max_s_rad)
    cols = np.argmin(np.abs(d_grid.azimuth[None, :] - in_fov[:, None]), axis=1)             # (k,)
    usable = (certain & safe[:, None])[:, cols]                                             # (rows, k)
    if params.v_lnp_candidates == "farthest":
        far = np.argmax(np.where(usable, rng[:, cols], -np.inf), axis=0)                   # (k,)
        keep = usable[far, np.arange(cols.size)]
        row_idx, pick = far[keep], np.flatnonzero(keep)
    else:
        row_idx, pick = np.nonzero(usable)
    col_idx = cols[pick]
    lnps = make_lnps("V", in_fov[pick], d_grid.elevation[row_idx], rng[row_idx, col_idx], T_world_lidar)
    score = n_grid.mean[row_idx, col_idx]
    return lnps.with_(in_fov=np.ones(len(lnps), bool), navigable=score > params.nav_threshold, nav_score=score)
