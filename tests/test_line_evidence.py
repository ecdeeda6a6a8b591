"""What the camera labelled along a line, and the world's truth along it: hand-placed points, the synthetic
scene's mud strip, and a hand-made world's mud box."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_worlds import flat_world

from core.config import Config
from core.frame import Frame
from core.line_evidence import NO_DATA, Line, camera_along, runs
from core.sim.along import truth_along
from core.synthetic import Scene, make_frame
from core.transforms import R_LINK_OPTICAL
from core.visual import NavImage, navigability_image


def test_runs_split_at_every_change():
    assert runs(np.array([1, 1, 2, 2, 2, 1])) == [(0, 2, 1), (2, 5, 2), (5, 6, 1)]
    assert runs(np.array([])) == []


def test_line_toward_a_point_samples_the_horizontal_ray():
    T = np.eye(4)
    T[:3, 3] = (1.0, 2.0, 0.5)
    line = Line.toward(T, np.array([4.0, 6.0, 0.0]), step_m=1.0)                # 3-4-5: reach 5 m
    assert line.reach_m == pytest.approx(5.0) and line.s.tolist() == [0, 1, 2, 3, 4, 5]
    assert np.allclose(line.xy()[-1], (4.0, 6.0)) and np.allclose(line.xy()[1], (1.6, 2.8))


def _points_frame() -> Frame:
    """A camera at the world origin looking along +x (optical z), a 1 x 5 organized cloud of hand-placed points."""
    world = np.array([[1.0, 0.0, -0.3], [1.04, 0.1, -0.3], [2.0, 0.05, -0.2], [2.0, 0.4, -0.2], [3.0, 0.0, -0.1]])
    T_base_camera = np.eye(4)
    T_base_camera[:3, :3] = R_LINK_OPTICAL
    optical = world @ R_LINK_OPTICAL             # R^T p for row vectors: the points in the optical frame
    labels = np.array([[1, 0, 0, 1, 1]])         # 0 grass, 1 mud
    return Frame(np.zeros((10, 3), np.float32), camera_points=optical.reshape(1, 5, 3).astype(np.float32),
                 labels=labels, class_names=("grass", "mud"), T_base_camera=T_base_camera)


def test_camera_along_bins_the_points_near_the_line_by_hand():
    frame = _points_frame()
    nav = NavImage(np.where(frame.labels == 0, 255, 0).astype(np.uint8), "labels", ())
    line = Line((0.0, 0.0), 0.0, 0.0, 4.0, 1.0)
    along = camera_along(frame, nav, line, half_width_m=0.2)
    # 1 m: mud and grass (a tie: navigable; the class by count order), 2 m: grass (0.4 m off the line is left
    # out), 3 m: mud, 0 and 4 m: nothing
    assert along.navigable.tolist() == [NO_DATA, 1, 1, 0, NO_DATA]
    assert along.class_id.tolist() == [NO_DATA, 0, 0, 1, NO_DATA]
    assert np.allclose(along.z[1:4], [-0.3, -0.2, -0.1]) and np.isnan(along.z[[0, 4]]).all()
    assert along.intervals() == [(0.0, 0.0, "no data"), (1.0, 2.0, "grass"), (3.0, 3.0, "mud"),
                                 (4.0, 4.0, "no data")]
    # every 0.5 m: the unseen samples at 1.5 and 2.5 m lie between seen ones, one step (<= 0.6 m) wide, and take
    # their nearer (on a tie the nearer) side; with fill_m 0.4 they stay unseen
    fine = camera_along(frame, nav, Line((0.0, 0.0), 0.0, 0.0, 4.0, 0.5), half_width_m=0.2)
    assert fine.navigable.tolist() == [NO_DATA, NO_DATA, 1, 1, 1, 1, 0, NO_DATA, NO_DATA]
    assert np.allclose(fine.z[2:7], [-0.3, -0.3, -0.2, -0.2, -0.1])
    kept = camera_along(frame, nav, Line((0.0, 0.0), 0.0, 0.0, 4.0, 0.5), half_width_m=0.2, fill_m=0.4)
    assert kept.navigable.tolist() == [NO_DATA, NO_DATA, 1, NO_DATA, 1, NO_DATA, 0, NO_DATA, NO_DATA]


def test_camera_along_the_synthetic_mud_strip():
    frame = make_frame()                          # mud from 0.8 m to 12 m ahead, 5 m wide
    nav = navigability_image(frame, Config().visual.segmenter)
    straight = camera_along(frame, nav, Line.toward(frame.T_world_lidar, np.array([6.0, 0.0, 0.0])))
    s = straight.line.s
    seen = straight.navigable != NO_DATA
    assert seen[(s > 1.5) & (s < 6.0)].all() and not seen[s < 0.3].all()   # the camera sees the ground from ~1 m
    assert (straight.navigable[seen & (s > 1.0)] == 0).all()
    assert {name for _, _, name in straight.intervals()} <= {"mud", "grass", "no data"}
    clean = make_frame(Scene(mud_ahead=False))
    grass = camera_along(clean, navigability_image(clean, Config().visual.segmenter), straight.line)
    assert (grass.navigable[grass.navigable != NO_DATA] == 1).all()


def test_truth_along_finds_the_mud_box_and_the_slope():
    world = flat_world(mud=[(-1.0, 0.0, 2.0, 4.0)])          # x -2 .. 0 across the line
    line = Line((-6.0, 0.0), 0.0, 0.0, 8.0, 0.05)
    truth = truth_along(world, line, high_slope_deg=15.0)
    assert truth.intervals(of="mud") == [(pytest.approx(4.0, abs=0.051), pytest.approx(6.0, abs=0.051), "mud")]
    assert not (truth.slope_deg > 0.1).any() and set(truth.kind) == {"mud", "clear"}
    steep = truth_along(world, line, high_slope_deg=-1.0)   # every slope above -1 deg: all high, mud wins
    assert [k for _, _, k in steep.intervals()] == ["high slope", "mud", "high slope"]
    assert math.isclose(truth.z[0], float(world.height(-6.0, 0.0)))
