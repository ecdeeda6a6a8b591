"""The evidence-aware planner (ours, not the reference's): a metric ground memory, LNPs judged along their path,
a route over the memory, commitment. Off by default: the reference procedure is stateless and untouched.

The `evidence` preset switches it on (core/presets.py). Each sub-section is one step of core/evidence/.
"""

from __future__ import annotations

from typing import ClassVar

from ._fields import Section, param, section


class MemoryParams(Section):
    """Labelled ground and its heights, accumulated in the odometry (world) frame in a window round the robot."""

    cell_m: float = param(0.2, ge=0.05, le=2.0, step=0.05, unit="m",
                          help="Side of a memory cell (x-y, odometry frame).")
    window_m: float = param(24.0, ge=4.0, le=200.0, step=1.0, unit="m",
                            help="Side of the square window of cells kept round the robot; cells leaving it are "
                                 "forgotten (the bound on the memory's size).")
    half_life_s: float = param(60.0, gt=0.0, le=1e6, step=5.0, unit="s",
                               help="Evidence halves every this many seconds of frame time (decay).")
    column_stride: int = param(4, ge=1, le=64, step=1, unit="px",
                               help="Camera pixels used: every row, every k-th column of the organized cloud (far "
                                    "ground is a row or two per cell along the range, many pixels across it).")
    camera_range_m: float = param(8.0, gt=0.0, le=100.0, step=0.5, unit="m",
                                  help="Labelled camera points farther than this from the camera are not used.")
    row_gap_m: float = param(1.5, ge=0.0, le=10.0, step=0.1, unit="m",
                             help="The ground between two neighbouring image rows of a column this far apart or "
                                  "less, with the same label, counts as seen with that label (far ground).")
    lidar_range_m: float = param(12.0, ge=0.0, le=200.0, step=0.5, unit="m",
                                 help="LiDAR points farther than this add no heights (0 = LiDAR unused).")
    cell_cap: float = param(8.0, gt=0.0, le=1e4, step=1.0,
                            help="Most label points one frame adds to one cell (near cells get thousands).")
    min_evidence: float = param(1.5, gt=0.0, le=1e4, step=0.5,
                                help="A cell counts as seen by the camera when its (decayed) label points reach this.")
    mud_share: float = param(0.25, gt=0.0, lt=1.0, step=0.05,
                             help="A seen cell is non-navigable when this share of its label evidence or more is "
                                  "of non-navigable classes.")
    min_height_points: float = param(1.0, gt=0.0, le=1e4, step=0.5,
                                     help="A cell's height is known when its (decayed) 3-D points reach this.")
    obstacle_std_m: float = param(0.1, gt=0.0, le=10.0, step=0.01, unit="m",
                                  help="A cell whose points' heights spread more than this (standard deviation) "
                                       "holds an obstacle (a trunk, a wall).")
    slope_window_cells: int = param(2, ge=1, le=10, step=1,
                                    help="Slope of a cell: plane fitted to the known heights within this many "
                                         "cells of it (2: a 5 x 5 patch).")
    slope_max_deg: float = param(12.0, gt=0.0, le=90.0, step=0.5, unit="deg",
                                 help="Ground steeper than this is not drivable (the trials count 15 deg as high "
                                      "slope).")


class JudgeParams(Section):
    """An LNP judged by the cells of the corridor the robot drives along to reach it."""

    robot_radius_m: float = param(0.33, gt=0.0, le=5.0, step=0.01, unit="m",
                                  help="Half the robot's width plus its corner: the Jackal's 0.508 x 0.43 m "
                                       "footprint has a 0.33 m circumradius.")
    half_width_m: float = param(0.215, gt=0.0, le=5.0, step=0.005, unit="m",
                                help="Half the robot's width (the Jackal's 0.43 m): remembered mud is kept this plus "
                                     "route.mud_margin_m from the robot's centre, so its side stays off the mud.")
    corridor_margin_m: float = param(0.05, ge=0.0, le=5.0, step=0.01, unit="m",
                                     help="The corridor is 2 (robot_radius + this) wide.")
    blind_m: float = param(1.0, ge=0.0, le=10.0, step=0.1, unit="m",
                           help="Cells this near the robot need not have been seen (the camera's nearest ground "
                                "lies about 0.7-1 m ahead); known non-navigable ones still block.")
    unknown_share: float = param(0.15, ge=0.0, le=1.0, step=0.05,
                                 help="A corridor with more than this share of unseen cells is unknown: taken only "
                                      "after turning to look.")
    fov_from_camera: bool = param(
        True, help="The FoV of the look-first rule from the frame's intrinsics and image width (the reference: "
                   "visual.fov_half_azimuth_rad).")


class RouteParams(Section):
    """Cost-to-go over the memory (Dijkstra on the window's cells), the route and the commitment rule."""

    unknown_cost: float = param(0.5, ge=0.0, le=100.0, step=0.1,
                                help="Extra cost per metre over cells the camera has not seen (beyond the window: "
                                     "every metre); 0 = unseen ground is as good as seen grass.")
    mud_margin_m: float = param(0.05, ge=0.0, le=5.0, step=0.05, unit="m",
                                help="Clearance kept between the robot's side and remembered mud: cells whose extent "
                                     "lies within judge.half_width_m + this of a non-navigable cell's extent (edge to "
                                     "edge) are closed to the robot's centre.")
    obstacle_margin_m: float = param(0.12, ge=0.0, le=5.0, step=0.01, unit="m",
                                     help="Cells within robot_radius + this of an obstacle or steep cell are closed.")
    clearance_band_m: float = param(0.5, ge=0.0, le=10.0, step=0.05, unit="m",
                                    help="Beyond the closed cells, a band this wide costs extra (keeps clear).")
    clearance_cost: float = param(1.0, ge=0.0, le=100.0, step=0.1,
                                  help="Extra cost per metre at the closed edge, falling to 0 across the band.")
    lnp_slack_m: float = param(1.0, ge=0.0, le=100.0, step=0.1, unit="m",
                               help="An LNP is taken when reaching the goal by it costs at most this more than the "
                                    "route from the robot; otherwise the route is followed.")
    lookahead_m: float = param(4.0, gt=0.0, le=50.0, step=0.5, unit="m",
                               help="The route's target: the farthest route point this near whose straight "
                                    "corridor from the robot is open.")
    commit_ratio: float = param(0.1, ge=0.0, le=1.0, step=0.01,
                                help="The previous target is kept while it stays open, unless a new one costs this "
                                     "share less (commitment).")
    release_m: float = param(1.5, ge=0.0, le=50.0, step=0.1, unit="m",
                             help="A committed target nearer than this is released (choose afresh).")


class EvidenceParams(Section):
    """The evidence-aware planner: memory, judge, route (off: the reference procedure)."""

    groups: ClassVar[dict[str, bool]] = {"Memory": False, "Judged along the path": False, "Route": False}

    enabled: bool = param(
        False, help="Plan VG-Nav and G-Nav over a metric ground memory (labels for VG, heights for both), judging "
                    "each LNP along its corridor, with a route round what blocks it; off = the reference procedure.")
    memory: MemoryParams = section(MemoryParams, help="The metric ground memory.", group="Memory")
    judge: JudgeParams = section(JudgeParams, help="LNPs judged along their corridor.", group="Judged along the path")
    route: RouteParams = section(RouteParams, help="Cost-to-go, route and commitment.", group="Route")
