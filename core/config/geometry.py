"""Geometry side (paper II-A): occupancy surface S_g, G-SGP, variance surface, free-space threshold, G-LNPs."""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from pydantic import model_validator

from ._fields import Section, param, section
from .gp import FitParams, InducingMethod, KernelParams


class AngleGrid(Section):
    """A grid over the full azimuth circle [-pi, pi) and an elevation range, in the LiDAR frame."""

    azimuth_step_rad: float = param(0.1, ge=0.005, le=1.0, step=0.005, unit="rad",
                                    help="Azimuth spacing of the grid; columns start at a = -pi.")
    azimuth_end_rad: float = param(math.pi, ge=-math.pi, le=2 * math.pi, step=0.01, unit="rad",
                                   help="Columns run from -pi up to, not including, this (pi: once round).")
    elevation_min_rad: float = param(-0.2292, ge=-1.5, le=1.5, step=0.01, unit="rad",
                                     help="Lowest grid elevation b (negative looks down).")
    elevation_max_rad: float = param(0.3708, ge=-1.5, le=1.5, step=0.01, unit="rad",
                                     help="Highest grid elevation b.")
    elevation_step_rad: float = param(0.1, ge=0.002, le=1.0, step=0.005, unit="rad",
                                      help="Elevation spacing of the grid; rows run from the lowest up.")

    @model_validator(mode="after")
    def _ordered(self) -> AngleGrid:
        if self.elevation_max_rad < self.elevation_min_rad:
            raise ValueError(f"elevation_max_rad ({self.elevation_max_rad}) must be >= "
                             f"elevation_min_rad ({self.elevation_min_rad})")
        return self


NODE_LNP_ROWS = 7   # the node's G-LNP column: polar 1.8 .. 1.2 by 0.1


def step_count(start: float, stop: float, step: float) -> int:
    """How many values start, start + step, .. reach up to stop, both ends included (a 1e-6 step of slack)."""
    return max(int(math.floor((stop - start) / step + 1e-6)) + 1, 1)


def grid_rows(grid: AngleGrid) -> int:
    """The number of elevation rows of a grid (lowest first, every step up to the highest)."""
    return step_count(grid.elevation_min_rad, grid.elevation_max_rad, grid.elevation_step_rad)


def _lnp_grid() -> AngleGrid:
    # The reference's LNP grid: a = -pi + 0.1 k; polar 1.8 .. 1.2 in 0.1 steps, i.e. b = pi/2 - polar.
    return AngleGrid(azimuth_step_rad=0.1, elevation_min_rad=round(math.pi / 2 - 1.8, 4),
                     elevation_max_rad=round(math.pi / 2 - 1.2, 4), elevation_step_rad=0.1)


def _threshold_grid() -> AngleGrid:
    # The reference's navigation grid for the variance statistics (vlp_gp_grid): azimuth np.arange(-pi, pi + 0.02,
    # 0.1), i.e. 64 columns, one past pi; polar pi/2-0.1618 .. pi/2+0.2018 by 0.05.
    return AngleGrid(azimuth_step_rad=0.1, azimuth_end_rad=math.pi + 0.02, elevation_min_rad=-0.1882,
                     elevation_max_rad=0.1618, elevation_step_rad=0.05)


def _surface_grid() -> AngleGrid:
    # Display grid for S_mu_g and S_sigma_g: 126 x 25 = 3,150 points, covering the VLP-16's +-15 deg.
    return AngleGrid(azimuth_step_rad=2 * math.pi / 126, elevation_min_rad=-0.27, elevation_max_rad=0.27,
                     elevation_step_rad=0.0225)


