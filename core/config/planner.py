"""LNP selection (paper II-C, II-D): costs C_g, C_v, C_vg, the mode, the goal and goal mode."""

from __future__ import annotations

from typing import Literal

from ._fields import Section, param


def c_vg_rule(k_nav: float | None = None) -> str:
    """The VG-LNP cost C_vg of the paper (II-D) in words: with the symbol k_nav, or with `k_nav`'s numbers."""
    own, other = ("(1 - k_nav)", "k_nav") if k_nav is None else (f"{1 - k_nav:.2f}", f"{k_nav:.2f}")
    return f"C_vg = {own} C_g if navigable, 1 if non-navigable, {other} C_g outside the FoV"


class PlannerParams(Section):
    """Which LNP wins."""

    mode: Literal["VG", "G", "V"] = param(
        "VG", ros1="gmtry_nav_mode",
        help="G-Nav: geometry only (C_g over G-LNPs); V-Nav: camera only (C_v over V-LNPs, no geometric "
             "check); VG-Nav: the joint model (C_vg over G-LNPs judged by the N-SGP).")
    k_dst: float = param(0.99, ge=0.0, le=10.0, step=0.01, ros1="k_dst",
                         help="k_dst, weight of the distance term d_tg in C_g (distance_term says which).")
    distance_term: Literal["subgoal_to_goal", "rho_plus_distance"] = param(
        "subgoal_to_goal",
        help="d_tg of C_g: subgoal_to_goal = |goal - LNP| in the world, x and y, as the node (its sub-goal at "
             "sb_gl_dst along the LNP; default); rho_plus_distance = rho_i + |goal - LNP|, the paper's d_tg (the "
             "previous reading). Both are divided by their max over the LNPs.")
    planar_pose: bool = param(
        True, help="Place LNPs in the world and the goal in the robot's view with the robot's x, y and yaw alone, "
                   "as the node's 2-D transform (default); off = the full pose (roll, pitch, the LiDAR's mount; "
                   "the previous reading). Same on level ground.")
    k_dir: float = param(0.0, ge=0.0, le=10.0, step=0.01, ros1="k_dir",
                         help="k_dir, weight of the heading term |a_i| in C_g (prefer straight ahead).")
    k_elv: float = param(0.0, ge=0.0, le=10.0, step=0.01,
                         help="k_elv, weight of the elevation term |b_i| in C_g (prefer level LNPs).")
    k_nav: float = param(
        0.5, ge=0.5, le=0.99, step=0.01, ros1="k_nav",
        help=f"k_nav, preference for visually navigable LNPs over LNPs outside the camera FoV: {c_vg_rule()}; "
             "0.5 = no preference.")
    scale_by_weight_sum: bool = param(
        False, help="Divide C_g by k_dst + k_dir + k_elv when that sum exceeds 1, so that C_g <= 1 and the mask "
                    "value 1 stays the largest cost (the previous reading); off = the node, which does not "
                    "(default; with the node's weights, 0.99 + 0, the same).")
    tie_break: Literal["first", "c_g"] = param(
        "first", help="Between LNPs of equal cost: first = the first in azimuth order from -pi, as the node's "
                      "argmin (default); c_g = the one of least C_g, then the first (the previous reading).")
    normalisation: Literal["max", "minmax"] = param(
        "max", help="Each C_g term is scaled to [0, 1] over the LNP set: divided by its max (reference) or "
                    "min-max; the mask value 1 stays the largest cost.")
    goal_x_m: float = param(12.0, ge=-1e5, le=1e5, step=0.5, unit="m", ros1="gl_x",
                            help="Goal x in the world frame (used when the frame carries no goal).")
    goal_y_m: float = param(6.0, ge=-1e5, le=1e5, step=0.5, unit="m", ros1="gl_y",
                            help="Goal y in the world frame (used when the frame carries no goal).")
    use_frame_goal: bool = param(True, help="Prefer the goal stored in the frame (sim, sidecar) over goal_x/y.")
    goal_mode: bool = param(
        True, help="Goal mode: when the goal is nearer than the free range the G-SGP predicts in its "
                   "direction (rho_g - the G-SGP mean at elevation 0), head straight to it.")
    goal_mode_camera_check: bool = param(
        False, help="In VG-Nav goal mode also asks the goal's azimuth strip to be visually navigable: off = the node, "
                    "which does not look (default); on = the previous reading.")
    goal_mode_needs_lnp: bool = param(
        True, help="Goal mode is tried only when at least one G-LNP exists, as in the node (it returns before its "
                   "goal test when it finds none, so the robot keeps its last sub-goal; here it stops; default); off "
                   "= tried on every plan (the previous reading).")
    goal_free_range: Literal["gsgp", "surface_grid"] = param(
        "gsgp", help="The free range in the goal's direction: gsgp = the G-SGP predicted there, as the node "
                     "(default); surface_grid = interpolated on the display grid S_mu_g (the previous reading).")
    goal_tolerance_m: float = param(0.8, ge=0.0, le=100.0, step=0.1, unit="m",
                                    help="The goal counts as reached within this distance (reference 0.8).")
