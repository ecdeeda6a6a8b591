"""Occupancy surface, variance threshold and the G-LNP rule on hand-built inputs."""

from __future__ import annotations

import numpy as np
import pytest

from core import geometry
from core.config import GeometryParams
from core.errors import EngineError, FrameError
from core.grids import GridPrediction, grid_axes
from core.transforms import from_spherical


def test_occupancy_keeps_inside_rho_g_and_strides_azimuth():
    a = np.repeat(np.linspace(-3, 3, 12), 2)
    r = np.tile([2.0, 9.0], 12)                          # every second point beyond rho_g = 8
    pts = from_spherical(a, np.zeros_like(a), r)
    occ = geometry.occupancy_surface(pts, GeometryParams(azimuth_stride=3, far_points="free"))
    assert occ.n_kept == 4                                # 12 azimuths / 3, one point each inside 8 m
    np.testing.assert_allclose(occ.occupancy, 8.0 - 2.0)
    np.testing.assert_allclose(np.sort(occ.azimuth), np.linspace(-3, 3, 12)[::3], atol=5e-5)   # rounded to 1e-4


def test_far_points_as_data_keep_negative_occupancy():
    # The reference node fits every return: a point at 9 m is data with Omega = 8 - 9 = -1, not free space.
    a = np.linspace(-3, 3, 6)
    r = np.array([2.0, 9.0, 30.0, 0.1, 5.0, 60.0])
    pts = from_spherical(a, np.zeros_like(a), r)
    free = geometry.occupancy_surface(pts, GeometryParams(far_points="free", r_min_m=0.3))
    data = geometry.occupancy_surface(pts, GeometryParams(r_min_m=0.3))
    node = geometry.occupancy_surface(pts, GeometryParams())                        # the node: no r_min either
    np.testing.assert_allclose(np.sort(free.occupancy), [3.0, 6.0])                 # 5 m and 2 m
    np.testing.assert_allclose(np.sort(data.occupancy), [-52.0, -22.0, -1.0, 3.0, 6.0])  # r_min still drops 0.1 m
    np.testing.assert_allclose(np.sort(node.occupancy), [-52.0, -22.0, -1.0, 3.0, 6.0, 7.9])
    with pytest.raises(EngineError, match="beyond r_min = 0.3 m"):
        geometry.occupancy_surface(np.array([[0.1, 0, 0]]), GeometryParams(r_min_m=0.3))


def test_inputs_rounded_to_four_decimals_as_the_node():
    # a = 0.123456 rad, b = 0.0123456 rad (polar pi/2 - b), r = 2.345678 m: the node rounds theta, polar, rho_g - r
    pts = from_spherical(np.array([0.123456]), np.array([0.0123456]), np.array([2.345678]))
    node = geometry.occupancy_surface(pts, GeometryParams())
    assert node.azimuth[0] == pytest.approx(0.1235, abs=1e-12)
    assert node.elevation[0] == pytest.approx(np.pi / 2 - round(np.pi / 2 - 0.0123456, 4), abs=1e-12)
    assert node.occupancy[0] == pytest.approx(round(8.0 - 2.345678, 4), abs=1e-12)
    raw = geometry.occupancy_surface(pts, GeometryParams(input_decimals=16))
    assert raw.azimuth[0] == pytest.approx(0.123456, abs=1e-12) and raw.occupancy[0] == pytest.approx(5.654322)


def test_seam_copies_cross_pi():
    a = np.array([3.1, -3.1, 0.0])
    occ = geometry.occupancy_surface(from_spherical(a, np.zeros(3), np.full(3, 3.0)),
                                     GeometryParams(azimuth_stride=1, seam_margin_rad=0.2))
    assert occ.n_seam == 2
    np.testing.assert_allclose(np.sort(occ.azimuth), np.sort([3.1, -3.1, 0.0, 3.1 - 2 * np.pi, -3.1 + 2 * np.pi]))


def test_bad_clouds():
    with pytest.raises(FrameError, match="empty"):
        geometry.occupancy_surface(np.zeros((0, 3)), GeometryParams())
    with pytest.raises(FrameError, match="no finite points"):
        geometry.occupancy_surface(np.full((5, 3), np.nan), GeometryParams())
    with pytest.raises(EngineError, match="nearest is at 20.00 m"):
        geometry.occupancy_surface(np.array([[20.0, 0, 0]]), GeometryParams(far_points="free"))
    with pytest.raises(EngineError, match="beyond r_min = 0.5 m"):
        geometry.occupancy_surface(np.array([[0.2, 0, 0]]), GeometryParams(r_min_m=0.5))


