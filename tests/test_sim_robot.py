"""The simulated Jackal: kinematics and limits, its pose on slopes, the climb limit, trunks, the map edge."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import Config, with_changes
from core.sim.robot import Jackal, RobotState


@pytest.fixture(scope="module")
def jackal(world):
    return Jackal(world, Config().sim)


def _drive(jackal, state, v, w, seconds, dt=0.1):
    blocked = False
    for _ in range(round(seconds / dt)):
        state, b = jackal.step(state, v, w, dt)
        blocked |= b
    return state, blocked


def test_straight_drive_with_acceleration_limit(jackal):
    state, blocked = _drive(jackal, RobotState(-20.0, -25.0, 0.0), 0.5, 0.0, 2.0)
    # a = 1 m/s^2: 0.5 s to reach 0.5 m/s (0.125 m), then 1.5 s at 0.5 m/s (0.75 m).
    assert not blocked
    assert state.x == pytest.approx(-20.0 + 0.875, abs=0.01) and state.y == pytest.approx(-25.0, abs=1e-9)
    assert state.v == pytest.approx(0.5)


def test_commands_are_clipped_to_the_sim_limits(jackal):
    state, _ = _drive(jackal, RobotState(-20.0, -25.0, 0.0), 3.0, 5.0, 3.0)
    assert state.v == pytest.approx(1.0) and state.w == pytest.approx(1.0)
    # On a circle of radius v / w = 1 m: the robot stays within 2 m of its start.
    assert math.hypot(state.x + 20.0, state.y + 25.0) <= 2.0 + 1e-6


def test_turn_in_place(jackal):
    state, _ = _drive(jackal, RobotState(-20.0, -25.0, 0.0), 0.0, 0.5, 2.0)
    # Angular acceleration 2 rad/s^2: 0.25 s to 0.5 rad/s (0.0625 rad), then 1.75 s (0.875 rad).
    assert state.yaw == pytest.approx(0.9375, abs=1e-3)
    assert (state.x, state.y) == (-20.0, -25.0)


def test_pose_on_a_slope_pitches_the_nose_up_uphill(world, jackal):
    hill = world.spec.terrain.hills[5]
    x, y = hill.center_m[0] - hill.semi_axes_m[0] - 0.3, hill.center_m[1] - 0.6   # the hill's west edge
    gx, gy = world.gradient(x, y)
    uphill = math.atan2(gy, gx)
    pose = jackal.pose(RobotState(x, y, uphill))
    forward = pose[:3, 0]
    climb = math.degrees(math.asin(forward[2]))
    assert climb == pytest.approx(float(world.slope_deg(x, y)), abs=2.0)
    assert climb > 20
    assert pose[2, 3] == pytest.approx(world.height(x, y) + world.spec.robot.base_height_m, abs=0.05)
    side = jackal.pose(RobotState(x, y, uphill + math.pi / 2))       # across the slope: rolled, not pitched
    assert abs(math.degrees(math.asin(side[2, 0]))) < 2.0 and abs(side[2, 1]) > 0.3


def test_cannot_climb_past_the_climb_limit(world, jackal):
    hill = world.spec.terrain.hills[5]                           # edge slope up to 37.5 deg > 20
    start = RobotState(hill.center_m[0] - hill.semi_axes_m[0] - 3.0, hill.center_m[1], 0.0)
    state, blocked = _drive(jackal, start, 1.0, 0.0, 15.0)
    assert blocked and state.v == 0.0
    assert world.slope_deg(state.x, state.y) <= 20.5
    assert world.slope_deg(state.x + 0.05, state.y) > 20.0      # it stopped at the limit, not before
    # Backing down is allowed; and with a 45 deg climb limit it gets over the edge.
    back, blocked_back = _drive(jackal, state, -0.5, 0.0, 2.0)
    assert not blocked_back and back.x < state.x
    strong = Jackal(world, with_changes(Config(), {"sim.climb_limit_deg": 45.0}).sim)
    over, _ = _drive(strong, start, 1.0, 0.0, 15.0)
    assert over.x > hill.center_m[0] - hill.semi_axes_m[0] + 1.0


def test_trunks_and_the_map_edge_block(world, jackal):
    cx, cy = world.trunk_centers[12]
    state, blocked = _drive(jackal, RobotState(cx - 3.0, cy, 0.0), 1.0, 0.0, 6.0)
    assert blocked
    assert world.trunk_clearance(state.x, state.y) == pytest.approx(jackal.radius_m, abs=0.03)
    edge, blocked = _drive(jackal, RobotState(-30.0, -25.0, math.pi), 1.0, 0.0, 5.0)
    assert blocked and edge.x == pytest.approx(-32.5 + jackal.radius_m, abs=0.03)
    assert jackal.free(-20.0, -25.0) and not jackal.free(cx, cy) and not jackal.free(-32.4, 0.0)
    assert np.isclose(jackal.radius_m, math.hypot(0.255, 0.215))


STEP_LANES = {0.01: -6.0, 0.03: -2.0, 0.05: 2.0, 0.10: 6.0}      # step height (m) -> lane y (m)


@pytest.fixture(scope="module")
def steps_world(tmp_path_factory):
    """Flat ground and, per lane, a 2 x 1.5 m box from x = 0 to 2 m whose top is a step of that height."""
    from core.sim.gazebo import load_gazebo_world

    boxes = "".join(f"<model name='mud_box_{k}'><static>1</static><pose>1 {y} {h / 2} 0 0 0</pose><link name='l'>"
                    f"<collision name='c'><geometry><box><size>2 1.5 {h}</size></box></geometry></collision></link>"
                    "</model>" for k, (h, y) in enumerate(STEP_LANES.items()))
    path = tmp_path_factory.mktemp("steps") / "steps.world"
    path.write_text("<?xml version='1.0'?><sdf version='1.6'><world name='steps'><model name='ground'><static>1"
                    "</static><link name='l'><collision name='c'><geometry><plane><size>20 20</size></plane>"
                    f"</geometry></collision></link></model>{boxes}</world></sdf>")
    return load_gazebo_world(path)


@pytest.mark.parametrize(("step_m", "climbs"), [(0.01, True), (0.03, True), (0.05, True), (0.10, False)])
def test_steps_up_to_max_step_are_climbed_higher_ones_block(steps_world, step_m, climbs):
    jackal = Jackal(steps_world, Config().sim)                     # max_step_m 0.076: 0.78 x the 0.098 m wheel
    start = RobotState(-2.0, STEP_LANES[step_m], 0.0)
    state, blocked = _drive(jackal, start, 1.0, 0.0, 6.0)        # 1 s to 1 m/s, then 1 m/s: x = 3.5 m
    if climbs:                                                     # up the edge at x = 0, over the top, down
        assert not blocked and state.x == pytest.approx(3.5, abs=0.01)
    else:                                                          # head-on: nothing along the edge to keep
        assert blocked and -0.03 < state.x <= 0.0 and state.y == pytest.approx(start.y, abs=1e-9)
        assert state.v == 1.0                                      # slide: the wheels keep turning against it
        stop = Jackal(steps_world, with_changes(Config(), {"sim.contact": "stop"}).sim)
        stopped, _ = _drive(stop, start, 1.0, 0.0, 6.0)
        assert -0.03 < stopped.x <= 0.0 and stopped.v == 0.0      # stop: the step is cancelled, the speed too
    on_top, _ = _drive(jackal, start, 1.0, 0.0, 3.0)              # x = 0.5 m, on the box when it climbed
    assert (float(steps_world.height(on_top.x, on_top.y)) == pytest.approx(step_m, abs=1e-4)) == climbs
    flat = Jackal(steps_world, with_changes(Config(), {"sim.max_step_m": 0.0}).sim)   # the slope rule alone
    assert _drive(flat, start, 1.0, 0.0, 6.0)[0].x < 0.0
