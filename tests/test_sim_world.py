"""The world file and the world model: formula, gradient, mud layer, trunks, validation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from core.errors import ConfigError
from core.sim.world import DEFAULT_WORLD, load_world, world_from_dict

SHARED = Path(__file__).resolve().parents[2] / "shared" / "worlds" / "grass_mud"


def test_height_at_hand_derived_points(world):
    hill = world.spec.terrain.hills[5]              # the steep hill south of the start, H = 1.992, w = 0.648
    cx, cy = hill.center_m
    a, b = hill.semi_axes_m
    # On the hill's own major axis at q = 1 (its west edge) the logistic is 1/2 and the other hills add ~0.
    x = cx - a * math.cos(hill.yaw_rad)
    y = cy - a * math.sin(hill.yaw_rad)
    assert world.height(x, y) == pytest.approx(hill.height_m / 2, abs=0.01)
    # Centre: H / (1 + exp(-R / w)), R = sqrt(a b).
    expected = hill.height_m / (1 + math.exp(-math.sqrt(a * b) / hill.edge_width_m))
    assert world.height(cx, cy) == pytest.approx(min(expected, 2.0), abs=1e-3)   # the other hills add < 1 mm
    # The 2.341 m hill is clipped to the 2 m plateau; far corners are flat.
    big = world.spec.terrain.hills[4]
    assert world.height(*big.center_m) == pytest.approx(2.0)
    assert world.height(-32.0, -32.0) == pytest.approx(0.0, abs=1e-6)


def test_gradient_matches_finite_differences(world):
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-32, 32, 2000), rng.uniform(-32, 32, 2000)
    gx, gy = world.gradient(x, y)
    e = 1e-5
    fx = (world.height(x + e, y) - world.height(x - e, y)) / (2 * e)
    fy = (world.height(x, y + e) - world.height(x, y - e)) / (2 * e)
    assert np.allclose(gx, fx, atol=1e-6) and np.allclose(gy, fy, atol=1e-6)
    # The steep hill's edge reaches atan(H / (4 w)) = 37.5 deg; the terrain has high-slope ground.
    assert world.slope_deg(x, y).max() > 30


def test_mud_layer_at_hand_checked_points(world):
    patch = world.spec.mud.patches[6]               # 8 x 10 m at (12.916, -8.317), yaw 0.8108
    cx, cy = patch.center_m
    c, s = math.cos(patch.yaw_rad), math.sin(patch.yaw_rad)
    assert world.in_mud(cx, cy)
    # 3.9 m along the patch's x axis is inside (half size 4), 4.1 m is outside; 4.9 / 5.1 m along its y axis.
    assert world.in_mud(cx + 3.9 * c, cy + 3.9 * s) and not world.in_mud(cx + 4.1 * c, cy + 4.1 * s)
    assert world.in_mud(cx - 4.9 * s, cy + 4.9 * c) and not world.in_mud(cx - 5.1 * s, cy + 5.1 * c)
    assert not world.in_mud(15.0, -4.0)             # the paper's start is on grass
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-33, 33, 20000), rng.uniform(-33, 33, 20000)
    exact = world._in_patch(x, y) & (world.height(x, y) <= world.spec.mud.surface_height_m)
    assert np.array_equal(world.in_mud(x, y), exact)                  # the lookup raster is exact
    # Patch 6's far corner reaches onto the foot of the hill east of it: there the hill's grass shows, not mud.
    on_hill = cx + 3.5 * c + 4.5 * s, cy + 3.5 * s - 4.5 * c
    assert world._in_patch(*map(np.asarray, on_hill)) and world.height(*on_hill) > 0.5
    assert not world.in_mud(*on_hill)
    corners = world.mud_corners()[6]
    assert np.allclose(corners.mean(0), (cx, cy))


def test_trunk_clearance(world):
    cx, cy = world.trunk_centers[12]
    assert world.trunk_clearance(cx + 1.0, cy) == pytest.approx(1.0 - world.spec.trees.radius_m)
    assert world.trunk_clearance(cx, cy) < 0


def test_unknown_scenario_is_named(world):
    with pytest.raises(ConfigError, match="unknown scenario 'nowhere'.*paper_flat, paper_hsg"):
        world.scenario("nowhere")


def test_wrong_world_field_is_named(tmp_path):
    data = yaml.safe_load(DEFAULT_WORLD.read_text())
    data["terrain"]["hils"] = data["terrain"].pop("hills")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"bad.yaml: terrain.hills: missing field; terrain.hils: unknown field"):
        load_world(bad)
    data["terrain"]["hills"] = data["terrain"].pop("hils")
    data["trees"]["radius_m"] = -1
    with pytest.raises(ConfigError, match="trees.radius_m"):
        world_from_dict(data)
    with pytest.raises(ConfigError, match="expected a mapping"):
        world_from_dict([1, 2])
    with pytest.raises(ConfigError, match="cannot read world file"):
        load_world(tmp_path / "missing.yaml")


def test_scenario_settings_are_cited_and_checked(world):
    for name in ("paper_hsg", "paper_flat"):        # the paper's Fig. 5 caption: k_nav > 0.5 in simulation
        (setting,) = world.scenario(name).settings
        assert (setting.path, setting.value) == ("planner.k_nav", 0.7) and "Fig. 5" in setting.source
    data = yaml.safe_load(DEFAULT_WORLD.read_text())
    data["scenarios"]["paper_hsg"]["settings"] = [{"path": "planner.k_nav", "value": 3, "source": "x"}]
    with pytest.raises(ConfigError, match="scenarios.paper_hsg.settings planner.k_nav"):
        world_from_dict(data)
    data["scenarios"]["paper_hsg"]["settings"] = [{"path": "planner.nothing", "value": 1, "source": "x"}]
    with pytest.raises(ConfigError, match="unknown parameter 'planner.nothing'"):
        world_from_dict(data)
    data["scenarios"]["paper_hsg"]["settings"] = [{"path": "planner.k_nav", "value": 0.6}]
    with pytest.raises(ConfigError, match="settings.0.source: missing field"):
        world_from_dict(data)


@pytest.mark.skipif(not (SHARED / "world.json").exists(), reason="shared world description not present")
def test_facts_carried_over_from_the_shared_world(world):
    ref = json.loads((SHARED / "world.json").read_text())
    hills = world.spec.terrain.hills
    assert [(h.center_m, h.semi_axes_m, h.yaw_rad, h.height_m, h.edge_width_m) for h in hills] == [
        (tuple(h["center"]), tuple(h["semi_axes_m"]), h["yaw"], h["height_m"], h["edge_width_m"])
        for h in ref["terrain"]["hills"]]
    assert [(p.center_m, p.yaw_rad, p.size_m) for p in world.spec.mud.patches] == [
        (tuple(p["center"]), p["yaw"], tuple(p["size"])) for p in ref["mud_patches"]["items"]]
    assert [(t.center_m, t.base_z_m) for t in world.spec.trees.trunks] == [
        (tuple(t["center"]), t["base_z"]) for t in ref["trees"]["items"]]
    for name, scenario in ref["scenarios"].items():
        ours = world.scenario(name)
        assert (ours.start.x_m, ours.start.y_m, ours.start.yaw_rad) == tuple(scenario["start"])
        assert (ours.goal.x_m, ours.goal.y_m) == tuple(scenario["goal"][:2])
    robot = world.spec.robot
    assert robot.base_to_lidar_m == tuple(ref["robot"]["base_to_lidar_m"])
    assert robot.base_to_camera_m == tuple(ref["robot"]["base_to_camera_m"])
    assert world.spec.paper_table_1.rows == ref["paper_table_1"]["rows"]


@pytest.mark.skipif(not (SHARED / "heightmap.png").exists(), reason="reference heightmap not present")
def test_formula_against_the_reference_heightmap(world):
    import cv2

    grey = cv2.imread(str(SHARED / "heightmap.png"), cv2.IMREAD_GRAYSCALE).astype(float)
    rows, cols = np.indices(grey.shape)
    x = -32.5 + cols * 65 / 64
    y = 32.5 - rows * 65 / 64
    error = np.abs(world.height(x, y) - grey / 255 * 2.0)
    assert error.mean() < 0.06                      # world.json reports 0.047 m for its fit
    steep_ref = np.hypot(*np.gradient(grey / 255 * 2.0, 65 / 64)) > math.tan(math.radians(15))
    steep_ours = world.slope_deg(x, y) > 15
    assert (steep_ref == steep_ours).mean() > 0.9
