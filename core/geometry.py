"""Geometry navigable space (paper II-A): occupancy surface S_g, variance threshold V_th, G-LNPs.

A LiDAR point p at azimuth a, elevation b and range r < rho_g becomes the occupancy sample
Omega = rho_g - r at (a, b); directions without such a point are free space. The G-SGP fitted to these
samples predicts a mean surface S_mu_g and a variance surface S_sigma_g: variance is low where there are
returns (occupied) and high where there are none (free). A G-LNP is, per azimuth, the lowest free cell with
only free cells above it and an occupied cell right below it, if its elevation lies in the safe bounds
[b_min_s, b_max_s]: otherwise that direction holds a wall, a slope steeper than the robot can climb, or a drop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .config import Config, EngineParams, GeometryParams, KernelParams
from .errors import EngineError, FrameError
from .grids import GridPrediction
from .lnp import LNPSet, make_lnps
from .sgp import SGPR, maximize_elbo
from .transforms import to_spherical


@dataclass(frozen=True)
class OccupancySurface:
    """S_g: the data set D_g = {((a_i, b_i), Omega_i)} of the G-SGP, plus what was dropped on the way."""

    azimuth: np.ndarray      # (n,) rad, including seam copies (shifted by +-2 pi) at the end
    elevation: np.ndarray    # (n,) rad
    occupancy: np.ndarray    # (n,) m, Omega = rho_g - r
    points: np.ndarray       # (n_kept, 3) LiDAR-frame xyz of the kept points (no seam copies), for drawing
    n_raw: int               # points in the frame
    n_finite: int            # points with finite coordinates
    n_seam: int              # seam copies appended

    @property
    def inputs(self) -> np.ndarray:
        """(n, 2) G-SGP inputs [a, b] in rad."""
        return np.stack([self.azimuth, self.elevation], axis=1)

    @property
    def n_kept(self) -> int:
        """Points inside (r_min, rho_g) after the azimuth stride (without seam copies)."""
        return int(self.points.shape[0])


def _azimuth_columns(azimuth: np.ndarray, shape: tuple[int, int] | None) -> np.ndarray:
    """Column index of every point: from the organized shape when known, else by distinct azimuth."""
    if shape is not None and shape[0] * shape[1] == azimuth.size:
        return np.tile(np.arange(shape[1]), shape[0])
    return np.unique(np.round(azimuth, 4), return_inverse=True)[1].ravel()


def occupancy_surface(points: np.ndarray, params: GeometryParams, *,
                      organized_shape: tuple[int, int] | None = None) -> OccupancySurface:
    """Build S_g from an (N, 3) LiDAR cloud (m): stride over azimuth, keep r > r_min (and r < rho_g unless
    far_points is data), copy the seam."""
    n_raw = int(points.shape[0])
    if n_raw == 0:
        raise FrameError("LiDAR cloud is empty")
    finite = np.all(np.isfinite(points), axis=1)
    n_finite = int(finite.sum())
    if n_finite == 0:
        raise FrameError(f"LiDAR cloud has no finite points (all {n_raw} are NaN or Inf)")
    azimuth, elevation, rng = to_spherical(points.astype(np.float64))
    keep = finite & (_azimuth_columns(azimuth, organized_shape) % params.azimuth_stride == 0)
    keep &= rng > params.r_min_m
    if params.far_points == "free":
        keep &= rng < params.rho_g_m
    if not keep.any():
        near = rng[finite & (rng > params.r_min_m)]
        nearest = f"; the nearest is at {near.min():.2f} m" if near.size else ""
        where = (f"between r_min = {params.r_min_m} m and rho_g = {params.rho_g_m} m" if params.far_points == "free"
                 else f"beyond r_min = {params.r_min_m} m")
        raise EngineError(f"no LiDAR points {where} ({n_finite} finite points{nearest}): nothing to fit the G-SGP to")
    a, b, omega = _rounded(azimuth[keep], elevation[keep], params.rho_g_m - rng[keep], params.input_decimals)
    margin = params.seam_margin_rad
    low, high = a < -np.pi + margin, a > np.pi - margin
    seam_a = np.concatenate([a[low] + 2 * np.pi, a[high] - 2 * np.pi])
    return OccupancySurface(
        azimuth=np.concatenate([a, seam_a]), elevation=np.concatenate([b, b[low], b[high]]),
        occupancy=np.concatenate([omega, omega[low], omega[high]]), points=points[keep].astype(np.float32),
        n_raw=n_raw, n_finite=n_finite, n_seam=int(seam_a.size))


def _rounded(azimuth: np.ndarray, elevation: np.ndarray, omega: np.ndarray,
             decimals: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, Omega) rounded as the node rounds its (theta, polar, rho_g - r): b through its polar angle pi/2 - b."""
    if decimals >= 16:
        return azimuth, elevation, omega
    polar = np.round(np.pi / 2 - elevation, decimals)
    return np.round(azimuth, decimals), np.pi / 2 - polar, np.round(omega, decimals)


