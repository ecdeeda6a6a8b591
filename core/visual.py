"""Visual navigable space (paper II-B) and the joint model (II-D).

The label image (or a colour range test) gives the navigability image I_nav (255 navigable, 0 not); the
organized camera cloud carries it, moved into the LiDAR frame, as the navigability cloud P_v. The N-SGP
regresses iota in {0, 255} over (a, b) and a cell is navigable where its mean exceeds Omega_v_th; the
D-SGP regresses rho_v - r over the points nearer than rho_d and predicts depth where the camera had none.
VG-Nav asks the N-SGP whether each G-LNP inside the camera's FoV is navigable; V-Nav builds its own
candidates (V-LNPs) from the D-SGP without any geometric check.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .config import GeometryParams, SegmenterParams, VisualParams
from .errors import FrameError
from .frame import Frame
from .grids import GridPrediction
from .lnp import LNPSet, make_lnps
from .transforms import apply, to_spherical

NAVIGABLE = 255


@dataclass(frozen=True)
class NavImage:
    """I_nav (H, W) uint8 in {0, 255}, how it was made, and class names asked for but absent."""

    image: np.ndarray
    method: str
    unknown_classes: tuple[str, ...]


def navigability_image(frame: Frame, params: SegmenterParams) -> NavImage:
    """I_nav from the frame's label image and navigable classes, or from an RGB / HSV range test."""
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
        ids = np.where((frame.labels >= 0) & (frame.labels < len(names)), frame.labels, len(names))
        unknown = tuple(sorted(wanted - set(names)))
        return NavImage(lut[ids], "labels", unknown)
    if frame.rgb is None:
        raise FrameError(f"segmenter '{method}' needs an RGB image; this frame has none")
    if method == "rgb_range":
        low = (params.min_red, params.min_green, params.min_blue)
        high = (params.max_red, params.max_green, params.max_blue)
        mask = cv2.inRange(np.ascontiguousarray(frame.rgb), low, high)
    else:
        hsv = cv2.cvtColor(np.ascontiguousarray(frame.rgb), cv2.COLOR_RGB2HSV)
        low = (params.min_hue, params.min_saturation, params.min_value)
        high = (params.max_hue, params.max_saturation, params.max_value)
        mask = cv2.inRange(hsv, low, high)
    if params.close_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (params.close_px, params.close_px))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    return NavImage(mask, method, ())


@dataclass(frozen=True)
class CameraCloud:
    """The camera's valid points in the LiDAR frame, after the range filter and stride."""

    points: np.ndarray     # (n, 3) m, LiDAR frame
    azimuth: np.ndarray    # (n,) rad
    elevation: np.ndarray  # (n,) rad
    rng: np.ndarray        # (n,) m
    pixels: np.ndarray     # (n,) flat pixel index into the (H, W) image
    n_valid: int           # points inside the range filter before the stride


def camera_cloud(frame: Frame, params: VisualParams) -> CameraCloud:
    """Camera points in the LiDAR frame with r_min < r < r_max, every k-th (as the reference)."""
    cloud = frame.camera_cloud()
    if cloud is None:
        raise FrameError("frame has no camera cloud (neither an organized cloud nor depth + intrinsics)")
    flat = cloud.reshape(-1, 3)
    finite = np.flatnonzero(np.isfinite(flat @ np.ones(3, flat.dtype)))   # a NaN/Inf in x, y or z spoils the sum
    p = flat[finite]
    T = frame.T_lidar_camera
    # |R p + t|^2 = |p|^2 + 2 (R^T t) . p + |t|^2: the LiDAR-frame range without transforming every point
    rt = (T[:3, :3].T @ T[:3, 3]).astype(np.float32)
    r2 = np.einsum("ij,ij->i", p, p) + 2.0 * (p @ rt) + np.float32(T[:3, 3] @ T[:3, 3])
    keep = np.flatnonzero((r2 > params.cloud_r_min_m ** 2) & (r2 < params.cloud_r_max_m ** 2))
    n_valid = int(keep.size)
    keep = keep[::params.cloud_stride]
    points = apply(T, p[keep].astype(np.float64))
    azimuth, elevation, rng = to_spherical(points)
    return CameraCloud(points.astype(np.float32), azimuth, elevation, rng, finite[keep], n_valid)


def navigability_values(cloud: CameraCloud, nav: NavImage) -> np.ndarray:
    """iota (n,) in {0, 255}: the navigability image sampled at each camera point's pixel."""
    return nav.image.ravel()[cloud.pixels].astype(np.float64)


def strip_navigability(azimuths: np.ndarray, n_grid: GridPrediction, nav_threshold: float,
                       strip_width_rad: float) -> np.ndarray:
    """Per direction a_i (rad): mean over the N-SGP grid columns in its strip of the number of navigable rows.

    The strip is |column azimuth - a_i| <= strip_width / 2 (rad); a direction beyond the grid's edge takes the
    nearest column. A row is navigable where the N-SGP mean exceeds `nav_threshold` (of 0..255).
    """
    navigable_rows = (n_grid.mean > nav_threshold).sum(axis=0).astype(np.float64)          # (cols,)
    distance = np.abs(n_grid.azimuth[None, :] - azimuths[:, None])                          # (k, cols)
    in_strip = distance <= strip_width_rad / 2 + 1e-9
    nearest = np.argmin(distance, axis=1)
    in_strip[np.arange(azimuths.size), nearest] |= ~in_strip.any(axis=1)
    return (in_strip * navigable_rows[None, :]).sum(axis=1) / in_strip.sum(axis=1)


def judge_lnps(lnps: LNPSet, *, nav_score: np.ndarray, params: VisualParams, point_test: bool) -> LNPSet:
    """VG-LNPs: the G-LNPs with in_fov, navigable and nav_score set from the N-SGP."""
    in_fov = np.abs(lnps.azimuth) < params.fov_half_azimuth_rad
    threshold = params.nav_threshold if point_test else params.nav_rows_threshold
    navigable = np.where(in_fov, nav_score > threshold, True)
    return lnps.with_(kind="VG", in_fov=in_fov, navigable=navigable,
                      nav_score=np.where(in_fov, nav_score, np.nan))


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
