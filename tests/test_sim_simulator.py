"""The stepping API: reset / step / observe / pose, simulated time, determinism, bad poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import with_changes
from core.errors import ConfigError
from core.sim.simulator import Simulator


@pytest.fixture(scope="module")
def sim(world, sim_config):
    return Simulator(world, sim_config)


def _drive(sim, seed, steps=6):
    frames = [sim.reset(seed)]
    for i in range(steps):
        frames.append(sim.step((0.8, 0.4 if i < 3 else -0.4)))
    return frames


def test_reset_and_step_in_simulated_time(sim):
    frame = sim.reset(0)
    assert frame.stamp == 0.0 and frame.index == 0
    start = sim.world.scenario("paper_hsg").start
    assert np.allclose(sim.pose[:2, 3], (start.x_m, start.y_m), atol=0.005)   # base 7 cm up a 1 deg tilt
    assert math.atan2(sim.pose[1, 0], sim.pose[0, 0]) == pytest.approx(start.yaw_rad)
    assert np.allclose(frame.goal, (-4.0, -16.0))
    for i in range(1, 6):
        frame = sim.step((0.5, 0.0))
        assert frame.stamp == pytest.approx(i * 0.1) and frame.index == i
    assert np.allclose(frame.pose, sim.pose)
    sim.advance((0.5, 0.0))                      # moves without rendering
    assert sim.time == pytest.approx(0.6)
    assert sim.observe().stamp == pytest.approx(0.6)
    assert sim.observe(camera=False).rgb is None


def test_same_seed_same_run_other_seed_other_noise(sim):
    a, b = _drive(sim, 3), _drive(sim, 3)
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.pose, fb.pose)
        assert np.array_equal(fa.lidar_points, fb.lidar_points, equal_nan=True)
        assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
    c = _drive(sim, 4)
    assert np.array_equal(a[-1].pose, c[-1].pose)                       # noise does not move the robot
    assert not np.array_equal(a[-1].lidar_points, c[-1].lidar_points, equal_nan=True)


def test_bad_start_goal_and_scenario(world, sim_config, sim):
    cx, cy = world.trunk_centers[12]
    with pytest.raises(ConfigError, match=r"inside tree 12"):
        sim.reset(0, start=(cx + 0.2, cy, 0.0))
    with pytest.raises(ConfigError, match="off the map"):
        Simulator(world, sim_config, start=(40.0, 0.0, 0.0), scene=sim.scene)
    with pytest.raises(ConfigError, match="goal .* off the map"):
        Simulator(world, sim_config, goal=(0.0, 99.0), scene=sim.scene)
    with pytest.raises(ConfigError, match="unknown scenario"):
        Simulator(world, sim_config, scenario="nowhere", scene=sim.scene)
    renamed = with_changes(sim_config, {"sensors.class_names": ["grass", "water", "tree"]})
    with pytest.raises(ConfigError, match="lacks the world's class 'mud'"):
        Simulator(world, renamed, scene=sim.scene)