class GeometryParams(Section):
    """From the LiDAR cloud to G-LNPs."""

    groups: ClassVar[dict[str, bool]] = {
        "S_g: occupancy surface": False, "G-SGP": True, "Fit hyperparameters (ELBO)": False, "Free space: V_th": True,
        "G-LNPs": True, "Grids": False}

    rho_g_m: float = param(
        8.0, group="S_g: occupancy surface", ge=0.5, le=100.0, step=0.5, unit="m", ros1="oc_srfc_rds",
        help="rho_g, radius of the occupancy surface S_g: points nearer than rho_g become occupancy "
             "Omega = rho_g - r; what happens to points beyond it is far_points.")
    far_points: Literal["free", "data"] = param(
        "data", group="S_g: occupancy surface",
        help="LiDAR returns beyond rho_g: data = kept with a negative occupancy Omega = rho_g - r, as the node "
             "does (it fits every return; default), so returns from distant terrain lower the variance too and "
             "fewer directions read as free; free = dropped (the previous reading), so only ground and obstacles "
             "nearer than rho_g make space occupied.")
    r_min_m: float = param(
        0.0, group="S_g: occupancy surface", ge=0.0, le=10.0, step=0.05, unit="m",
        help="Points nearer than this are dropped (the robot's own body, sensor noise at the housing): 0 = the "
             "node, which keeps every return (default); 0.3 m was the previous reading.")
    azimuth_stride: int = param(
        1, group="S_g: occupancy surface", ge=1, le=100, step=1,
        help="Keep every k-th azimuth column of the scan: 1 = the node (default). The node reads pcl_skp (3) but "
             "never applies it (its downsample_pcl is not called), so the robot file's pcl_skp is ros.pcl_skp, "
             "not this; 3 was the previous reading.")
    seam_margin_rad: float = param(
        0.0, group="S_g: occupancy surface", ge=0.0, le=1.5, step=0.05, unit="rad",
        help="Points within this of a = +-pi are copied across the seam so the surface is continuous: 0 = none, "
             "as the node (default); 0.3 rad was the previous reading.")
    input_decimals: int = param(
        4, group="S_g: occupancy surface", ge=0, le=16, step=1,
        help="The G-SGP's inputs (a, b) and targets Omega rounded to this many decimals: 4 = the node (it rounds "
             "its spherical coordinates, np.round(.., 4); default), 16 = not rounded (the previous reading).")
    num_inducing: int = param(
        400, group="G-SGP", ge=4, le=5000, step=10, ros1="gp_nav_indpts_sz",
        help="M, the number of G-SGP inducing points (cost grows as n M^2).")
    inducing: InducingMethod = param(
        "stride", group="G-SGP",
        help="How inducing points are chosen: even stride over the data (reference), k-means, "
             "or a regular (a, b) grid.")
    truncation: float = param(
        1e-5, group="G-SGP", ge=0.0, le=1e-3,
        help="With engine.dtype float32: G-SGP kernel values below this fraction of s2 are taken as zero in its "
             "sums (0: every pair; float64 keeps 1e-12). 1e-5 against the N- and D-SGPs' 1e-6 takes the G-SGP's "
             "time 10 % down; on 426 plans of three traced mud12 trials its V_th, free cells and G-LNPs equal the "
             "float64 dense reference's (relative error 4.6e-5, docs/performance.md).")
    kernel: KernelParams = section(KernelParams, help="G-SGP kernel and noise.", group="G-SGP", short="G")
    fit: FitParams = section(FitParams, help="ELBO fitting of the G-SGP.", group="Fit hyperparameters (ELBO)",
                             short="fit")
    fit_every_frame: bool = param(
        False, group="G-SGP",
        help="Refit G-SGP hyperparameters by the ELBO on every frame (the reference keeps them fixed).")
    surface_grid: AngleGrid = section(_surface_grid, group="Grids", short="surface grid",
                                      help="Grid of the predicted surfaces S_mu_g and S_sigma_g shown.")
    threshold_grid: AngleGrid = section(_threshold_grid, group="Grids", short="V_th grid",
                                        help="Grid whose variance statistics set the threshold V_th.")
    lnp_grid: AngleGrid = section(_lnp_grid, group="Grids", short="LNP grid",
                                  help="Candidate directions and elevations for G-LNPs.")
    var_threshold_mode: Literal["relative", "absolute"] = param(
        "relative", group="Free space: V_th",
        help="Free-space threshold V_th: relative = var_km * mean + var_kv * variance of the "
             "predicted variance over the threshold grid; absolute = var_abs.")
    var_km: float = param(
        0.5, group="Free space: V_th", ge=0.0, le=10.0, step=0.01, ros1="var_km",
        help="var_km, weight of the mean predicted variance in the relative threshold V_th.")
    var_kv: float = param(
        0.03, group="Free space: V_th", ge=-100.0, le=100.0, step=0.01, ros1="var_kv",
        help="var_kv, weight of the variance of the predicted variance in the relative threshold V_th.")
    var_abs: float = param(
        0.5, group="Free space: V_th", ge=0.0, le=1e5, step=0.01,
        help="Absolute threshold V_th on predicted variance (used when var_threshold_mode is absolute).")
    lnp_rule: Literal["node_patterns", "lowest_free"] = param(
        "node_patterns", group="G-LNPs",
        help="Which LNP-grid columns hold a G-LNP, and at which elevation: node_patterns = the node's four exact "
             "patterns of its 7-row column, lowest row first, 1 = free: [0,0,0,1,1,1,1] -> row 2, "
             "[0,0,1,1,1,1,1] -> row 3, [1,0,1,1,1,1,1] -> row 2 (needs a 7-row LNP grid; the safe elevations "
             "b_min_s, b_max_s do not apply; default); lowest_free = the lowest free cell with only free cells "
             "above and an occupied one below, inside [b_min_s, b_max_s] (the paper's reading, the previous one).")
    b_min_s_rad: float = param(
        -0.08, group="G-LNPs", ge=-1.5, le=1.5, step=0.01, unit="rad",
        help="b_min_s, lowest safe elevation of a G-LNP: free space starting lower means a drop ahead.")
    b_max_s_rad: float = param(
        0.12, group="G-LNPs", ge=-1.5, le=1.5, step=0.01, unit="rad",
        help="b_max_s, highest safe elevation of a G-LNP: occupied ground reaching higher is a wall or a "
             "slope steeper than the robot can climb.")
    lnp_range: Literal["fixed", "predicted"] = param(
        "fixed", group="G-LNPs",
        help="rho_i of an LNP (local navigation point): fixed sub-goal distance (reference) or "
             "predicted by the G-SGP as rho_g - mean (the paper).")
    subgoal_distance_m: float = param(
        5.0, group="G-LNPs", gt=0.0, le=100.0, step=0.5, unit="m", ros1="sb_gl_dst",
        help="Distance of an LNP from the robot when lnp_range is fixed (the reference's sb_gl_dst).")

    @model_validator(mode="after")
    def _bounds_ordered(self) -> GeometryParams:
        if self.b_max_s_rad < self.b_min_s_rad:
            raise ValueError(f"b_max_s_rad ({self.b_max_s_rad}) must be >= b_min_s_rad ({self.b_min_s_rad})")
        if self.r_min_m >= self.rho_g_m:
            raise ValueError(f"r_min_m ({self.r_min_m}) must be < rho_g_m ({self.rho_g_m})")
        rows = grid_rows(self.lnp_grid)
        if self.lnp_rule == "node_patterns" and rows != NODE_LNP_ROWS:
            raise ValueError(f"lnp_rule node_patterns reads a {NODE_LNP_ROWS}-row LNP grid, this lnp_grid has {rows} "
                             "rows (use lowest_free, or the node's grid)")
        return self