def variance_threshold(threshold_grid: GridPrediction, params: GeometryParams) -> float:
    """V_th: var_km * mean + var_kv * variance of the predicted variance over the threshold grid (or absolute)."""
    if params.var_threshold_mode == "absolute":
        return float(params.var_abs)
    var = threshold_grid.var.ravel().astype(np.float64)
    spread = float(np.var(var, ddof=1)) if var.size > 1 else 0.0   # as scipy.stats.describe, the reference
    return float(params.var_km * var.mean() + params.var_kv * spread)


def lowest_free_rows(free: np.ndarray) -> np.ndarray:
    """Per column of a (rows, cols) free mask (rows lowest first): the lowest free row with only free rows
    above it and an occupied row right below it; -1 where there is none."""
    rows = free.shape[0]
    occupied = ~free
    # index of the highest occupied row per column (-1 if the whole column is free)
    highest_occupied = np.where(occupied.any(axis=0), rows - 1 - np.argmax(occupied[::-1], axis=0), -1)
    row = highest_occupied + 1
    return np.where((highest_occupied >= 0) & (row < rows), row, -1)


# The node's G-LNP tests (vg_nav_node.py, gpf_cond1..4) over its 7-row column, lowest elevation first, 1 = free:
# each free pattern and the row whose elevation its LNP takes. Any other column, or one with a variance exactly at
# V_th (neither 0 nor 1 in the node), holds no LNP.
NODE_LNP_PATTERNS: dict[tuple[int, ...], int] = {
    (0, 0, 0, 1, 1, 1, 1): 2,      # cond1: the highest occupied row
    (0, 0, 1, 1, 1, 1, 1): 3,      # cond2 (= cond4): one above the lowest free row
    (1, 0, 1, 1, 1, 1, 1): 2,      # cond3: the lowest free row above the occupied one
}


def node_pattern_rows(var: np.ndarray, v_th: float) -> np.ndarray:
    """Per column of a (7, cols) variance grid (rows lowest first): the row of its node-pattern LNP, -1 for none."""
    free, decided = var > v_th, var != v_th
    row = np.full(var.shape[1], -1)
    for pattern, at in NODE_LNP_PATTERNS.items():
        match = np.all(free == np.array(pattern, bool)[:, None], axis=0) & decided.all(axis=0)
        row[match] = at
    return row


def find_g_lnps(lnp_grid: GridPrediction, v_th: float, params: GeometryParams,
                T_world_lidar: np.ndarray) -> tuple[LNPSet, np.ndarray, np.ndarray]:
    """G-LNPs from the predicted variance on the LNP grid; also the free mask and each column's LNP row.

    Returns (lnps, free (rows, cols) bool, row per column (-1: none)); `params.lnp_rule` says which columns hold
    an LNP and at which row; LNP range is the fixed sub-goal distance or rho_g - mean there, per `params.lnp_range`.
    """
    free = lnp_grid.var > v_th
    if params.lnp_rule == "node_patterns":
        row = node_pattern_rows(lnp_grid.var, v_th)
        cols = np.flatnonzero(row >= 0)
        elevation = lnp_grid.elevation[row[cols]]
    else:
        row = lowest_free_rows(free)
        cols = np.flatnonzero(row >= 0)
        elevation = lnp_grid.elevation[row[cols]]
        safe = (elevation >= params.b_min_s_rad) & (elevation <= params.b_max_s_rad)
        cols, elevation = cols[safe], elevation[safe]
        row = np.where(np.isin(np.arange(row.size), cols), row, -1)
    if params.lnp_range == "fixed":
        rho = np.full(cols.size, params.subgoal_distance_m)
    else:
        rho = np.clip(params.rho_g_m - lnp_grid.mean[row[cols], cols], 0.0, params.rho_g_m)
    return make_lnps("G", lnp_grid.azimuth[cols], elevation, rho, T_world_lidar), free, row


def fit_sgp(kernel: KernelParams, inputs: np.ndarray, targets: np.ndarray, *, num_inducing: int, inducing: str,
            engine: EngineParams, truncation: float | None = None) -> SGPR:
    """An SGP with `kernel` on the engine's device and float type, conditioned on inputs (n, 2) [a, b] rad;
    `truncation` (fraction of s2) applies to a float32 model (None: the model's default)."""
    gp = SGPR.from_params(kernel, num_inducing=num_inducing, inducing=inducing, device=engine.device,
                          dtype=getattr(torch, engine.dtype), jitter=engine.jitter,
                          truncation=truncation if engine.dtype == "float32" else None)
    return gp.fit(inputs, targets)


def fit_g_sgp(occupancy: OccupancySurface, config: Config, *, tune: bool | None = None) -> SGPR:
    """The G-SGP on S_g (Omega in m) as the config says, its hyperparameters fitted by the ELBO when `tune`.

    `tune` defaults to `geometry.fit_every_frame`; the fit runs with `geometry.fit`'s settings.
    """
    geo = config.geometry
    gp = fit_sgp(geo.kernel, occupancy.inputs, occupancy.occupancy, num_inducing=geo.num_inducing,
                 inducing=geo.inducing, engine=config.engine, truncation=geo.truncation)
    if geo.fit_every_frame if tune is None else tune:
        fit = geo.fit
        maximize_elbo(gp, iterations=fit.iterations, optimizer=fit.optimizer, learning_rate=fit.learning_rate,
                      fit_inducing=fit.fit_inducing, fit_noise=fit.fit_noise)
    return gp
