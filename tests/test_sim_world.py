"""The world file and the world model: formula, gradient, mud layer, trunks, validation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from sim_worlds import flat_world, with_mud_tops

from core.errors import ConfigError
from core.sim.simulator import check_pose
from core.sim.world import DEFAULT_WORLD, load_world, world_from_dict

SHARED = Path(__file__).resolve().parents[2] / "shared" / "worlds" / "grass_mud"
REFERENCE = SHARED / "gazebo" / "reference_worlds.json"
LAUNCH_WORLD = DEFAULT_WORLD.with_name("grass_mud_launch.yaml")
needs_reference = pytest.mark.skipif(not REFERENCE.is_file(), reason="the reference's world facts are kept outside "
                                                                     "the project (../shared/worlds)")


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
    patch = world.spec.mud.patches[6]               # 8 x 10 m at (12.916, -8.317), yaw 0.8108, top 6.4 mm
    cx, cy = patch.center_m
    c, s = math.cos(patch.yaw_rad), math.sin(patch.yaw_rad)
    assert patch.top_m == 0.0064 and world.height(cx, cy) > 0.02  # the fitted ground there is above the box's top:
    assert not world.in_mud(cx, cy)                                # grass shows
    raised = with_mud_tops(world, 0.10)                             # tops at 0.10 m: mud over the patch
    assert raised.in_mud(cx, cy)
    # 3.9 m along the patch's x axis is inside (half size 4), 4.1 m is outside; 4.9 / 5.1 m along its y axis.
    assert raised.in_mud(cx + 3.9 * c, cy + 3.9 * s) and not raised.in_mud(cx + 4.1 * c, cy + 4.1 * s)
    assert raised.in_mud(cx - 4.9 * s, cy + 4.9 * c) and not raised.in_mud(cx - 5.1 * s, cy + 5.1 * c)
    assert not world.in_mud(15.0, -4.0) and not raised.in_mud(15.0, -4.0)    # the paper's start is on grass
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-33, 33, 20000), rng.uniform(-33, 33, 20000)
    exact = world.height(x, y) <= world._top_over(x, y)             # under the top of a patch holding it
    assert np.array_equal(world.in_mud(x, y), exact)                  # the lookup raster is exact
    launch = load_world(LAUNCH_WORLD)                                 # overlapping patches, tilted tops
    assert np.array_equal(launch.in_mud(x, y), launch.height(x, y) <= launch._top_over(x, y))
    # Patch 6's far corner reaches onto the foot of the hill east of it: there the hill's grass shows, not mud.
    on_hill = cx + 3.5 * c + 4.5 * s, cy + 3.5 * s - 4.5 * c
    assert world.in_patch(*on_hill) and world.height(*on_hill) > 0.5
    assert not raised.in_mud(*on_hill)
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


def _one_patch_world(**patch):
    """The flat test world with one 8 x 10 m patch at (1, 2) (its fields overridden by `patch`)."""
    data = flat_world().spec.model_dump(mode="json")
    data["mud"]["patches"] = [{"center_m": [1.0, 2.0], "yaw_rad": 0.0, "size_m": [8.0, 10.0], **patch}]
    return world_from_dict(data, source="test:patch")


@pytest.mark.parametrize(("tilt", "along"), [({"pitch_rad": 0.05}, (1.0, 0.0)),
                                             ({"pitch_rad": 0.05, "yaw_rad": math.pi / 2}, (0.0, 1.0)),
                                             ({"roll_rad": -0.05}, (0.0, 1.0))])
def test_a_tilted_patch_is_mud_where_its_top_lies_above_the_ground(tilt, along):
    # Pitch p (roll -p) sends the top's normal to (sin p, 0, cos p) (or (0, sin p, cos p)), turned by the yaw:
    # the top falls by tan(p) a metre along `along`, so on flat ground (0 m) a top 0.1 m up at the centre
    # meets it 0.1 / tan(0.05) = 2.0 m from the centre: mud before that, grass beyond.
    world = _one_patch_world(top_m=0.1, **tilt)
    d = np.array([-3.9, -1.0, 0.0, 1.9, 2.1, 3.9])
    x, y = 1.0 + along[0] * d, 2.0 + along[1] * d
    assert list(world.in_mud(x, y)) == [True, True, True, True, False, False]
    heights = world.mud_corner_heights()[0]
    corners = world.mud_corners()[0]
    offsets = (corners - (1.0, 2.0)) @ np.array(along)
    assert np.allclose(heights, 0.1 - math.tan(0.05) * offsets)


def test_per_patch_tops_and_per_trunk_sizes():
    assert list(_one_patch_world(top_m=-0.01).in_mud([1.0, 0.0], [2.0, 0.0])) == [False, False]   # top under ground
    assert bool(_one_patch_world().in_mud(1.0, 2.0))                 # no top_m: the layer's surface_height_m
    data = flat_world(trunks=[(0.0, 5.0), (0.0, -5.0)]).spec.model_dump(mode="json")
    data["trees"]["trunks"][1].update(radius_m=0.3, height_m=1.19)
    world = world_from_dict(data)
    assert list(world.trunk_radii) == [world.spec.trees.radius_m, 0.3]
    assert list(world.trunk_heights) == [world.spec.trees.height_m, 1.19]
    assert world.trunk_clearance(0.0, 3.0) == pytest.approx(2.0 - world.spec.trees.radius_m)
    assert world.trunk_clearance(0.0, -3.0) == pytest.approx(2.0 - 0.3)


@pytest.mark.parametrize(("where", "value", "message"), [
    ("patch", {"roll_rad": 2.0}, "mud.patches.0.roll_rad = 2.0: Input should be less than 1.57"),
    ("patch", {"pitch_rad": -1.6}, "mud.patches.0.pitch_rad = -1.6"),
    ("patch", {"top_m": "high"}, "mud.patches.0.top_m = 'high'"),
    ("patch", {"size_m": [0.0, 10.0]}, "mud.patches.0.size_m.0 = 0.0: Input should be greater than 0"),
    ("patch", {"tilt_rad": 0.1}, "mud.patches.0.tilt_rad: unknown field"),
    ("trunk", {"radius_m": -1}, "trees.trunks.0.radius_m = -1"),
    ("trunk", {"height_m": 0}, "trees.trunks.0.height_m = 0"),
])
def test_bad_patch_or_trunk_keys_are_named(where, value, message):
    data = flat_world(mud=[(0.0, 0.0, 2.0, 2.0)], trunks=[(5.0, 5.0)]).spec.model_dump(mode="json")
    (data["mud"]["patches"] if where == "patch" else data["trees"]["trunks"])[0].update(value)
    with pytest.raises(ConfigError, match="test:bad") as info:
        world_from_dict(data, source="test:bad")
    assert message in str(info.value)


def test_the_launch_world_file():
    world = load_world(LAUNCH_WORLD)
    assert len(world.spec.mud.patches) == 10 and len(world.trunk_centers) == 21 + 16
    assert sorted(set(zip(world.trunk_radii, world.trunk_heights, strict=True))) == [(0.3, 1.19), (0.35, 5.0)]
    assert int((world.trunk_radii == 0.3).sum()) == 16
    goal = world.scenario("paper_hsg").goal
    assert bool(world.in_mud(goal.x_m, goal.y_m))                  # in this layout the goal lies in a mud box
    start = world.scenario("paper_hsg").start
    check_pose(world, start.x_m, start.y_m, "start")               # the paper's start is clear of every trunk


@needs_reference
@pytest.mark.parametrize(("path", "layout"), [(DEFAULT_WORLD, "mud12"), (LAUNCH_WORLD, "launch_world")])
def test_shipped_mud_tops_are_the_reference_boxes(path, layout):
    boxes = json.loads(REFERENCE.read_text())["layouts"][layout]["mud_box"]
    patches = load_world(path).spec.mud.patches
    assert len(patches) == len(boxes)
    for patch, box in zip(patches, boxes, strict=True):
        x, y, _, roll, pitch, yaw = box["pose"]
        assert patch.center_m == pytest.approx((x, y), abs=5e-4) and patch.yaw_rad == pytest.approx(yaw, abs=5e-5)
        assert (patch.roll_rad, patch.pitch_rad) == pytest.approx((roll, pitch), abs=1e-6)
        assert patch.top_m == pytest.approx(box["top_above_heightmap_zero_m"], abs=3e-4)   # 1 / cos(tilt): 0.2 mm


@needs_reference
def test_the_shipped_worlds_are_what_make_worlds_writes():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_worlds", DEFAULT_WORLD.parents[1] / "make_worlds.py")
    make_worlds = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_worlds)
    texts = make_worlds.render(json.loads(REFERENCE.read_text()), DEFAULT_WORLD.read_text())
    assert texts == {DEFAULT_WORLD: DEFAULT_WORLD.read_text(), LAUNCH_WORLD: LAUNCH_WORLD.read_text()}
