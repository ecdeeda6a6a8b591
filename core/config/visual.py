"""Visual side (paper II-B): navigability image and cloud, N-SGP, D-SGP, camera FoV, LNP navigability."""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from pydantic import model_validator

from ._fields import Section, param, section
from .gp import InducingMethod, KernelParams


class SegmenterParams(Section):
    """How a pixel becomes navigable (255) or not (0)."""

    method: Literal["auto", "labels", "rgb_range", "hsv_range"] = param(
        "auto", help="Navigability image from the frame's label image and the navigable classes, or from a "
                     "per-channel colour range test (the paper's simulation); auto = labels when present.")
    navigable_classes: list[str] = param(
        ["grass"], help="Class names whose pixels are navigable (I_nav = 255); all other classes are 0.")
    min_red: float = param(155.55, ge=0, le=255, step=1, ros1="min_threshold_red",
                           help="RGB range segmenter: lowest red value of a navigable pixel.")
    max_red: float = param(255.0, ge=0, le=255, step=1, ros1="max_threshold_red",
                           help="RGB range segmenter: highest red value of a navigable pixel.")
    min_green: float = param(188.7, ge=0, le=255, step=1, ros1="min_threshold_green",
                             help="RGB range segmenter: lowest green value of a navigable pixel.")
    max_green: float = param(255.0, ge=0, le=255, step=1, ros1="max_threshold_green",
                             help="RGB range segmenter: highest green value of a navigable pixel.")
    min_blue: float = param(107.1, ge=0, le=255, step=1, ros1="min_threshold_blue",
                            help="RGB range segmenter: lowest blue value of a navigable pixel.")
    max_blue: float = param(175.95, ge=0, le=255, step=1, ros1="max_threshold_blue",
                            help="RGB range segmenter: highest blue value of a navigable pixel.")
    min_hue: float = param(30.0, ge=0, le=180, step=1, help="HSV range segmenter: lowest hue (OpenCV 0-180).")
    max_hue: float = param(90.0, ge=0, le=180, step=1, help="HSV range segmenter: highest hue (OpenCV 0-180).")
    min_saturation: float = param(40.0, ge=0, le=255, step=1, help="HSV range segmenter: lowest saturation.")
    max_saturation: float = param(255.0, ge=0, le=255, step=1, help="HSV range segmenter: highest saturation.")
    min_value: float = param(40.0, ge=0, le=255, step=1, help="HSV range segmenter: lowest value (brightness).")
    max_value: float = param(255.0, ge=0, le=255, step=1, help="HSV range segmenter: highest value.")
    close_px: int = param(4, ge=0, le=31, step=1, unit="px",
                          help="Morphological closing of the range mask (the reference's 4 x 4 kernel); 0 = off.")
    red_blue_swapped: bool = param(
        True, help="RGB range test with the red and blue limits exchanged, as the node runs it (its sync node sends "
                   "RGB bytes labelled bgr8, so rgb_seg tests the red limits on the blue channel and the blue limits "
                   "on the red one): on = the node (default), off = the correction, each limit on its own channel.")


class VisualGrid(Section):
    """The N-SGP prediction grid over the camera view, in the angles of `visual.angle_frame`."""

    azimuth_half_width_rad: float = param(0.47, gt=0.0, le=math.pi, step=0.01, unit="rad",
                                          help="Grid covers azimuth -w .. +w (the reference's 0.47 rad).")
    azimuth_end: Literal["exclusive", "inclusive"] = param(
        "exclusive", help="exclusive: columns -w, -w + step, .. below +w, as the node's np.arange (47 columns, "
                          "-0.47 .. 0.45; default); inclusive: +w too (48 columns, the previous reading).")
    azimuth_step_rad: float = param(0.02, ge=0.002, le=0.5, step=0.002, unit="rad",
                                    help="Azimuth spacing of the N-SGP grid (columns).")
    elevation_min_rad: float = param(round(math.pi / 2 - 1.94, 4), ge=-1.5, le=1.5, step=0.01, unit="rad",
                                     help="Lowest elevation of the N-SGP grid.")
    elevation_max_rad: float = param(round(math.pi / 2 - 1.2, 4), ge=-1.5, le=1.5, step=0.01, unit="rad",
                                     help="Highest elevation of the N-SGP grid.")
    elevation_step_rad: float = param(0.02, ge=0.002, le=0.5, step=0.002, unit="rad",
                                      help="Elevation spacing of the N-SGP grid (rows; 38 by default).")

    @model_validator(mode="after")
    def _ordered(self) -> VisualGrid:
        if self.elevation_max_rad < self.elevation_min_rad:
            raise ValueError(f"elevation_max_rad ({self.elevation_max_rad}) must be >= "
                             f"elevation_min_rad ({self.elevation_min_rad})")
        return self


