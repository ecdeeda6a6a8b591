"""Costs, selection and the motion law against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core import planner
from core.config import Config, MotionParams, PlannerParams
from core.lnp import make_lnps


def _lnps(azimuths, kind="G", rho=5.0):
    a = np.asarray(azimuths, float)
    return make_lnps(kind, a, np.zeros_like(a), np.full_like(a, rho), np.eye(4))


def test_goal_cost_matches_hand_computation():
    lnps = _lnps([0.0, math.pi / 2])          # LNPs at (5, 0) and (0, 5)
    goal = np.array([10.0, 0.0])
    p = PlannerParams(k_dst=0.6, k_dir=0.3, k_elv=0.0)
    out = planner.goal_cost(lnps, goal, p)
    d_tg = np.array([5.0, math.hypot(10, 5)])                   # the node: the sub-goal's distance to the goal
    np.testing.assert_allclose(out.term_dst, d_tg / d_tg.max())
    np.testing.assert_allclose(out.term_dir, [0.0, 1.0])
    np.testing.assert_allclose(out.c_g, 0.6 * d_tg / d_tg.max() + 0.3 * np.array([0.0, 1.0]))
    paper = planner.goal_cost(lnps, goal, PlannerParams(k_dst=0.6, k_dir=0.3, distance_term="rho_plus_distance"))
    d_paper = np.array([5 + 5, 5 + math.hypot(10, 5)])           # the paper's d_tg = rho + |goal - LNP|
    np.testing.assert_allclose(paper.term_dst, d_paper / d_paper.max())


def test_distance_term_ranks_lnps_of_one_range_alike_but_not_of_two():
    # rho + d over its max vs d over its max: the same order while rho is one value, not when it differs
    lnps = make_lnps("G", np.array([0.0, 0.3]), np.zeros(2), np.array([2.0, 6.0]), np.eye(4))
    goal = np.array([6.0, 0.0])
    node = planner.goal_cost(lnps, goal, PlannerParams(k_dst=1.0))
    paper = planner.goal_cost(lnps, goal, PlannerParams(k_dst=1.0, distance_term="rho_plus_distance"))
    d = np.hypot(*(goal[:, None] - lnps.xyz_world[:, :2].T))      # 4.0 m and 1.79 m
    np.testing.assert_allclose(node.c_g, d / d.max())
    np.testing.assert_allclose(paper.c_g, (lnps.rho + d) / (lnps.rho + d).max())
    assert planner.select_lnp(node).index == 1 and planner.select_lnp(paper).index == 0


def test_planar_pose_places_lnps_by_position_and_yaw_alone():
    from core.transforms import jackal_base_to_lidar, make_transform, rpy_matrix
    pose = make_transform(rpy_matrix(0.0, 0.2, 0.5), (1.0, 2.0, 0.3))   # pitched 0.2 rad, yaw 0.5 rad
    lnps = _lnps([0.0])                                                   # 5 m ahead of the LiDAR
    T = planner.plan_transform(pose, jackal_base_to_lidar(), PlannerParams())
    goal = np.array([1.0 + 5 * math.cos(0.5), 2.0 + 5 * math.sin(0.5)])  # where the 2-D transform puts it
    np.testing.assert_allclose(apply_xy(T, lnps), goal, atol=1e-12)
    full = planner.plan_transform(pose, jackal_base_to_lidar(), PlannerParams(planar_pose=False))
    # the full pose puts it 5 cos 0.2 + 0.322 sin 0.2 = 4.964 m ahead (LiDAR 0.322 m above the base): 3.6 cm short
    assert np.hypot(*(apply_xy(full, lnps) - goal)) == pytest.approx(5 - 5 * math.cos(0.2) - 0.322 * math.sin(0.2),
                                                                      abs=1e-9)


def apply_xy(T, lnps):
    from core.transforms import apply
    return apply(T, lnps.xyz_lidar)[0, :2]


def test_weights_above_one_keep_cost_at_most_one_only_when_scaled():
    lnps, goal = _lnps([0.0, 1.0, -2.0]), np.array([-10.0, 0.0])
    scaled = planner.goal_cost(lnps, goal, PlannerParams(k_dst=1.0, k_dir=1.0, k_elv=1.0, scale_by_weight_sum=True))
    assert scaled.c_g.max() <= 1.0 + 1e-12
    node = planner.goal_cost(lnps, goal, PlannerParams(k_dst=1.0, k_dir=1.0, k_elv=1.0))
    np.testing.assert_allclose(node.c_g, 3 * scaled.c_g)                  # the node: k_dst d + k_dir dir as is


def test_minmax_normalisation():
    out = planner.goal_cost(_lnps([0.0, 0.5, 1.0]), np.array([10.0, 0.0]),
                            PlannerParams(k_dst=0.0, k_dir=1.0, normalisation="minmax"))
    np.testing.assert_allclose(out.term_dir, [0.0, 0.5, 1.0])


def _vg_set(c_g, in_fov, navigable):
    lnps = _lnps(np.linspace(-1, 1, len(c_g)), kind="VG")
    return lnps.with_(c_g=np.asarray(c_g, float), cost=np.asarray(c_g, float), in_fov=np.asarray(in_fov),
                      navigable=np.asarray(navigable))


def test_k_nav_half_makes_navigable_and_outside_fov_equal():
    lnps = _vg_set([0.4, 0.4, 0.1], in_fov=[True, False, True], navigable=[True, True, False])
    out = planner.cost_vg(lnps, PlannerParams(k_nav=0.5))
    assert out.cost[0] == pytest.approx(out.cost[1]) == pytest.approx(0.2)
    assert out.cost[2] == 1.0


def test_k_nav_above_half_prefers_navigable():
    lnps = _vg_set([0.45, 0.40], in_fov=[True, False], navigable=[True, True])
    assert planner.select_lnp(planner.cost_vg(lnps, PlannerParams(k_nav=0.5))).index == 1
    chosen = planner.select_lnp(planner.cost_vg(lnps, PlannerParams(k_nav=0.7)))
    assert chosen.index == 0 and chosen.cost == pytest.approx(0.3 * 0.45)


def test_c_v_masks_non_navigable_and_ties_break_first_or_on_c_g():
    lnps = _lnps([0.0, 0.3, 0.6], kind="V").with_(c_g=np.array([0.5, 0.2, 0.4]), in_fov=np.ones(3, bool),
                                                  navigable=np.zeros(3, bool))
    out = planner.cost_v(lnps, PlannerParams())
    np.testing.assert_array_equal(out.cost, [1.0, 1.0, 1.0])
    assert planner.select_lnp(out).index == 0                     # the node's argmin: the first of the tie
    assert planner.select_lnp(out, tie_break="c_g").index == 1    # the least C_g wins the tie


def test_c_vg_cases_the_node_makes_of_scores_at_38_and_at_the_threshold():
    # in-FoV strips scored 38 (all rows navigable), 16.5 (= the threshold), 20 and 10; then one outside the FoV
    from core import visual
    from core.config import VisualParams
    lnps = _lnps([-0.3, -0.1, 0.1, 0.3, 1.0], kind="G").with_(c_g=np.array([0.2, 0.6, 0.4, 0.3, 0.8]))
    score = np.array([38.0, 16.5, 20.0, 10.0, np.nan])
    p = PlannerParams(k_nav=0.7)
    node = planner.cost_vg(visual.judge_lnps(lnps, nav_score=score, params=VisualParams(), point_test=False), p)
    assert list(node.costed_as) == ["outside-fov", "undecided", "navigable", "non-navigable", "outside-fov"]
    np.testing.assert_allclose(node.cost, [0.7 * 0.2, 0.0, 0.3 * 0.4, 1.0, 0.7 * 0.8])
    assert planner.select_lnp(node).index == 1                    # the score at the threshold costs 0 and wins
    fixed = VisualParams(full_strip_as_outside_fov=False, score_at_threshold="non_navigable")
    corrected = planner.cost_vg(visual.judge_lnps(lnps, nav_score=score, params=fixed, point_test=False), p)
    np.testing.assert_allclose(corrected.cost, [0.3 * 0.2, 1.0, 0.3 * 0.4, 1.0, 0.7 * 0.8])
    assert node.navigable.tolist() == [True, False, True, False, True] == corrected.navigable.tolist()


def test_empty_set_selects_none():
    empty = _lnps([])
    assert planner.select_lnp(empty).kind == "none"


def test_motion_law_and_limits():
    m = MotionParams(k_a=0.2, k_b=0.1, k_c=0.5, max_linear_speed=2.0)
    cmd = planner.motion_command(5.0, 0.4, m)
    assert (cmd.v, cmd.w, cmd.clipped) == (pytest.approx(0.2 * 5 - 0.1 * 0.4), pytest.approx(0.2), False)
    fast = planner.motion_command(50.0, 3.0, Config().motion)
    assert (fast.v, fast.w, fast.clipped) == (0.8, 1.0, True)
    assert planner.motion_command(50.0, 0.0, Config().motion, max_linear_speed=1.0).v == 1.0
    back = planner.motion_command(1.0, 3.0, MotionParams(k_b=1.0))
    assert back.v == 0.0                               # forward only


def test_goal_in_lidar_frame():
    from core.transforms import pose_2d
    a, d = planner.goal_in_lidar(np.array([0.0, 5.0]), pose_2d(0.0, 0.0, math.pi / 2))
    assert a == pytest.approx(0.0, abs=1e-12) and d == pytest.approx(5.0)


def _surface(mean_m):
    from core.grids import GridPrediction
    azimuth = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    elevation = np.array([-0.2, 0.0, 0.2])
    return GridPrediction(azimuth, elevation, np.full((3, 64), mean_m), None)


def test_goal_mode_clear_by_free_range_or_by_depth():
    cfg, lidar = Config(), np.eye(4)                  # rho_g 8 m by default; rho_d 8 m
    goal = np.array([5.0, 0.0])                       # 5 m straight ahead, in the camera's view
    kwargs = dict(by_camera=False, config=cfg, n_grid=None, lnp_count=1)
    free_6m = _surface(cfg.geometry.rho_g_m - 6.0).mean_at    # S_mu_g = rho_g - range: the way is free for 6 m
    free_4m = _surface(cfg.geometry.rho_g_m - 4.0).mean_at
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=False, g_mean_at=free_6m, **kwargs).kind == "goal"
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=False, g_mean_at=free_4m, **kwargs) is None
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=True, g_mean_at=free_4m, **kwargs).kind == "goal"
    far = np.array([9.0, 0.0])                        # beyond rho_d: V-Nav's depth cannot vouch for it
    assert planner.goal_selection(far, lidar, 0.0, by_depth=True, g_mean_at=free_4m, **kwargs) is None
    near = planner.goal_selection(np.array([0.5, 0.0]), lidar, 0.0, by_depth=False, g_mean_at=free_4m, **kwargs)
    assert near.kind == "reached"


def test_goal_mode_as_the_node_waits_for_an_lnp_and_does_not_look():
    from core.config import with_changes
    from core.grids import GridPrediction
    goal, lidar = np.array([5.0, 0.0]), np.eye(4)
    free_6m = _surface(Config().geometry.rho_g_m - 6.0).mean_at
    mud = GridPrediction(np.linspace(-0.47, 0.45, 47), np.linspace(-0.37, 0.37, 38), np.zeros((38, 47)), None)
    node = dict(by_depth=False, by_camera=True, config=Config(), g_mean_at=free_6m, n_grid=mud)
    assert planner.goal_selection(goal, lidar, 0.0, lnp_count=1, **node).kind == "goal"   # N-SGP says mud: no look
    assert planner.goal_selection(goal, lidar, 0.0, lnp_count=0, **node) is None          # no G-LNP: no goal mode
    assert planner.goal_selection(np.array([0.5, 0.0]), lidar, 0.0, lnp_count=0, **node).kind == "reached"
    looks = with_changes(Config(), {"planner.goal_mode_camera_check": True, "planner.goal_mode_needs_lnp": False})
    previous = dict(node, config=looks)
    assert planner.goal_selection(goal, lidar, 0.0, lnp_count=0, **previous) is None      # the strip is not navigable
    grass = GridPrediction(mud.azimuth, mud.elevation, np.full((38, 47), 255.0), None)
    assert planner.goal_selection(goal, lidar, 0.0, lnp_count=0, **dict(previous, n_grid=grass)).kind == "goal"


def test_goal_from_frame_or_config():
    p = PlannerParams(goal_x_m=1.0, goal_y_m=2.0)
    np.testing.assert_array_equal(planner.resolve_goal(np.array([5.0, 6.0]), p), [5.0, 6.0])
    np.testing.assert_array_equal(planner.resolve_goal(None, p), [1.0, 2.0])
    off = PlannerParams(goal_x_m=1.0, goal_y_m=2.0, use_frame_goal=False)
    np.testing.assert_array_equal(planner.resolve_goal(np.array([5.0, 6.0]), off), [1.0, 2.0])
