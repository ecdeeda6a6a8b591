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
    d_tg = np.array([5 + 5, 5 + math.hypot(10, 5)])
    np.testing.assert_allclose(out.term_dst, d_tg / d_tg.max())
    np.testing.assert_allclose(out.term_dir, [0.0, 1.0])
    np.testing.assert_allclose(out.c_g, 0.6 * d_tg / d_tg.max() + 0.3 * np.array([0.0, 1.0]))


def test_weights_above_one_keep_cost_at_most_one():
    out = planner.goal_cost(_lnps([0.0, 1.0, -2.0]), np.array([-10.0, 0.0]),
                            PlannerParams(k_dst=1.0, k_dir=1.0, k_elv=1.0))
    assert out.c_g.max() <= 1.0 + 1e-12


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


def test_c_v_masks_non_navigable_and_ties_break_on_c_g():
    lnps = _lnps([0.0, 0.3, 0.6], kind="V").with_(c_g=np.array([0.2, 0.5, 0.4]), in_fov=np.ones(3, bool),
                                                  navigable=np.zeros(3, bool))
    out = planner.cost_v(lnps, PlannerParams())
    np.testing.assert_array_equal(out.cost, [1.0, 1.0, 1.0])
    assert planner.select_lnp(out).index == 0        # all masked: the least C_g wins the tie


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
    cfg, lidar = Config(), np.eye(4)                  # rho_g 10 m by default; rho_d 8 m
    goal = np.array([5.0, 0.0])                       # 5 m straight ahead, in the camera's view
    kwargs = dict(by_camera=False, config=cfg, n_grid=None)
    free_6m = _surface(cfg.geometry.rho_g_m - 6.0)    # S_mu_g = rho_g - range: the way is free for 6 m
    free_4m = _surface(cfg.geometry.rho_g_m - 4.0)
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=False, surface=free_6m, **kwargs).kind == "goal"
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=False, surface=free_4m, **kwargs) is None
    assert planner.goal_selection(goal, lidar, 0.0, by_depth=True, surface=free_4m, **kwargs).kind == "goal"
    far = np.array([9.0, 0.0])                        # beyond rho_d: V-Nav's depth cannot vouch for it
    assert planner.goal_selection(far, lidar, 0.0, by_depth=True, surface=free_4m, **kwargs) is None
    near = planner.goal_selection(np.array([0.5, 0.0]), lidar, 0.0, by_depth=False, surface=free_4m, **kwargs)
    assert near.kind == "reached"


def test_goal_from_frame_or_config():
    p = PlannerParams(goal_x_m=1.0, goal_y_m=2.0)
    np.testing.assert_array_equal(planner.resolve_goal(np.array([5.0, 6.0]), p), [5.0, 6.0])
    np.testing.assert_array_equal(planner.resolve_goal(None, p), [1.0, 2.0])
    off = PlannerParams(goal_x_m=1.0, goal_y_m=2.0, use_frame_goal=False)
    np.testing.assert_array_equal(planner.resolve_goal(np.array([5.0, 6.0]), off), [1.0, 2.0])
