"""LNP selection and motion (paper II-C, II-D): C_g, C_v, C_vg, the goal, goal mode, argmin, the motion law.

C_g(g_i) = k_dst d_tg + k_dir |a_i| + k_elv |b_i| with d_tg = |goal - g_i^W| (world x, y; the node's sub-goal
distance) or rho_i + |goal - g_i^W| (the paper's), each term normalised over the LNP set to [0, 1] (divided by its
max as the reference, or min-max); optionally divided by the weights' sum when it exceeds 1
(planner.scale_by_weight_sum), so that the mask value 1 stays the largest cost.
C_v = C_g if navigable else 1. C_vg: see `core.config.c_vg_rule`, the help of planner.k_nav; a VG-LNP's case is
its `cost_case` (the node also costs a score at its threshold 0). The selected LNP minimises the mode's cost
(ties: the first, as the node's argmin, or the least C_g). Goal mode heads straight to the goal when the way to it
is clear, as the mode judges it (`core.modes`). Motion: v = k_a rho* - k_b |a*|, w = k_c a*, clipped to the
robot's limits.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from . import visual
from .config import Config, MotionParams, PlannerParams
from .grids import GridPrediction
from .lnp import Command, LNPSet, Selection
from .transforms import apply, planar


def _normalise(values: np.ndarray, how: str) -> np.ndarray:
    if values.size == 0:
        return values
    if how == "minmax":
        span = values.max() - values.min()
        return (values - values.min()) / span if span > 0 else np.zeros_like(values)
    top = values.max()
    return values / top if top > 0 else np.zeros_like(values)


def goal_cost(lnps: LNPSet, goal_xy: np.ndarray, params: PlannerParams, *,
              T_world_lidar: np.ndarray | None = None) -> LNPSet:
    """Fill C_g and its normalised terms for every LNP; `goal_xy` is the world goal (m), `T_world_lidar` places the
    LNPs in the world for the distance term (default: their own xyz_world; the planner's `plan_transform`)."""
    world = lnps.xyz_world if T_world_lidar is None else apply(T_world_lidar, lnps.xyz_lidar)
    d_tg = np.hypot(*(goal_xy[:, None] - world[:, :2].T))
    if params.distance_term == "rho_plus_distance":
        d_tg = lnps.rho + d_tg
    term_dst = _normalise(d_tg, params.normalisation)
    term_dir = _normalise(np.abs(lnps.azimuth), params.normalisation)
    term_elv = _normalise(np.abs(lnps.elevation), params.normalisation)
    weights = params.k_dst + params.k_dir + params.k_elv
    scale = max(1.0, weights) if params.scale_by_weight_sum else 1.0
    c_g = (params.k_dst * term_dst + params.k_dir * term_dir + params.k_elv * term_elv) / scale
    return lnps.with_(term_dst=term_dst, term_dir=term_dir, term_elv=term_elv, c_g=c_g, cost=c_g)


def plan_transform(pose: np.ndarray, T_base_lidar: np.ndarray, params: PlannerParams) -> np.ndarray:
    """World <- LiDAR as the planner uses it: with planar_pose the robot's x, y and yaw alone (the node's 2-D
    transform, z and tilt dropped), else the full pose."""
    return (planar(pose) if params.planar_pose else pose) @ T_base_lidar


def cost_g(lnps: LNPSet, params: PlannerParams) -> LNPSet:
    """G-LNPs: the cost is C_g itself."""
    return lnps.with_(cost=lnps.c_g)


def cost_v(lnps: LNPSet, params: PlannerParams) -> LNPSet:
    """V-LNPs: C_v = C_g if navigable, else 1."""
    return lnps.with_(cost=np.where(lnps.navigable, lnps.c_g, 1.0))


def cost_vg(lnps: LNPSet, params: PlannerParams) -> LNPSet:
    """VG-LNPs costed with C_vg by their cost_case, the rule `core.config.c_vg_rule` states (the help of
    planner.k_nav); an 'undecided' case (the node's score at its threshold) costs 0."""
    case = lnps.cost_case
    cost = np.select([case == "outside-fov", case == "navigable", case == "undecided"],
                     [params.k_nav * lnps.c_g, (1.0 - params.k_nav) * lnps.c_g, np.zeros(len(lnps))], 1.0)
    return lnps.with_(cost=cost)


def select_lnp(lnps: LNPSet, *, tie_break: str = "first") -> Selection:
    """The LNP of least cost (ties: the first by index, or with tie_break "c_g" the least C_g, then the first), or
    kind 'none' for an empty set."""
    if len(lnps) == 0:
        return Selection("none", None, 0.0, 0.0, 0.0, np.full(3, np.nan), math.inf, "no LNP in any direction")
    keys = (np.arange(len(lnps)), lnps.c_g, lnps.cost) if tie_break == "c_g" else (np.arange(len(lnps)), lnps.cost)
    i = int(np.lexsort(keys)[0])
    status = lnps.status[i] if lnps.kind != "G" else "geometric"
    return Selection("lnp", i, float(lnps.azimuth[i]), float(lnps.elevation[i]), float(lnps.rho[i]),
                     lnps.xyz_world[i].copy(), float(lnps.cost[i]),
                     f"least {'C_g' if lnps.kind == 'G' else 'C_' + lnps.kind.lower()} of {len(lnps)} "
                     f"{lnps.kind}-LNPs ({status})")


def goal_in_lidar(goal_xy: np.ndarray, T_world_lidar: np.ndarray) -> tuple[float, float]:
    """Azimuth (rad) and horizontal distance (m) of the world goal seen from the LiDAR."""
    local = np.linalg.inv(T_world_lidar) @ np.array([goal_xy[0], goal_xy[1], T_world_lidar[2, 3], 1.0])
    return float(math.atan2(local[1], local[0])), float(math.hypot(local[0], local[1]))


def resolve_goal(frame_goal: np.ndarray | None, params: PlannerParams) -> np.ndarray:
    """The world goal (x, y) in m: the frame's own when it carries one and `use_frame_goal`, else goal_x/y."""
    if params.use_frame_goal and frame_goal is not None:
        return np.asarray(frame_goal, float)
    return np.array([params.goal_x_m, params.goal_y_m])


def goal_selection(goal_xy: np.ndarray, T_world_lidar: np.ndarray, height_m: float, *, by_depth: bool,
                   by_camera: bool, config: Config, g_mean_at: Callable[[float, float], float],
                   n_grid: GridPrediction | None, lnp_count: int) -> Selection | None:
    """'reached' within the goal tolerance, 'goal' in goal mode when the way is clear, else None (pick an LNP).

    The way is clear when the goal is nearer than the free range the G-SGP predicts in its direction
    (rho_g - g_mean_at(a_goal, 0)), or `by_depth`, in the camera's view and nearer than rho_d; with `by_camera` and
    planner.goal_mode_camera_check the goal's azimuth strip must also be visually navigable. With
    planner.goal_mode_needs_lnp goal mode waits for `lnp_count` > 0, as the node. `T_world_lidar` (the planner's
    `plan_transform`) gives the goal's azimuth (rad) and distance (m); `height_m` is the world z of the goal (m),
    `n_grid` the N-SGP mean (None without one).
    """
    p, vis = config.planner, config.visual
    a_goal, d_goal = goal_in_lidar(goal_xy, T_world_lidar)
    goal_world = np.array([goal_xy[0], goal_xy[1], height_m])
    if d_goal <= p.goal_tolerance_m:
        return Selection("reached", None, a_goal, 0.0, d_goal, goal_world, 0.0,
                         f"goal within {p.goal_tolerance_m} m")
    if not p.goal_mode or (p.goal_mode_needs_lnp and lnp_count == 0):
        return None
    in_fov = abs(a_goal) < vis.fov_half_azimuth_rad
    if by_depth:
        clear = in_fov and d_goal <= vis.rho_d_m
        reason = "goal in view, nearer than rho_d"
    else:
        free_range = config.geometry.rho_g_m - g_mean_at(a_goal, 0.0)
        clear = d_goal < free_range
        reason = f"goal nearer ({d_goal:.2f} m) than the free range {free_range:.2f} m in its direction"
    if clear and by_camera and p.goal_mode_camera_check and in_fov and n_grid is not None:
        rows = visual.strip_navigability(np.array([a_goal]), n_grid, vis.nav_threshold,
                                         config.geometry.lnp_grid.azimuth_step_rad)
        clear = bool(rows[0] > vis.nav_rows_threshold)
        reason += ", visually navigable"
    if not clear:
        return None
    return Selection("goal", None, a_goal, 0.0, d_goal, goal_world, 0.0, reason)


def motion_command(rho: float, azimuth: float, params: MotionParams, *,
                   max_linear_speed: float | None = None) -> Command:
    """(v, w) from the paper's law v = k_a rho - k_b |a|, w = k_c a, clipped to the limits (m/s, rad/s); v = 0
    while |a| exceeds motion.turn_in_place_rad.

    `max_linear_speed` overrides the config's upper limit (the simulator's robot runs at 1.0 m/s).
    """
    v = params.k_a * rho - params.k_b * abs(azimuth) if abs(azimuth) <= params.turn_in_place_rad else 0.0
    w = params.k_c * azimuth
    v_max = params.max_linear_speed if max_linear_speed is None else max_linear_speed
    v_min = max(0.0, params.min_linear_speed) if params.forward_only else params.min_linear_speed
    v_c = min(max(v, v_min), v_max)
    w_c = min(max(w, params.min_angular_speed), params.max_angular_speed)
    return Command(v=float(v_c), w=float(w_c), clipped=bool(v_c != v or w_c != w))


def stop() -> Command:
    """The zero command."""
    return Command(0.0, 0.0)
