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

