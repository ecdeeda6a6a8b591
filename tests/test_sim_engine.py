"""The engine on simulator frames: G-SGP accuracy, no G-LNPs toward a hill edge, VG marks mud, G does not."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from sim_worlds import with_mud_tops

from core.config import Config, with_changes
from core.pipeline import Pipeline
from core.sgp import SGPR
from core.sim.simulator import Simulator

STEEP = 5          # the steep hill south of the paper's start: north edge at about (10.9, -11.3)


@pytest.fixture(scope="module")
def sim(world):
    return Simulator(world, Config())


def test_g_sgp_reconstructs_a_sim_scan_within_12_cm(sim):
    frame = sim.reset(0)                                   # the paper's start: hill ahead, flat around
    # the accuracy anchor is on the scan cut at rho_g = 8 m (far_points free); the node fits every return, and the
    # distant ones (negative Omega, sparse) are not reconstructed to 12 cm
    cfg = with_changes(Config(), {"geometry.kernel.noise_variance": 0.01, "geometry.far_points": "free"})
    occ = Pipeline(cfg).run(frame).occupancy
    geo = cfg.geometry
    gp = SGPR.from_params(geo.kernel, num_inducing=400, inducing=geo.inducing, dtype=torch.float32)
    gp.fit(occ.inputs, occ.occupancy)
    error = np.abs(gp.predict_mean(occ.inputs) - occ.occupancy)        # |Omega error| = |range error|
    assert occ.occupancy.size > 3000
    assert error.mean() <= 0.12


def test_no_g_lnps_toward_a_hill_edge(world, sim):
    hill = world.spec.terrain.hills[STEEP]
    edge_y = hill.center_m[1] + hill.semi_axes_m[1]                     # about -11.3
    for distance in (3.0, 5.0):
        frame = sim.reset(0, start=(hill.center_m[0], edge_y + distance, -math.pi / 2))   # facing the edge
        lnps = Pipeline(with_changes(Config(), {"planner.mode": "G"})).run(frame).g_lnps
        assert len(lnps) > 10                                           # free directions elsewhere
        ahead = np.abs(lnps.azimuth) < 0.3
        assert not ahead.any(), (distance, lnps.azimuth[ahead])
        behind = np.abs(np.abs(lnps.azimuth) - math.pi) < 0.3
        assert behind.any()                                             # flat grass behind the robot


def _mud_ahead(world, sim, start):
    frame = sim.reset(0, start=start)
    result = Pipeline(with_changes(Config(), {"planner.mode": "VG"})).run(frame)
    vg, g = result.vg_lnps, result.g_lnps
    ahead = vg.in_fov & world.in_mud(vg.xyz_world[:, 0], vg.xyz_world[:, 1])   # in view, lying on mud
    return vg, g, ahead


def test_vg_marks_mud_lnps_non_navigable_and_g_does_not(world, sim):
    # South-west of mud patches 0 and 1, facing north-east across them: mud fills the view.
    vg, g, ahead = _mud_ahead(world, sim, (-12.0, -14.0, 0.8))
    assert ahead.sum() >= 3              # the node's patterns over every return leave 4 in-FoV LNPs, 3 on mud
    assert not vg.navigable[ahead].any()                                # VG: non-navigable
    assert np.array_equal(g.azimuth, vg.azimuth) and g.navigable.all()  # G: the same LNPs, all navigable


@pytest.mark.xfail(reason="method (as the reference's): with the camera cloud cut at 8 m the LNPs at -0.54..+0.16 "
                          "(mud over 87-99 % of their ground from 1 to 8 m) score 2-16 rows < 16.5, but +0.26..+0.46 "
                          "score 17-26: their mud (37-80 % of 1-8 m) lies between near grass and grass at 7-8 m where "
                          "the ground rises, and the N-SGP's zero-mean extrapolation above the farthest points "
                          "(no sky data) adds about 8 rows of whatever class lies farthest",
                   strict=True)
def test_vg_marks_mud_non_navigable_with_grass_beyond(world, sim):
    # North of mud patch 6, facing south: 2 m of grass, then the mud, grass again where the ground rises above the
    # mud's surface. That needs a low surface (0.05 m): at the default 0.10 the mud reaches up the rise to 8 m.
    low = with_mud_tops(world, 0.05)
    vg, _, ahead = _mud_ahead(low, Simulator(low, Config(), scene=sim.scene), (12.916, -1.317, -math.pi / 2))
    assert ahead.sum() >= 5
    assert not vg.navigable[ahead].any()
