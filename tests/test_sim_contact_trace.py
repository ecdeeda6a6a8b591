"""The trace's contact verdicts (core/sim/contact_trace.py) on hand-made trajectories along the 6 m wall, and on
a traced closed-loop trial into a trunk under each contact model."""

from __future__ import annotations

import numpy as np
import pytest
from sim_worlds import flat_world, quick_config

from core.config import Config
from core.sim.contact_trace import CONTACT_VERDICTS, contact_report, format_contact
from core.sim.gazebo import load_gazebo_world
from core.sim.robot import Jackal
from core.sim.trace import PlanRecord, trace_trial
from core.sim.trials import TrialResult, trial_specs
from core.sim.world import DEFAULT_WORLD


@pytest.fixture(scope="module")
def wall():
    return load_gazebo_world(DEFAULT_WORLD.parent / "wall" / "wall_6m.world")


def _result(xy: np.ndarray, outcome: str) -> TrialResult:
    t = np.arange(len(xy)) * 0.1
    trajectory = np.column_stack([t, xy, np.zeros(len(xy))])
    return TrialResult(row="G-Nav:straight", mode="G", scenario="straight", index=0, seed=0, start=(-12, 0, 0),
                       goal=(8.0, 0.0), success=outcome == "goal", outcome=outcome, path_m=0.0, time_s=float(t[-1]),
                       mean_speed_mps=0.0, max_speed_mps=1.0, mud=False, high_slope=False, stuck=outcome == "stuck",
                       goal_distance_m=1.0, plans=0, no_lnp_plans=0, engine_ms=0.0, render_ms=0.0,
                       trajectory=trajectory)


def _plan(t: float, x: float, y: float, heading_deg: float) -> PlanRecord:
    return PlanRecord(0, t, x, y, 0.0, False, None, 0, 0, 0, (x, y), heading_deg, 5.0, [], None, None, None)


def _approach(face_x: float) -> np.ndarray:
    """Driving east along y = 0 from x = -5 m to the face's clearance, 0.1 m a period."""
    x = np.arange(-5.0, face_x, 0.1)
    return np.column_stack([x, np.zeros_like(x)])


def test_shuttling_along_the_face_to_the_time_limit(wall):
    jackal = Jackal(wall, Config().sim)
    face_x = -0.5 - jackal.radius_m - 0.005                          # 5 mm off the face's clearance
    # Along the face: up to y = 2, down to y = -2, up to 2 again, down to 0 (0.1 m a period): 3 reversals, 4 m.
    ys = np.concatenate([np.arange(0, 2, 0.1), np.arange(2, -2, -0.1), np.arange(-2, 2, 0.1), np.arange(2, 0, -0.1)])
    xy = np.concatenate([_approach(face_x), np.column_stack([np.full_like(ys, face_x), ys])])
    t0 = len(_approach(face_x)) * 0.1
    headings = [90.0, 90.0, -90.0, -90.0, 90.0, -90.0]                  # the target's side: + along (+y), - along
    plans = [_plan(t0 + 1.0 * k, face_x, 0.0, h) for k, h in enumerate(headings)]
    report = contact_report(_result(xy, "time limit"), plans, wall, jackal)
    assert len(report.spells) == 1 and report.category == "shuttles"
    spell = report.spells[0]
    assert spell.obstacle == "wall" and spell.face_deg == pytest.approx(180.0, abs=0.5)
    assert spell.reversals == 3 and spell.span_m == pytest.approx(4.0, abs=0.11)
    assert spell.plans == 6 and spell.target_switches == 3           # + + - - + -: three changes of side
    assert spell.start_s == pytest.approx(t0, abs=0.11) and spell.end_s == pytest.approx((len(xy) - 1) * 0.1)
    assert report.verdict.startswith(CONTACT_VERDICTS["shuttles"] + " of wall (normal 180 deg): 3 reversals over 4.0 m")
    assert format_contact(report)[-1] == f"contact verdict: {report.verdict}"


def test_pressed_against_the_face_until_stuck_and_reached_after_sliding(wall):
    jackal = Jackal(wall, Config().sim)
    face_x = -0.5 - jackal.radius_m - 0.005
    pressed = np.concatenate([_approach(face_x), np.tile([face_x, 0.3], (100, 1))])
    report = contact_report(_result(pressed, "stuck"), [], wall, jackal)
    assert report.category == "pressed" and report.spells[0].reversals == 0
    assert report.verdict.startswith(CONTACT_VERDICTS["pressed"] + " of wall (normal 180 deg) for the last 9.9 s")
    assert "until the stuck rule held" in report.verdict
    # Sliding up the face to its end, round the corner and on to the goal: one spell, reached.
    ys, xs = np.arange(0.0, 3.05, 0.1), np.arange(face_x, 5.0, 0.1)       # up to the corner (y = 3), then on
    slid = np.concatenate([_approach(face_x), np.column_stack([np.full_like(ys, face_x), ys]),
                           np.column_stack([xs, np.full_like(xs, 3.5)])])
    report = contact_report(_result(slid, "goal"), [], wall, jackal)
    assert report.category == "reached" and len(report.spells) == 1
    assert report.verdict == "reached the goal after 1 contact spell, 3.0 m slid along faces"
    away = contact_report(_result(_approach(-3.0), "stuck"), [], wall, jackal)
    assert away.category == "stuck_free" and away.spells == []


@pytest.mark.parametrize(("contact", "category"), [("stop", "pressed"), ("slide", "reached")])
def test_a_traced_trial_into_a_trunk_is_pressed_under_stop_and_slides_past_under_slide(contact, category):
    """A trunk 0.2 m off the straight line 4 m ahead: stop pins the robot to its side, slide takes it round."""
    world = flat_world(trunks=[(-2.0, 0.2)])
    config = quick_config(sim__time_limit_s=25.0, sim__stuck_timeout_s=4.0, sim__contact=contact)
    trace = trace_trial(trial_specs(world, mode="G", scenario="ahead", trials=1, seed=0, settings=False)[0],
                        world, config)
    assert trace.contact.category == category, trace.contact.verdict
    assert trace.contact.spells and trace.contact.spells[0].obstacle == "tree 0"
    assert trace.to_dict()["contact"]["category"] == category
