"""End to end on synthetic frames: each step of the method, the cache, the fallbacks and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from core.config import Config, with_changes
from core.errors import EngineError, FrameError
from core.frame import Frame
from core.pipeline import Pipeline
from core.synthetic import Scene, make_frame


def _run(frame, **changes):
    return Pipeline(with_changes(Config(), changes)).run(frame)


def _near(azimuths, lo, hi):
    return np.any((azimuths > lo) & (azimuths < hi))


def test_features_block_their_directions(frame):
    r = _run(frame, **{"planner.mode": "G"})
    a = r.g_lnps.azimuth
    assert _near(a, -0.3, 0.3)                      # flat ground ahead is navigable
    assert not _near(a, -0.95, -0.75)               # the wall
    assert not _near(a, 1.0, 1.7)                   # the 30 deg slope (the node's patterns reject it)
    assert set(np.round(r.g_lnps.elevation, 4)) <= {-0.0292, 0.0708}    # the node's two LNP rows
    # The ditch behind: the node fits every return, and the ground seen beyond the ditch (past rho_g = 8 m, 40 m
    # LiDAR) reads as occupied low rows, so it holds LNPs; with returns past rho_g dropped it holds none.
    assert _near(a, 2.9, 3.2) or _near(a, -3.2, -2.9)
    free = _run(frame, **{"planner.mode": "G", "geometry.far_points": "free"})
    assert not _near(free.g_lnps.azimuth, 2.9, 3.2) and not _near(free.g_lnps.azimuth, -3.2, -2.9)


def test_wall_straight_ahead_leaves_no_lnp_ahead():
    r = _run(make_frame(yaw=-0.85), **{"planner.mode": "G"})    # turn to face the wall
    assert not _near(r.g_lnps.azimuth, -0.12, 0.12)
    assert _near(r.g_lnps.azimuth, 0.6, 1.0)        # the open ground beside it remains


def test_slope_ahead_steeper_than_bound_leaves_none_but_gentle_slope_does():
    steep = _run(make_frame(yaw=1.3), **{"planner.mode": "G"})   # face the 30 deg slope
    assert not _near(steep.g_lnps.azimuth, -0.2, 0.2)
    gentle = _run(make_frame(Scene(slope_deg=3.0), yaw=1.3), **{"planner.mode": "G"})
    assert _near(gentle.g_lnps.azimuth, -0.2, 0.2)


def test_mud_ahead_vg_avoids_while_g_drives_on(frame):
    # goal mode aside (see test_goal_mode_heads_into_visible_mud): which LNP each mode picks
    g = _run(frame, **{"planner.mode": "G", "planner.goal_mode": False})
    vg = _run(frame, **{"planner.mode": "VG", "planner.goal_mode": False})
    scene: Scene = frame.meta["scene"]
    assert abs(g.selected.azimuth) < 0.15
    assert scene.labels(*g.selected.xyz_world[:2]) == 1             # G-Nav heads into the mud
    assert vg.vg_lnps.status[vg.selected.index] in ("navigable", "outside-fov")
    assert scene.labels(*vg.selected.xyz_world[:2]) == 0             # VG-Nav's target is on grass
    ahead = np.abs(vg.vg_lnps.azimuth) < 0.15
    assert np.all(vg.vg_lnps.status[ahead] == "non-navigable")
    assert np.all(vg.vg_lnps.cost[ahead] == 1.0)


def test_without_mud_vg_goes_straight(frame_no_mud):
    vg = _run(frame_no_mud, **{"planner.mode": "VG"})
    assert abs(vg.selected.azimuth) < 0.15 and vg.vg_lnps.navigable.all()


def test_k_nav_above_half_prefers_visible_navigable():
    side_goal = make_frame(Scene(mud_ahead=False), goal=(3.0, -8.0))   # the goal lies right, outside the FoV
    half = _run(side_goal, **{"planner.mode": "VG", "planner.k_nav": 0.5, "planner.goal_mode": False})
    high = _run(side_goal, **{"planner.mode": "VG", "planner.k_nav": 0.9, "planner.goal_mode": False})
    assert half.vg_lnps.status[half.selected.index] == "outside-fov"
    lnps = half.vg_lnps
    inside, outside = lnps.in_fov & lnps.navigable, ~lnps.in_fov
    np.testing.assert_allclose(lnps.cost[inside], 0.5 * lnps.c_g[inside])
    np.testing.assert_allclose(lnps.cost[outside], 0.5 * lnps.c_g[outside])
    assert high.vg_lnps.status[high.selected.index] == "navigable"
    np.testing.assert_allclose(high.vg_lnps.cost[high.vg_lnps.in_fov & high.vg_lnps.navigable],
                               0.1 * high.vg_lnps.c_g[high.vg_lnps.in_fov & high.vg_lnps.navigable])


def test_variance_threshold_follows_formula(frame):
    r = _run(frame, **{"geometry.var_km": 0.7, "geometry.var_kv": 0.2})
    var = r.threshold_grid.var.astype(np.float64)
    assert r.v_th == pytest.approx(0.7 * var.mean() + 0.2 * var.var(ddof=1), rel=1e-6)
    np.testing.assert_array_equal(r.free, r.lnp_grid.var > r.v_th)
    assert r.threshold_grid.shape == (8, 64)        # the node's vlp_gp_grid: arange(-pi, pi + 0.02, 0.1)


def test_k_nav_change_recomputes_only_the_planner(frame):
    p = Pipeline(Config())
    first = p.run(frame)
    assert all(first.recomputed.values())
    second = p.run(frame, with_changes(p.config, {"planner.k_nav": 0.8}))
    assert second.recomputed == {**{k: False for k in first.recomputed}, "plan": True}
    toggle = p.run(frame, with_changes(p.config, {"visual.segmenter.navigable_classes": ["grass", "mud"]}))
    assert [k for k, v in toggle.recomputed.items() if v] == ["nav_image", "nav_cloud", "n_sgp", "vg_lnps", "plan"]
    kernel = p.run(frame, with_changes(p.config, {"geometry.kernel.lengthscale_azimuth_rad": 0.12}))
    assert [k for k, v in kernel.recomputed.items() if v] == ["g_sgp", "g_predict", "g_lnps", "vg_lnps", "plan"]


def test_mode_v_climbs_without_geometry_check():
    r = _run(make_frame(Scene(mud_ahead=False), yaw=1.3), **{"planner.mode": "V"})   # facing the steep slope
    assert r.v_lnps is not None and len(r.v_lnps) > 0
    assert r.selected.kind in ("lnp", "goal") and abs(r.selected.azimuth) < 0.55
    g = _run(make_frame(Scene(mud_ahead=False), yaw=1.3), **{"planner.mode": "G"})
    assert abs(g.selected.azimuth) > 0.2            # G-Nav turns away from the slope


def test_goal_mode_and_reached(frame_no_mud):
    near_goal = make_frame(Scene(mud_ahead=False), goal=(3.0, 0.0))
    r = _run(near_goal, **{"planner.mode": "G"})
    assert r.selected.kind == "goal" and r.selected.rho == pytest.approx(3.0, abs=0.01)
    reached = _run(make_frame(Scene(mud_ahead=False), goal=(0.3, 0.0)))
    assert reached.selected.kind == "reached" and (reached.command.v, reached.command.w) == (0.0, 0.0)
    behind_wall = make_frame(yaw=-0.85, goal=(3.7 + 2.0, -4.5))
    # the node fits every return: the terrain seen past the wall makes the free range 8.4 m > the goal's 7.26 m
    assert _run(behind_wall, **{"planner.mode": "G"}).selected.kind == "goal"
    walled = _run(behind_wall, **{"planner.mode": "G", "geometry.far_points": "free"})
    assert walled.selected.kind == "lnp"            # returns past rho_g dropped: the wall hides the goal


def test_goal_mode_heads_into_visible_mud(frame):
    # The node's goal mode does not look: the goal 10 m ahead past the mud strip is nearer than the free range, so
    # VG-Nav heads straight at it; asking the goal's strip to be navigable (the previous reading) picks an LNP.
    node = _run(frame, **{"planner.mode": "VG"})
    assert node.selected.kind == "goal" and node.selected.azimuth == pytest.approx(0.0, abs=1e-9)
    assert np.all(node.vg_lnps.status[np.abs(node.vg_lnps.azimuth) < 0.15] == "non-navigable")
    looking = _run(frame, **{"planner.mode": "VG", "planner.goal_mode_camera_check": True})
    assert looking.selected.kind == "lnp"


def test_no_camera_falls_back_to_g():
    r = _run(make_frame(camera=False), **{"planner.mode": "VG", "planner.goal_mode": False})
    assert r.mode_used == "G" and any("no camera" in w for w in r.warnings)
    assert r.selected.kind == "lnp"


def test_unknown_classes_are_reported(frame):
    r = _run(frame, **{"visual.segmenter.navigable_classes": ["grass", "asphalt"]})
    assert any("asphalt" in w for w in r.warnings)


def test_rgb_segmenter_matches_labels_on_synthetic_colours(frame):
    # the synthetic grass (196, 222, 142) is chosen for the limits tested on their own channels (the correction)
    r = _run(frame, **{"visual.segmenter.method": "rgb_range", "visual.segmenter.close_px": 0,
                       "visual.segmenter.red_blue_swapped": False})
    truth = np.where(frame.labels == 0, 255, 0)[::2, ::2]          # the node's halved image
    valid = np.isfinite(frame.depth)[::2, ::2]
    assert r.nav_image.image.shape == (120, 160)
    assert (r.nav_image.image[valid] == truth[valid]).mean() > 0.98


def test_fewer_points_than_inducing_points():
    pts = np.array([[3.0, y, -0.322] for y in np.linspace(-1, 1, 50)], np.float32)
    r = _run(Frame(pts), **{"planner.mode": "G", "geometry.azimuth_stride": 1})
    assert r.g_gp.num_inducing == 50 and any("inducing" in w for w in r.warnings)


def test_bad_frames():
    with pytest.raises(FrameError, match="no finite points"):
        _run(Frame(np.full((10, 3), np.nan, np.float32)))
    with pytest.raises(EngineError, match="rho_g"):
        _run(Frame(np.array([[30.0, 0.0, 0.0]], np.float32)), **{"geometry.far_points": "free"})
    with pytest.raises(FrameError, match="differs"):
        Frame(np.zeros((3, 3)), camera_points=np.zeros((4, 5, 3)), labels=np.zeros((4, 6)), class_names=["a"])


def test_the_summaries_elbo_and_the_dense_kuu_inverse_are_formed_when_first_read(frame):
    """A frame's run leaves the SGPs' ELBO to its first reader, and the N-SGP (dense, mean only) never forms Kuu^-1;
    what a reader then gets is the ELBO of a fresh fit of the same data, and Kuu^-1 is the inverse of Kuu."""
    import torch

    from core import geometry
    from core.sgp import bound

    result = _run(frame, **{"planner.mode": "VG"})
    for summary in (result.g_gp, result.n_gp):
        assert "elbo" not in vars(summary)
    n_gp = result.n_gp.gp
    assert n_gp.factorization == "dense" and "kuu_inv" not in vars(n_gp._posterior.factors)
    vis = result.config.visual
    again = geometry.fit_sgp(vis.n_kernel, result.camera.n_inputs, result.nav_values, num_inducing=vis.n_num_inducing,
                             inducing=vis.n_inducing, engine=result.config.engine)
    assert result.n_gp.elbo == pytest.approx(again.elbo(), rel=1e-12)          # computed now, same value
    assert np.isfinite(result.g_gp.elbo)
    factors = n_gp._posterior.factors
    kuu = factors.L @ factors.L.T                                               # Kuu, from its factor
    assert torch.allclose(factors.kuu_inv @ kuu, torch.eye(len(kuu), dtype=kuu.dtype), atol=1e-6)
    terms = n_gp.elbo_terms()
    trace_q = float((torch.linalg.inv(kuu) * n_gp._posterior.stats.kuf_kfu).sum())   # tr(Kuu^-1 C) by an inverse
    want = -0.5 * (float(n_gp._posterior.stats.trace_kff) - trace_q) / float(factors.noise)
    assert terms["trace"] == pytest.approx(want, rel=1e-6)
    assert bound.Factors(L_diag=factors.L_diag, L_sigma_diag=factors.L_sigma_diag, w=factors.w,
                         noise=factors.noise, inverse=factors.kuu_inv).kuu_inv is factors.kuu_inv