def _n_kernel() -> KernelParams:
    return KernelParams(lengthscale_azimuth_rad=0.11, lengthscale_elevation_rad=0.15)


class VisualParams(Section):
    """From camera data to the navigability of LNPs."""

    groups: ClassVar[dict[str, bool]] = {
        "Navigable classes": True,              # holds the GUI's class checkboxes (segmenter.navigable_classes)
        "Segmenter": False, "Navigability cloud": False, "N-SGP": True, "D-SGP": False,
        "Camera FoV and LNP navigability": True}

    segmenter: SegmenterParams = section(SegmenterParams, help="Navigability image.", group="Segmenter")
    image_downsample: int = param(
        2, group="Navigability cloud", ge=1, le=16, step=1,
        help="Keep every k-th row and column of the camera image and organized cloud before segmenting: 2 = the "
             "node (its sync node halves both, [::2, ::2]; default), 1 = the full image (the previous reading).")
    angle_frame: Literal["camera_link", "lidar"] = param(
        "camera_link", group="Navigability cloud",
        help="Frame of the (a, b) angles the N-SGP is fitted and predicted in: camera_link = the node (the camera's "
             "body frame, x forward, origin at the camera; default), lidar = the LiDAR frame (the previous "
             "reading). LNP directions are LiDAR angles either way.")
    cloud_range_origin: Literal["camera", "lidar"] = param(
        "camera", group="Navigability cloud",
        help="Where cloud_r_min_m / cloud_r_max_m are measured from: camera = the node (default), lidar = the "
             "previous reading.")
    cloud_r_min_m: float = param(0.4, group="Navigability cloud", ge=0.0, le=50.0, step=0.1, unit="m",
                                 help="Navigability cloud: camera points nearer than this are dropped.")
    cloud_r_max_m: float = param(
        20.0, group="Navigability cloud", gt=0.0, le=200.0, step=0.5, unit="m",
        help="Navigability cloud: camera points farther than this are dropped: 20 m = the node (default). Its "
             "simulated RealSense cuts its cloud at 8 m itself (pointCloudCutoffMax); 8 m from the LiDAR was the "
             "previous reading.")
    cloud_stride: int = param(10, group="Navigability cloud", ge=1, le=1000, step=1,
                              help="Keep every k-th valid camera point for the visual SGPs (the reference's 10).")
    n_kernel: KernelParams = section(_n_kernel, help="N-SGP kernel and noise.", group="N-SGP", short="N")
    n_num_inducing: int = param(300, group="N-SGP", ge=4, le=5000, step=10,
                                help="Inducing points of the N-SGP (navigability model).")
    n_inducing: InducingMethod = param("stride", group="N-SGP", help="How the N-SGP's inducing points are chosen.")
    nav_threshold: float = param(
        120.0, group="N-SGP", ge=0.0, le=255.0, step=1.0,
        help="Omega_v_th: an N-SGP mean above this (of 0..255) is navigable.")
    grid: VisualGrid = section(VisualGrid, help="N-SGP prediction grid.", group="N-SGP", short="N-SGP grid")
    d_kernel: KernelParams = section(KernelParams, help="D-SGP kernel and noise.", group="D-SGP", short="D")
    d_num_inducing: int = param(300, group="D-SGP", ge=4, le=5000, step=10,
                                help="Inducing points of the D-SGP (depth).")
    rho_v_m: float = param(10.0, group="D-SGP", gt=0.0, le=200.0, step=0.5, unit="m",
                           help="rho_v, radius of the visual surface S_v: D-SGP target is rho_v - r.")
    rho_d_m: float = param(8.0, group="D-SGP", gt=0.0, le=200.0, step=0.5, unit="m",
                           help="rho_d, the D-SGP trains only on camera points nearer than this.")
    d_var_threshold: float = param(
        0.1, group="D-SGP", gt=0.0, le=1e5, step=0.01,
        help="V_d_th: a D-SGP prediction is certain (usable for V-LNPs) when its variance is below this.")
    d_sgp_always: bool = param(
        False, group="D-SGP",
        help="Compute the D-SGP in every mode (to show it); V-Nav always computes it.")
    fov_half_azimuth_rad: float = param(
        0.55, group="Camera FoV and LNP navigability", gt=0.0, le=math.pi, step=0.01, unit="rad",
        help="Camera field of view in the LiDAR frame: LNPs with |a| below this are judged by the camera.")
    v_lnp_candidates: Literal["cells", "farthest"] = param(
        "cells", group="D-SGP",
        help="V-LNP (V-Nav candidate) set: every certain D-SGP cell inside the safe elevations (the "
             "paper: 'points within the safe elevation boundaries are considered as LNP candidates'), "
             "or per azimuth only the farthest such cell.")
    lnp_navigability: Literal["strip", "point"] = param(
        "strip", group="Camera FoV and LNP navigability",
        help="Navigability of an LNP: the N-SGP grid columns in its azimuth strip (reference) or "
             "the N-SGP mean at the LNP itself (the paper's literal reading).")
    strip_columns: Literal["node_order", "own_azimuth"] = param(
        "node_order", group="Camera FoV and LNP navigability",
        help="Which N-SGP grid columns an in-FoV LNP's strip holds: node_order = the node (the i-th in-FoV "
             "azimuth of the LNP grid, counted whether or not it holds an LNP, gets columns "
             "[w i, w i + w) with w = strip_width_columns; default), own_azimuth = the columns within half an LNP "
             "grid step of the LNP's own azimuth (the previous reading).")
    strip_width_columns: int = param(
        4, group="Camera FoV and LNP navigability", ge=1, le=100, step=1,
        help="Columns per strip in node_order (the node's 4).")
    full_strip_as_outside_fov: bool = param(
        True, group="Camera FoV and LNP navigability",
        help="The node marks LNPs outside the FoV with the score 38 and costs every score of 38 as outside the "
             "FoV, so an in-FoV strip whose 38 rows are all navigable is costed k_nav C_g: on = the node "
             "(default), off = the correction ((1 - k_nav) C_g, as navigable).")
    score_at_threshold: Literal["zero_cost", "non_navigable"] = param(
        "zero_cost", group="Camera FoV and LNP navigability",
        help="An LNP whose score is neither above nor below the threshold (exactly equal, or no score: a "
             "node_order strip past the grid's last column): zero_cost = the node (its cost array starts at 0 "
             "and neither test sets it, so the LNP costs 0 and wins; default), non_navigable = the correction "
             "(cost 1). With 4-column strips scores are multiples of 0.25, so 16.5 occurs.")
    support_radius_rad: float = param(
        0.02, group="Camera FoV and LNP navigability", ge=0.001, le=0.25, step=0.005, unit="rad",
        help="Camera support: an N-SGP grid cell is supported when a camera point inside the range filter (any the "
             "N-SGP's inputs are sampled from) lies within this angle of it; elsewhere its mean is extrapolation "
             "(drawn faded, counted apart as a strip's supported rows). Diagnosis only: the strip test counts every "
             "row, as the node does. 0.02 rad = one grid step: 97 % of the cells without camera data flagged, 4 of "
             "21,478 with data (benchmarks/bench_nsgp_support.py, docs/evidence.md).")
    nav_rows_threshold: float = param(
        16.5, group="Camera FoV and LNP navigability", ge=0.0, le=1000.0, step=0.5, ros1="v_nvgblti_th",
        help="Strip test: an LNP is navigable when its strip's columns have on average more navigable "
             "rows than this (of the N-SGP grid's 38 rows by default).")

    @model_validator(mode="after")
    def _ranges(self) -> VisualParams:
        if self.cloud_r_max_m <= self.cloud_r_min_m:
            raise ValueError(f"cloud_r_max_m ({self.cloud_r_max_m}) must be > cloud_r_min_m "
                             f"({self.cloud_r_min_m})")
        return self
