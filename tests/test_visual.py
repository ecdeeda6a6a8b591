"""Visual side on hand-built grids: V-LNP candidates (paper: every certain cell inside the safe elevations)."""

from __future__ import annotations

import numpy as np

from core import visual
from core.config import Config, with_changes
from core.grids import GridPrediction


def _grids() -> tuple[GridPrediction, GridPrediction]:
    azimuth = np.array([-0.2, 0.0, 0.2])
    elevation = np.array([-0.3, -0.05, 0.0, 0.05, 0.3])       # rows 1..3 inside the default safe band
    rng = np.array([[1.0, 1.0, 1.0],          # below b_min_s
                    [6.0, 6.0, 6.0],
                    [7.0, 9.5, 7.0],          # 9.5 m: beyond rho_d (8 m), not certain
                    [7.5, 7.5, 7.5],
                    [2.0, 2.0, 2.0]])         # above b_max_s
    var = np.full_like(rng, 0.01)
    var[3, 2] = 1.0                           # uncertain
    nav = np.full_like(rng, 255.0)
    nav[1, 0] = 0.0                           # mud at the near cell of the left column
    return (GridPrediction(azimuth, elevation, 10.0 - rng, var), GridPrediction(azimuth, elevation, nav, None))


def _v_lnps(candidates: str):
    cfg = with_changes(Config(), {"visual.v_lnp_candidates": candidates})
    d_grid, n_grid = _grids()
    # the hand-built rows assume the defaults: safe band about +-0.05 rad, rho_v 10 m, rho_d 8 m, FoV < 1.5 rad
    assert cfg.geometry.b_min_s_rad < -0.05 < 0.05 < cfg.geometry.b_max_s_rad
    assert (cfg.visual.rho_v_m, cfg.visual.rho_d_m) == (10.0, 8.0) and cfg.visual.fov_half_azimuth_rad < 1.5
    return visual.find_v_lnps(d_grid, n_grid, azimuths=np.array([-0.2, 0.0, 0.2, 1.5]), geometry=cfg.geometry,
                              params=cfg.visual, T_world_lidar=np.eye(4))


def test_v_lnps_are_every_certain_safe_cell():
    lnps = _v_lnps("cells")
    cells = sorted(zip(np.round(lnps.azimuth, 3), np.round(lnps.elevation, 3), np.round(lnps.rho, 3), strict=True))
    # 1.5 rad lies outside the FoV; rows -0.3 and 0.3 outside the safe band; (0.0, 0.0) beyond rho_d;
    # (0.2, 0.05) uncertain
    assert cells == [(-0.2, -0.05, 6.0), (-0.2, 0.0, 7.0), (-0.2, 0.05, 7.5), (0.0, -0.05, 6.0), (0.0, 0.05, 7.5),
                     (0.2, -0.05, 6.0), (0.2, 0.0, 7.0)]
    near_left = np.flatnonzero((np.round(lnps.azimuth, 3) == -0.2) & (np.round(lnps.rho, 3) == 6.0))
    assert not lnps.navigable[near_left].any() and lnps.navigable.sum() == len(lnps) - 1


def test_v_lnps_farthest_keeps_one_per_column():
    lnps = _v_lnps("farthest")
    assert np.round(lnps.azimuth, 3).tolist() == [-0.2, 0.0, 0.2]
    assert np.round(lnps.rho, 3).tolist() == [7.5, 7.5, 7.0]
    assert lnps.navigable.all()                 # the mud cell is nearer than each column's farthest



def test_camera_support_is_the_angle_to_the_nearest_input_by_hand():
    inputs = np.array([[0.0, 0.0], [0.1, 0.0]])
    azimuth, elevation = np.array([-0.1, 0.0, 0.05, 0.3, 0.5]), np.array([0.0, 0.04])
    support = visual.camera_support(inputs, azimuth, elevation)
    flat = np.array([0.1, 0.0, 0.05, 0.2, np.inf])           # 0.5 rad lies 0.4 rad away: past the search's 0.25
    assert support.distance.shape == (2, 5)
    assert np.allclose(support.distance[0], flat)
    assert np.allclose(support.distance[1, :4], np.hypot(flat[:4], 0.04)) and np.isinf(support.distance[1, 4])
    assert support.supported(0.05).tolist() == [[False, True, True, False, False], [False, True, False, False, False]]
    assert not visual.camera_support(np.zeros((0, 2)), azimuth, elevation).supported(1.0).any()