def test_variance_threshold_formula():
    var = np.array([[0.1, 0.2], [0.3, 0.6]])
    grid = GridPrediction(np.zeros(2), np.zeros(2), np.zeros((2, 2)), var)
    p = GeometryParams(var_km=0.5, var_kv=0.03)
    assert geometry.variance_threshold(grid, p) == pytest.approx(0.5 * var.mean() + 0.03 * var.var(ddof=1))
    assert geometry.variance_threshold(grid, GeometryParams(var_threshold_mode="absolute", var_abs=0.42)) == 0.42


def test_lowest_free_rows():
    free = np.array([[0, 0, 1, 1, 0],       # rows lowest first; columns are directions
                     [0, 1, 0, 1, 0],
                     [1, 1, 1, 1, 0],
                     [1, 1, 1, 1, 1]], bool)
    np.testing.assert_array_equal(geometry.lowest_free_rows(free), [2, 1, 2, -1, 3])


def test_g_lnps_respect_safe_bounds():
    p = GeometryParams(lnp_rule="lowest_free")
    azimuth, elevation = grid_axes(p.lnp_grid)          # 7 rows: -0.229 ... 0.371
    var = np.zeros((elevation.size, azimuth.size))
    var[2:, 0] = 1.0      # free from -0.029 up: inside [b_min_s, b_max_s]
    var[5:, 1] = 1.0      # free only from 0.271: occupied too high (wall or steep slope)
    var[1:, 2] = 1.0      # free from -0.129: a drop below b_min_s
    var[:, 3] = 0.0       # all occupied
    var[3:, 4:] = 1.0     # flat ground elsewhere: free from 0.071
    grid = GridPrediction(azimuth, elevation, np.zeros_like(var), var)
    lnps, _, _ = geometry.find_g_lnps(grid, 0.5, p, np.eye(4))
    cols = [int(np.argmin(np.abs(azimuth - a))) for a in lnps.azimuth]
    assert 0 in cols and 1 not in cols and 2 not in cols and 3 not in cols and len(cols) == azimuth.size - 3
    assert np.all(lnps.rho == p.subgoal_distance_m)
    np.testing.assert_allclose(np.linalg.norm(lnps.xyz_lidar, axis=1), 5.0)


def test_grid_interpolation_wraps_azimuth():
    azimuth, elevation = -np.pi + np.pi / 2 * np.arange(4), np.array([0.0, 1.0])
    mean = np.array([[0.0, 1.0, 2.0, 3.0], [10.0, 11.0, 12.0, 13.0]])   # rows b = 0, 1; cols a = -pi..pi/2
    grid = GridPrediction(azimuth, elevation, mean, None)
    assert grid.mean_at(-np.pi / 2, 0.0) == pytest.approx(1.0)
    assert grid.mean_at(-np.pi / 4, 0.5) == pytest.approx(6.5)
    assert grid.mean_at(3 * np.pi / 4, 0.0) == pytest.approx(1.5)     # between a = pi/2 (3) and a = pi (0)
    assert grid.mean_at(0.0, 5.0) == pytest.approx(12.0)               # elevation clamped to the top row


def test_node_patterns_pick_the_node_rows():
    # the node's 7-row column (lowest first, 1 = free): [0,0,0,1,1,1,1] -> row 2, [0,0,1,1,1,1,1] -> row 3,
    # [1,0,1,1,1,1,1] -> row 2; [1,0,0,1,1,1,1] (our rule's LNP at row 3) and a V_th tie hold none
    p = GeometryParams()
    azimuth, elevation = grid_axes(p.lnp_grid)
    cases = [[0, 0, 0, 1, 1, 1, 1], [0, 0, 1, 1, 1, 1, 1], [1, 0, 1, 1, 1, 1, 1], [1, 0, 0, 1, 1, 1, 1],
             [0, 1, 0, 1, 1, 1, 1], [0, 0, 0, 0, 1, 1, 1], [0, 0, 1, 1, 1, 1, 1]]
    var = np.zeros((7, azimuth.size))
    var[:, :len(cases)] = np.array(cases, float).T
    var[6, 6] = 0.5                                          # the last case, with one variance exactly at V_th
    grid = GridPrediction(azimuth, elevation, np.zeros_like(var), var)
    lnps, _, rows = geometry.find_g_lnps(grid, 0.5, p, np.eye(4))
    np.testing.assert_array_equal(rows[:len(cases)], [2, 3, 2, -1, -1, -1, -1])
    np.testing.assert_allclose(lnps.elevation, elevation[[2, 3, 2]])
    np.testing.assert_allclose(elevation[[2, 3]], [np.pi / 2 - 1.6, np.pi / 2 - 1.5], atol=1e-4)
    _, _, our_rows = geometry.find_g_lnps(grid, 0.5, GeometryParams(lnp_rule="lowest_free"), np.eye(4))
    np.testing.assert_array_equal(our_rows[:len(cases)], [3, 2, 2, 3, 3, -1, -1])   # ours: a tie is occupied
