"""The simulated LiDAR and RGB-D camera: organized scan, ranges on flat ground, label image vs mud layer,
colours against the paper's RGB range segmenter, depth range, the Frame they make."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_worlds import with_mud_tops

from core.config import Config, with_changes
from core.sim.sensors import UNLABELLED
from core.sim.simulator import Simulator
from core.transforms import apply, jackal_base_to_camera, jackal_base_to_lidar

FACING_MUD = (12.916, -2.317, -math.pi / 2)       # 6 m north of mud patch 6's centre, facing it (south)


@pytest.fixture(scope="module")
def mud_world(world):
    """The shipped world with its mud tops at 0.10 m: mud over the patches' flat ground, edges where the labels
    are checked (its own tops lie millimetres above the fitted ground, within the mesh's error of it)."""
    return with_mud_tops(world, 0.10)


@pytest.fixture(scope="module")
def sim(mud_world, sim_config):
    return Simulator(mud_world, sim_config, start=FACING_MUD)


def _pixel(frame, point_world):
    """(u, v) pixel and depth of a world point, by the pinhole model."""
    T_camera_world = np.linalg.inv(frame.pose @ frame.T_base_camera)
    p = apply(T_camera_world, np.asarray(point_world, dtype=float))
    uvw = frame.intrinsics @ p
    return int(round(uvw[0] / uvw[2])), int(round(uvw[1] / uvw[2])), p[2]


def test_lidar_is_an_organized_vlp16_scan(sim):
    frame = sim.reset(0)
    assert frame.meta["lidar_shape"] == (16, 1800)
    rings = frame.lidar_points.reshape(16, 1800, 3)
    valid = np.isfinite(rings[..., 0])
    elevation = np.degrees(np.arctan2(rings[..., 2], np.hypot(rings[..., 0], rings[..., 1])))
    for r in range(16):
        assert np.nanmedian(np.where(valid[r], elevation[r], np.nan)) == pytest.approx(-15 + 2 * r, abs=0.05)
    azimuth = np.arctan2(rings[0, :, 1], rings[0, :, 0])
    assert azimuth[0] == pytest.approx(-math.pi, abs=1e-3) and np.all(np.diff(azimuth[1:]) > 0)
    assert valid[:8].all()                         # every downward beam hits the ground
    assert np.allclose(frame.T_base_lidar, jackal_base_to_lidar())
    assert np.allclose(frame.T_base_camera, jackal_base_to_camera())


def test_lidar_ranges_on_flat_ground(world, sim_config):
    quiet = with_changes(sim_config, {"sim.lidar_range_noise_m": 0.0})
    sim = Simulator(world, quiet, start=(-20.0, -25.0, 0.3))       # flat grass, far from the hills
    frame = sim.reset(0)
    height = frame.T_world_lidar[2, 3] - world.height(-20.0, -25.0)
    rings = frame.lidar_points.reshape(16, 1800, 3)
    r = np.linalg.norm(rings[0], axis=1)                           # the -15 deg ring
    assert np.median(r) == pytest.approx(height / math.sin(math.radians(15)), rel=2e-3)
    noisy = Simulator(world, sim_config, start=(-20.0, -25.0, 0.3)).reset(0)
    spread = np.linalg.norm(noisy.lidar_points.reshape(16, 1800, 3)[0], axis=1) - r
    assert np.std(spread) == pytest.approx(sim_config.sim.lidar_range_noise_m, rel=0.1)


def test_label_image_agrees_with_the_mud_layer_at_hand_checked_points(mud_world, sim, sim_config):
    # Robot at (4, -9) facing east, toward mud patch 6 (centre (12.916, -8.317), yaw 0.8108, 8 x 10 m).
    world = mud_world
    frame = Simulator(world, sim_config, scene=sim.scene, start=(4.0, -9.0, 0.0)).reset(0)
    names = frame.class_names
    # In the patch's frame, (along, across) = (cos y dx + sin y dy, -sin y dx + cos y dy) with half sizes 4, 5:
    checks = [((6.0, -9.0), "grass"),    # (-5.26, 4.54): 1.26 m past the patch's short side, 2 m ahead
              ((9.0, -8.0), "mud"),      # (-2.47, 3.06): inside, 5 m ahead, 11 deg left
              ((7.0, -7.5), "mud")]      # (-3.48, 4.85): inside, near a corner, 27 deg left
    for (x, y), expected in checks:
        assert bool(world.in_mud(x, y)) == (expected == "mud")
        u, v, depth = _pixel(frame, (x, y, world.height(x, y)))
        assert depth > 0 and 0 <= u < 320 and 0 <= v < 240
        assert names[frame.labels[v, u]] == expected
    # A trunk seen from 3 m: tree in the image centre; the top row is sky.
    cx, cy = world.trunk_centers[12]
    tree = Simulator(world, sim_config, start=(cx, cy + 3.0, -math.pi / 2)).reset(0)
    assert tree.class_names[tree.labels[120, 160]] == "tree"
    assert frame.labels[0, 160] == UNLABELLED


def test_every_labelled_ground_pixel_matches_the_layer(mud_world, sim):
    world = mud_world
    frame = sim.reset(0)
    points = apply(frame.pose @ frame.T_base_camera, frame.camera_points.reshape(-1, 3).astype(float))
    labels = frame.labels.reshape(-1)
    valid = np.isfinite(points[:, 0]) & (labels != frame.class_names.index("tree"))
    mud = world.in_mud(points[valid, 0], points[valid, 1])
    # Depth noise moves a point off its true spot by millimetres: only pixels on a patch edge may differ.
    assert np.mean(mud == (labels[valid] == frame.class_names.index("mud"))) > 0.995
    assert mud.mean() > 0.3                                          # the patch fills much of the view


def test_colours_separate_under_the_reference_segmenter(sim):
    frame = sim.reset(0)
    s = Config().visual.segmenter
    r, g, b = (frame.rgb[..., i].astype(float) for i in range(3))
    inside = ((r >= s.min_red) & (r <= s.max_red) & (g >= s.min_green) & (g <= s.max_green)
              & (b >= s.min_blue) & (b <= s.max_blue))
    names = frame.class_names
    grass = frame.labels == names.index("grass")
    mud = frame.labels == names.index("mud")
    assert grass.sum() > 1000 and mud.sum() > 1000
    assert 0.9 < inside[grass].mean() < 1.0                         # texture makes the segmenter work
    assert inside[mud].mean() < 0.01
    assert inside[frame.labels == UNLABELLED].mean() < 0.01
    assert frame.rgb[grass].std(axis=0).min() > 5                   # textured, not flat colour


def test_depth_range_and_camera_cloud(sim):
    frame = sim.reset(0)
    p = sim.config.sim
    valid = frame.depth > 0
    assert valid.mean() > 0.3
    assert frame.depth[valid].min() >= p.camera_depth_min_m and frame.depth[valid].max() <= p.camera_depth_max_m
    assert np.array_equal(np.isfinite(frame.camera_points[..., 2]), valid)
    assert np.allclose(frame.camera_points[..., 2][valid], frame.depth[valid])
    cloud = frame.camera_cloud()
    rebuilt = np.stack(np.meshgrid(np.arange(320.0), np.arange(240.0)), -1)   # pinhole reprojection
    K = frame.intrinsics
    u = K[0, 0] * cloud[..., 0] / cloud[..., 2] + K[0, 2]
    assert np.allclose(u[valid], rebuilt[..., 0][valid], atol=1e-3)
    assert math.degrees(2 * math.atan(160 / K[0, 0])) == pytest.approx(69.0)
    assert math.degrees(2 * math.atan(120 / K[1, 1])) == pytest.approx(42.0)