def test_strip_rows_average_the_true_cells_of_each_strips_columns():
    cells = np.array([[1, 1, 0, 1], [1, 0, 0, 1], [0, 0, 0, 1]], bool)                 # per column: 2, 1, 0, 3
    columns = np.array([[0, 2], [1, 3], [3, 4], [2, 2]])                                 # [first, stop)
    rows = visual.strip_rows(columns, cells)
    assert rows[:3].tolist() == [1.5, 0.5, 3.0] and np.isnan(rows[3])                  # an empty strip: NaN


def test_vg_strips_count_their_camera_supported_rows():
    from core.pipeline import Pipeline
    from core.synthetic import make_frame

    frame = make_frame()
    near = with_changes(Config(), {"visual.cloud_r_max_m": 4.0})
    full, cut = Pipeline(Config()).run(frame), Pipeline(near).run(frame)
    for result in (full, cut):
        lnps, rows = result.vg_lnps, result.n_grid.shape[0]
        fov = lnps.in_fov
        assert fov.any() and (~fov).any()
        assert np.isnan(lnps.supported_rows[~fov]).all() and np.isnan(lnps.supported_nav_rows[~fov]).all()
        assert (lnps.supported_rows[fov] > 0).all() and (lnps.supported_rows[fov] < rows).all()   # sky: no data
        assert (lnps.supported_nav_rows[fov] <= np.minimum(lnps.supported_rows, lnps.nav_score)[fov] + 1e-9).all()
    cam = full.camera                       # the support's points: every valid one, the N-SGP's inputs among them
    assert cam.support_inputs.shape == (cam.n_valid, 2) and cam.n_inputs.shape[0] < cam.n_valid
    assert np.array_equal(cam.support_inputs[::full.config.visual.cloud_stride], cam.n_inputs)
    # no camera point beyond 4 m: the rows of the far ground lose their support in every strip
    assert (cut.vg_lnps.supported_rows[cut.vg_lnps.in_fov] < full.vg_lnps.supported_rows[full.vg_lnps.in_fov]).all()
    assert cut.n_support.supported(0.03).sum() < full.n_support.supported(0.03).sum()


def test_the_support_is_searched_only_when_read_and_gives_the_eager_counts():
    """The frame's run leaves the nearest-point search to the first reader (scene, trace, click details); what
    that reader gets is the support of every valid camera point and the strips' counts made of it."""
    from core.pipeline import Pipeline
    from core.synthetic import make_frame

    result = Pipeline(Config()).run(make_frame())
    support, lnps, vis = result.n_support, result.vg_lnps, result.config.visual
    assert "distance" not in vars(support) and "counts" not in vars(lnps.strip_support)   # nothing searched yet
    inputs, grid = result.camera.support_inputs, result.n_grid
    aa, bb = np.meshgrid(grid.azimuth, grid.elevation)
    nearest = np.sqrt(((np.stack([aa, bb], -1)[:, :, None, :] - inputs[None, None]) ** 2).sum(-1)).min(-1)
    nearest[nearest > visual.SUPPORT_SEARCH_RAD] = np.inf                 # brute force, by the search's rule
    assert np.allclose(support.distance, nearest, rtol=0, atol=1e-12)
    supported, navigable = nearest <= vis.support_radius_rad, grid.mean > vis.nav_threshold
    want = np.where(lnps.in_fov, visual.strip_rows(lnps.strip_columns, supported), np.nan)
    want_nav = np.where(lnps.in_fov, visual.strip_rows(lnps.strip_columns, supported & navigable), np.nan)
    assert np.array_equal(lnps.supported_rows, want, equal_nan=True)
    assert np.array_equal(lnps.supported_nav_rows, want_nav, equal_nan=True)
    assert np.isfinite(want[lnps.in_fov]).all() and (want[lnps.in_fov] > 0).all()
    # the planner's costed copies share the counts (computed once), and a plain LNPSet has none
    assert result.lnps.strip_support is lnps.strip_support if result.lnps.kind == "VG" else True
    assert result.g_lnps.supported_rows.size == 0
