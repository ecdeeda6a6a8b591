"""The robot's contact (core/sim/contact.py) against hand-derived cases: it slides along a wall at v cos(angle),
stops in a corner, is deflected round a trunk, keeps nothing head-on; exact footprints (rounded corners); away
from obstacles the two contact models are the same to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_worlds import flat_world, quick_config

from core.config import Config, with_changes
from core.sim.gazebo import load_gazebo_world
from core.sim.gazebo.world import polygon_clearances
from core.sim.robot import Jackal, RobotState
from core.sim.trials import run_trials, trial_specs
from core.sim.world import DEFAULT_WORLD

WALL_6M = DEFAULT_WORLD.parent / "wall" / "wall_6m.world"     # a 1 x 6 m wall centred at the origin
FACE_X = -0.5                                                    # its face toward the start


def _jackal(world, contact: str = "slide") -> Jackal:
    return Jackal(world, with_changes(Config(), {"sim.contact": contact}).sim)


def _drive(jackal, state, seconds, v=1.0, w=0.0, dt=0.1):
    """Rows (x, y, blocked) after every control period."""
    rows = []
    for _ in range(round(seconds / dt)):
        state, blocked = jackal.step(state, v, w, dt)
        rows.append((state.x, state.y, blocked))
    return state, np.array(rows)


@pytest.fixture(scope="module")
def wall():
    return load_gazebo_world(WALL_6M)


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    """The 6 m wall and a second 1 m thick one along x on top of it: an inner corner at (-0.5, 3) facing -x, -y."""
    boxes = {"wall": ((0, 0), (1, 6)), "cap": ((-2.75, 3.5), (6.5, 1))}
    models = "".join(f"<model name='{n}'><static>1</static><pose>{cx} {cy} 0.6 0 0 0</pose><link name='l'>"
                     f"<collision name='c'><geometry><box><size>{sx} {sy} 1.2</size></box></geometry></collision>"
                     "</link></model>" for n, ((cx, cy), (sx, sy)) in boxes.items())
    path = tmp_path_factory.mktemp("corner") / "corner.world"
    path.write_text("<?xml version='1.0'?><sdf version='1.6'><world name='corner'><model name='ground'><static>1"
                    "</static><link name='l'><collision name='c'><geometry><plane><size>30 30</size></plane>"
                    f"</geometry></collision></link></model>{models}</world></sdf>")
    return load_gazebo_world(path)


def test_footprints_are_exact_rectangles_with_rounded_inflation(wall):
    corners = np.array([[[-0.5, -3.0], [0.5, -3.0], [0.5, 3.0], [-0.5, 3.0]]])
    x, y = np.array([3.0, 1.5, 0.0, 0.2, -0.5]), np.array([0.0, 4.0, 0.0, 2.9, -5.0])
    # beside a face: the distance to it; past a corner: to the corner (the half-plane distance said 1.0); inside:
    # minus the distance to the nearest face.
    expected = [2.5, math.hypot(1.0, 1.0), -0.5, -0.1, 2.0]
    assert polygon_clearances(x, y, corners)[:, 0] == pytest.approx(expected, abs=1e-12)
    assert wall.trunk_clearance(x, y) == pytest.approx(expected, abs=1e-9)
    assert wall.obstacle_names() == ["wall"]
    outline = wall.obstacle_outlines()[0]
    assert sorted(map(tuple, np.round(outline, 9))) == sorted(map(tuple, corners[0]))


def test_driving_at_45_deg_into_a_wall_slides_along_it_at_v_cos_45(wall):
    jackal = _jackal(wall)
    r = jackal.radius_m
    state, rows = _drive(jackal, RobotState(-2.0, -1.0, math.radians(45), v=1.0), 3.0)
    contact = rows[:, 2].astype(bool)
    first = int(np.argmax(contact))
    assert first == 16                      # 1.17 m in x to the clearance (x = -0.83 m): 1.65 m at 45 deg, 1 m/s
    along = rows[first + 1:, :2]
    assert np.all(np.abs(along[:, 0] - (FACE_X - r)) < 0.02)        # its centre keeps the clearance to the face
    speeds = np.hypot(*np.diff(along, axis=0).T) / 0.1
    assert speeds == pytest.approx(np.full(len(speeds), math.cos(math.radians(45))), abs=1e-6)
    assert np.all(np.diff(along[:, 1]) > 0) and state.yaw == pytest.approx(math.radians(45))
    # The old model cancels the step: the robot stays where it touched (within one substep).
    _, stopped = _drive(_jackal(wall, "stop"), RobotState(-2.0, -1.0, math.radians(45), v=1.0), 3.0)
    assert np.hypot(*(stopped[-1, :2] - stopped[first + 1, :2])) < 0.03


def test_past_the_wall_s_end_it_rounds_the_corner_and_drives_on(wall):
    state, rows = _drive(_jackal(wall), RobotState(-2.0, 1.0, math.radians(45), v=1.0), 5.0)
    r = wall.robot_radius_m
    assert rows[:, 2].any() and not rows[-10:, 2].any() and state.y > 3.0 + r    # free again, past the wall
    assert state.x > 0.5 and state.v == 1.0 and state.yaw == pytest.approx(math.radians(45))
    assert (wall.trunk_clearance(rows[:, 0], rows[:, 1]) >= r - 1e-9).all()     # never inside the rounded corner


def test_into_a_corner_it_stops(corner):
    jackal = _jackal(corner)
    r = jackal.radius_m
    state, rows = _drive(jackal, RobotState(-2.0, 0.0, math.radians(45), v=1.0), 8.0)
    assert rows[-1, 2]                                               # still pressing
    tail = rows[-20:, :2]
    assert np.ptp(tail, axis=0).max() < 1e-6                         # not moving for the last 2 s
    assert state.x == pytest.approx(FACE_X - r, abs=0.02) and state.y == pytest.approx(3.0 - r, abs=0.02)
    assert (corner.trunk_clearance(rows[:, 0], rows[:, 1]) >= r - 1e-9).all()


def test_a_trunk_deflects_the_robot_tangentially():
    """A trunk at the origin (R 0.35 m), the robot driving east 0.3 m north of its centre: it slides round the
    clearance circle (R + r) at v |sin| of the angle between heading and radius, and drives on at y = R + r."""
    world = flat_world(trunks=[(0.0, 0.0)], start=(-5.0, 0.3, 0.0), goal=(5.0, 0.3))
    jackal = _jackal(world)
    reach = world.spec.trees.radius_m + jackal.radius_m                       # 0.6835 m
    state, rows = _drive(jackal, RobotState(-3.0, 0.3, 0.0, v=1.0), 5.0)
    touching = rows[:, 2].astype(bool)
    assert touching.any() and not touching[-5:].any()
    xy = rows[:, :2]
    assert (np.hypot(*xy[touching].T) == pytest.approx(np.full(touching.sum(), reach), abs=0.02))
    k = int(np.argmax(touching)) + 1                                          # a period wholly in contact
    radial = xy[k] / np.linalg.norm(xy[k])
    speed = np.linalg.norm(xy[k + 1] - xy[k]) / 0.1
    assert speed == pytest.approx(abs(radial[1]), abs=0.05)                  # |sin| = the radius' y part
    assert state.x > 1.0 and state.y == pytest.approx(reach, abs=0.02) and state.yaw == 0.0


def test_head_on_into_a_trunk_keeps_nothing_and_the_map_edge_slides_too():
    world = flat_world(trunks=[(0.0, 0.0)])
    jackal = _jackal(world)
    state, rows = _drive(jackal, RobotState(-3.0, 0.0, 0.0, v=1.0), 5.0)
    assert rows[-1, 2] and np.ptp(rows[-10:, :2], axis=0).max() < 1e-9 and abs(state.y) < 1e-9
    # The map edge (x = 12 m) at 45 deg: along it at v cos 45, its centre r from the edge.
    edge, rows = _drive(jackal, RobotState(10.0, -5.0, math.radians(45), v=1.0), 4.0)
    assert edge.x == pytest.approx(12.0 - jackal.radius_m, abs=0.02)
    assert np.hypot(*(rows[-1, :2] - rows[-2, :2])) / 0.1 == pytest.approx(math.cos(math.radians(45)), abs=1e-6)


def test_a_slope_too_steep_is_cancelled_under_both(world):
    """No face pushes back on a slope: both models stop the robot at the climb limit (it may turn, then cross)."""
    hill = world.spec.terrain.hills[5]
    start = RobotState(hill.center_m[0] - hill.semi_axes_m[0] - 3.0, hill.center_m[1], math.radians(30))
    ends = [_drive(_jackal(world, contact), start, 10.0)[0] for contact in ("slide", "stop")]
    assert ends[0] == ends[1] and ends[0].v == 0.0


def test_away_from_obstacles_the_contact_models_agree_to_the_bit(world):
    """Random commands on the hills, far from trunks: the same states; a closed-loop trial on open flat ground:
    the same trajectory."""
    rng = np.random.default_rng(3)
    commands = rng.uniform((-0.5, -1.0), (1.0, 1.0), (100, 2))
    states = []
    for contact in ("slide", "stop"):
        jackal, state = _jackal(world, contact), RobotState(-20.0, -25.0, 0.3)
        for v, w in commands:
            state, _ = jackal.step(state, v, w, 0.1)
        states.append(state)
    assert states[0] == states[1]
    flat = flat_world()
    trajectories = []
    for contact in ("slide", "stop"):
        config = quick_config(sim__time_limit_s=4.0, sim__contact=contact)
        spec = trial_specs(flat, mode="G", scenario="ahead", trials=1, seed=0, settings=False)[0]
        trajectories.append(run_trials([spec], flat, config)[0].trajectory)
    assert np.array_equal(trajectories[0], trajectories[1]) and len(trajectories[0]) == 41


def test_an_edge_higher_than_max_step_is_a_face_too(tmp_path):
    """A 10 cm high box top (higher than max_step_m, 0.076 m) from x = 0: at 45 deg the robot slides along its
    edge at v cos 45, its centre stopped at the edge (the height test is at the centre)."""
    from core.sim.gazebo import load_gazebo_world

    path = tmp_path / "kerb.world"
    path.write_text("<?xml version='1.0'?><sdf version='1.6'><world name='kerb'><model name='ground'><static>1"
                    "</static><link name='l'><collision name='c'><geometry><plane><size>20 20</size></plane>"
                    "</geometry></collision></link></model><model name='mud_box_kerb'><static>1</static>"
                    "<pose>2 0 0.05 0 0 0</pose><link name='l'><collision name='c'><geometry><box><size>4 12 0.1"
                    "</size></box></geometry></collision></link></model></world></sdf>")
    world = load_gazebo_world(path)
    state, rows = _drive(_jackal(world), RobotState(-1.0, -3.0, math.radians(45), v=1.0), 3.0)
    assert rows[-1, 2] and -0.02 < state.x <= 0.0
    speed = np.hypot(*(rows[-1, :2] - rows[-2, :2])) / 0.1
    assert speed == pytest.approx(math.cos(math.radians(45)), abs=1e-3)
    stopped, _ = _drive(_jackal(world, "stop"), RobotState(-1.0, -3.0, math.radians(45), v=1.0), 3.0)
    assert stopped.y < -1.95 and stopped.v == 0.0              # stop: held where it met the edge (y = -2)


def test_the_map_draws_the_wall_s_rectangle_not_the_circle_round_it(wall, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from core.sim.report import draw_footprints, write_map

    fig, ax = plt.subplots()
    draw_footprints(ax, wall)
    (patch,) = ax.patches
    corners = {tuple(np.round(p, 9)) for p in patch.get_xy()}
    assert corners == {(-0.5, -3.0), (0.5, -3.0), (0.5, 3.0), (-0.5, 3.0)}        # not the 3.04 m disc
    plt.close(fig)
    trunks = flat_world(trunks=[(1.0, 2.0)])
    fig, ax = plt.subplots()
    draw_footprints(ax, trunks)
    ring = ax.patches[0].get_xy()
    assert np.hypot(ring[:, 0] - 1.0, ring[:, 1] - 2.0) == pytest.approx(np.full(len(ring), 0.35))
    plt.close(fig)
    assert write_map(wall, [], tmp_path / "map.png", extent=(-5.0, 5.0, -5.0, 5.0)).stat().st_size > 0
