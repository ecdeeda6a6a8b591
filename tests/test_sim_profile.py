"""Where a trial's time goes (core/sim/profile.py): every part present and adding up to the trial's wall time;
start-up carried once per process; the camera rendered without colours, or only on the pixels the engine reads,
gives the same frame otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from sim_worlds import flat_world, quick_config

from core.sim.profile import PARTS, Profile, format_profile, total
from core.sim.sensors import UNLABELLED
from core.sim.simulator import Simulator
from core.sim.trials import run_trial, run_trials, trial_specs


@pytest.fixture(scope="module")
def results():
    world = flat_world()
    config = quick_config(planner__mode="VG", sim__time_limit_s=1.0)
    specs = trial_specs(world, mode="VG", scenario="ahead", trials=2, seed=0)
    return run_trials(specs, world, config)


def test_parts_add_up_to_the_wall(results):
    for r in results:
        p = r.profile
        assert set(PARTS) <= set(p) | {"process_startup", "world_scene"}
        assert all(v >= 0 for v in p.values())
        parts = sum(p.get(k, 0.0) for k in PARTS)
        # to_dict rounds each part to the microsecond: the sum of the rounded parts is within half a microsecond
        # per part of the rounded wall
        assert parts == pytest.approx(p["wall"], rel=0, abs=0.5e-6 * (len(PARTS) + 1) + 1e-12)
        assert p["engine"] > 0 and p["render_lidar"] > 0 and p["render_camera"] > 0 and p["physics"] > 0
        for stage in ("g_sgp", "g_predict", "n_sgp", "vg_lnps", "plan"):
            assert p[f"engine.{stage}"] > 0, stage
        assert "engine.d_sgp" not in p                     # VG-Nav fits no D-SGP


def test_start_up_is_carried_by_the_first_trial_only(results):
    first, second = (r.profile for r in results)
    assert first["process_startup"] > 0 and first["world_scene"] > 0
    assert "process_startup" not in second and "world_scene" not in second


def test_profiles_merge_and_print(results):
    both = total(r.profile for r in results)
    assert both.parts["engine"] == pytest.approx(sum(r.profile["engine"] for r in results))
    text = format_profile(both.to_dict(), plans=sum(r.plans for r in results))
    assert "G-SGP (fit + predict)" in text and "N-SGP (fit + grid)" in text and "camera rendering" in text
    closed = Profile({"engine": 1.0, "physics": 0.5}).close(2.0)
    assert closed.parts["other"] == pytest.approx(0.5)


def test_camera_without_colours_is_the_same_frame_otherwise():
    world = flat_world()
    config = quick_config(planner__mode="VG")
    frames = []
    for rgb in (True, False):
        sim = Simulator(world, config, scenario="ahead")
        sim.render_rgb = rgb
        frames.append([sim.reset(3), sim.step((0.5, 0.1))])
    for with_rgb, without in zip(*frames, strict=True):
        assert with_rgb.rgb is not None and without.rgb is None
        np.testing.assert_array_equal(with_rgb.labels, without.labels)
        np.testing.assert_array_equal(with_rgb.depth, without.depth)
        np.testing.assert_array_equal(with_rgb.camera_points, without.camera_points)
        np.testing.assert_array_equal(with_rgb.lidar_points, without.lidar_points)


def test_lidar_stride_casts_the_kept_columns_alike():
    world = flat_world()
    scans = []
    for stride in (1, 3):
        sim = Simulator(world, quick_config(), scenario="ahead")
        sim.lidar_stride = stride
        scans.append([sim.reset(4).lidar_points, sim.step((0.4, -0.2)).lidar_points])
    columns = sim.lidar.shape[1]
    kept = np.tile(np.arange(columns) % 3 == 0, sim.lidar.shape[0])
    for full, strided in zip(*scans, strict=True):
        np.testing.assert_array_equal(full[kept], strided[kept])
        assert np.isnan(strided[~kept]).all()


@pytest.mark.parametrize("noise", [False, True])
def test_camera_step_renders_the_full_frames_kept_pixels(noise):
    """A render casting every 2nd row and column holds, there, the full render's pixels (noise too: each pixel
    draws its own), and nothing elsewhere; the engine's halved image and cloud (image_downsample 2) are alike."""
    from core import visual

    world = flat_world(mud=[(0.0, 1.5, 3.0, 2.0)], trunks=[(3.0, -2.0)])
    sim_noise = {} if noise else {"sim__camera_depth_noise_m": 0.0, "sim__camera_rgb_noise": 0.0}
    config = quick_config(planner__mode="VG", **sim_noise)
    frames = []
    for step in (1, 2):
        sim = Simulator(world, config, scenario="ahead")
        sim.camera_step = step
        frames.append([sim.reset(6), sim.step((0.5, 0.2))])
    vis = config.visual
    assert vis.image_downsample == 2
    for full, halved in zip(*frames, strict=True):
        kept = np.zeros(full.labels.shape, bool)
        kept[::2, ::2] = True
        assert (full.labels[kept] == 1).any() and (full.labels[kept] == 2).any()    # ground and mud in view
        for name in ("rgb", "depth", "labels", "camera_points"):
            np.testing.assert_array_equal(getattr(full, name)[kept], getattr(halved, name)[kept], err_msg=name)
        assert (halved.depth[~kept] == 0).all() and np.isnan(halved.camera_points[~kept]).all()
        assert (halved.labels[~kept] == UNLABELLED).all() and (halved.rgb[~kept] == 0).all()
        np.testing.assert_array_equal(full.lidar_points, halved.lidar_points)
        for method in ("labels", "rgb_range"):
            segmenter = vis.segmenter.model_copy(update={"method": method})
            np.testing.assert_array_equal(visual.navigability_image(full, segmenter, downsample=2).image,
                                          visual.navigability_image(halved, segmenter, downsample=2).image)
        a, b = visual.camera_cloud(full, vis), visual.camera_cloud(halved, vis)
        assert a.points.shape[0] > 100
        for name in ("points", "azimuth", "elevation", "rng", "pixels", "n_inputs", "support_inputs"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert a.n_valid == b.n_valid


def test_a_trial_renders_the_halved_image_and_plans_as_on_the_full_one():
    """A VG trial casts only the pixels image_downsample keeps; one whose frames a caller sees renders them all:
    the same trajectory, since the engine reads the same pixels."""
    world = flat_world(mud=[(-1.0, 0.0, 2.0, 3.0)])
    config = quick_config(planner__mode="VG", sim__time_limit_s=2.0)
    spec = trial_specs(world, mode="VG", scenario="ahead", trials=1, seed=0)[0]
    seen = []
    watched = run_trial(spec, world, config, on_frame=lambda i, frame: seen.append(frame))
    plain = run_trial(spec, world, config)
    assert seen and not np.isnan(seen[0].camera_points[1::2, 1::2]).all()           # the full image
    assert plain.plans == watched.plans > 3
    np.testing.assert_array_equal(plain.trajectory, watched.trajectory)
