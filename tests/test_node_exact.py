"""The node's procedure, item by item (docs/node_exact.md), against hand-derived cases.

Each default follows vg_nav_node.py / vg_sync_node.py / rgb_seg.cpp; each test also checks the option that switches
the item to the previous reading or the correction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from core import visual
from core.config import Config, ConfigError, VisualParams, with_changes
from core.frame import Frame
from core.grids import GridPrediction, grid_axes
from core.pipeline import Pipeline


def _camera_frame(points_opt: np.ndarray, labels: np.ndarray | None = None) -> Frame:
    """A frame whose organized camera cloud (optical frame, the Jackal's mounts) is `points_opt` (H, W, 3)."""
    h, w = points_opt.shape[:2]
    labels = np.zeros((h, w), int) if labels is None else labels
    return Frame(np.array([[3.0, 0.0, -0.3]], np.float32), camera_points=points_opt.astype(np.float32),
                 labels=labels, class_names=("grass", "mud"))


def test_camera_link_angles_of_a_known_point():
    # optical (x right, y down, z forward) = (0.5, 0.3, 4.0): camera link (x fwd, y left, z up) = (4.0, -0.5, -0.3)
    frame = _camera_frame(np.array([[[0.5, 0.3, 4.0]]]))
    cloud = visual.camera_cloud(frame, VisualParams(image_downsample=1))
    r = math.sqrt(4.0 ** 2 + 0.5 ** 2 + 0.3 ** 2)
    np.testing.assert_allclose(cloud.n_inputs[0], [math.atan2(-0.5, 4.0), math.pi / 2 - math.acos(-0.3 / r)],
                               atol=1e-6)
    # the LiDAR frame (camera 0.22 m ahead of the base and 0.184 m up, LiDAR 0.322 m up): (4.22, -0.5, -0.438)
    lidar = visual.camera_cloud(frame, VisualParams(image_downsample=1, angle_frame="lidar"))
    np.testing.assert_allclose(lidar.n_inputs[0], [math.atan2(-0.5, 4.22), math.atan2(-0.438, math.hypot(4.22, 0.5))],
                               atol=1e-6)
    np.testing.assert_allclose(cloud.points[0], [4.22, -0.5, -0.438], atol=1e-6)   # drawn in the LiDAR frame


def test_the_sync_nodes_halving_of_image_and_cloud():
    h, w = 4, 6
    z = 2.0 + np.arange(h * w, dtype=float).reshape(h, w) / 10            # every pixel a different depth
    points = np.stack([np.zeros((h, w)), np.zeros((h, w)), z], axis=-1)
    labels = (np.arange(h * w).reshape(h, w) % 2).astype(int)              # grass, mud alternately
    frame = _camera_frame(points, labels)
    half = visual.camera_cloud(frame, VisualParams(cloud_stride=1))
    np.testing.assert_array_equal(half.pixels, np.arange(6))               # (2, 3) pixels, in row order
    np.testing.assert_allclose(half.points[:, 0], z[::2, ::2].ravel() + 0.22, atol=1e-5)   # LiDAR x = z + 0.22
    nav = visual.navigability_image(frame, VisualParams().segmenter, downsample=2)
    np.testing.assert_array_equal(nav.image, np.where(labels[::2, ::2] == 0, 255, 0))
    full = visual.camera_cloud(frame, VisualParams(cloud_stride=1, image_downsample=1))
    assert full.pixels.size == 24


def test_cloud_range_measured_from_the_camera_to_20_m():
    # 19.8 m ahead of the camera is 20.02 m from the LiDAR; 0.45 m ahead of it only 0.46 m from the LiDAR
    frame = _camera_frame(np.array([[[0.0, 0.0, 19.8], [0.0, 0.0, 0.45], [0.0, 0.0, 0.35]]]))
    node = visual.camera_cloud(frame, VisualParams(image_downsample=1, cloud_stride=1))
    np.testing.assert_array_equal(node.pixels, [0, 1])
    lidar = visual.camera_cloud(frame, VisualParams(image_downsample=1, cloud_stride=1, cloud_range_origin="lidar"))
    np.testing.assert_array_equal(lidar.pixels, [1, 2])                    # 19.8 m is past 20 m from the LiDAR
    eight = visual.camera_cloud(frame, VisualParams(image_downsample=1, cloud_stride=1, cloud_r_max_m=8.0))
    np.testing.assert_array_equal(eight.pixels, [1])


def test_n_sgp_grid_has_the_nodes_47_columns_and_38_rows():
    azimuth, elevation = grid_axes(Config().visual.grid)
    node_columns = np.arange(-0.47, 0.47, 0.02, dtype=np.float32)         # vg_nav_node.cam_gp_grid
    node_rows = np.pi / 2 - np.arange(1.2, 1.95, 0.02, dtype=np.float32)
    assert azimuth.size == node_columns.size == 47 and elevation.size == node_rows.size == 38
    np.testing.assert_allclose(azimuth, node_columns, atol=1e-6)
    np.testing.assert_allclose(np.sort(elevation), np.sort(node_rows), atol=1e-5)
    inclusive = grid_axes(with_changes(Config(), {"visual.grid.azimuth_end": "inclusive"}).visual.grid)[0]
    assert inclusive.size == 48 and inclusive[-1] == pytest.approx(0.47)
    threshold = grid_axes(Config().geometry.threshold_grid)[0]             # vlp_gp_grid: arange(-pi, pi + 0.02, 0.1)
    assert threshold.size == 64 and threshold[-1] == pytest.approx(-math.pi + 6.3)


def test_node_order_strips_count_every_in_fov_azimuth():
    lnp_grid = grid_axes(Config().geometry.lnp_grid)[0]                    # -pi + 0.1 k: k = 26 .. 36 in the FoV
    fov = lnp_grid[np.abs(lnp_grid) < 0.55]
    np.testing.assert_allclose(fov[[0, -1]], [-math.pi + 2.6, -math.pi + 3.6])
    assert fov.size == 11
    # LNPs only at k = 26, 28, 36 (27 and 29..35 hold none but still take their blocks) and one outside (k = 40)
    azimuth = lnp_grid[[26, 28, 36, 40]]
    in_fov = np.abs(azimuth) < 0.55
    columns = grid_axes(Config().visual.grid)[0]
    got = visual.strip_columns(azimuth, in_fov, columns, params=VisualParams(), lnp_grid_azimuth=lnp_grid,
                               strip_width_rad=0.1)
    np.testing.assert_array_equal(got, [[0, 4], [8, 12], [40, 44], [0, 0]])
    own = visual.strip_columns(azimuth, in_fov, columns, params=VisualParams(strip_columns="own_azimuth"),
                               lnp_grid_azimuth=lnp_grid, strip_width_rad=0.1)
    # own azimuth: -0.5416 lies beyond the grid's edge -0.47: the nearest column; -0.3416 +- 0.05 holds columns
    # -0.39 .. -0.31 (4 .. 8); 0.4584 +- 0.05 holds 0.41 .. 0.45 (44 .. 46)
    np.testing.assert_array_equal(own, [[0, 1], [4, 9], [44, 47], [0, 0]])


def test_strip_score_is_the_mean_navigable_row_count_of_its_columns():
    columns = grid_axes(Config().visual.grid)[0]
    rows = np.arange(38)
    mean = np.where(rows[:, None] < np.arange(47)[None, :] % 7 + 14, 200.0, 50.0)   # column c: 14 + c % 7 rows
    grid = GridPrediction(columns, np.linspace(-0.37, 0.37, 38), mean, None)
    got = visual.strip_scores(np.array([[0, 4], [40, 44], [44, 47], [47, 47]]), grid, 120.0)
    counts = 14 + np.arange(47) % 7
    np.testing.assert_allclose(got[:3], [counts[0:4].mean(), counts[40:44].mean(), counts[44:47].mean()])
    assert math.isnan(got[3])                                              # a strip past the last column


def test_pipeline_strips_follow_node_order(frame):
    r = Pipeline().run(frame)
    lnps = r.vg_lnps
    fov = r.lnp_grid.azimuth[np.abs(r.lnp_grid.azimuth) < 0.55]
    for i in np.flatnonzero(lnps.in_fov):
        block = int(np.argmin(np.abs(fov - lnps.azimuth[i])))
        np.testing.assert_array_equal(lnps.strip_columns[i], [4 * block, 4 * block + 4])
        counts = (r.n_grid.mean > 120.0).sum(axis=0)
        assert lnps.nav_score[i] == pytest.approx(counts[4 * block:4 * block + 4].mean())
    np.testing.assert_array_equal(lnps.strip_columns[~lnps.in_fov], 0)
    assert r.n_grid.mean.shape == (38, 47)


def test_red_and_blue_limits_swapped_as_the_node():
    # limits red [155.55, 255], green [188.7, 255], blue [107.1, 175.95]; pixels are R, G, B
    rgb = np.array([[[196, 222, 142], [140, 222, 200]]], np.uint8)
    frame = Frame(np.array([[3.0, 0.0, -0.3]], np.float32), rgb=rgb, depth=np.ones((1, 2), np.float32),
                  intrinsics=np.eye(3))
    seg = VisualParams().segmenter.model_copy(update={"method": "rgb_range", "close_px": 0})
    node = visual.navigability_image(frame, seg).image
    np.testing.assert_array_equal(node, [[0, 255]])       # R 140 in the blue limits, B 200 in the red ones
    corrected = visual.navigability_image(frame, seg.model_copy(update={"red_blue_swapped": False})).image
    np.testing.assert_array_equal(corrected, [[255, 0]])


def test_node_patterns_need_the_nodes_7_row_grid():
    with pytest.raises(ConfigError, match="node_patterns reads a 7-row LNP grid, this lnp_grid has 2 rows"):
        with_changes(Config(), {"geometry.lnp_grid.elevation_min_rad": 0.2})
    with_changes(Config(), {"geometry.lnp_rule": "lowest_free", "geometry.lnp_grid.elevation_min_rad": 0.2})


def test_goal_mode_waits_for_an_lnp(frame):
    # a frame whose goal mode would fire (the goal 10 m ahead is inside the free range) but whose LNP grid is
    # all occupied (V_th absolute at 1e5): the node returns before its goal test; the previous reading heads on
    walled = {"geometry.var_threshold_mode": "absolute", "geometry.var_abs": 1e5}
    node = Pipeline(with_changes(Config(), walled)).run(frame)
    assert len(node.vg_lnps) == 0 and node.selected.kind == "none" and node.command.v == 0.0
    previous = Pipeline(with_changes(Config(), {**walled, "planner.goal_mode_needs_lnp": False})).run(frame)
    assert previous.selected.kind == "goal"
