"""The closed-loop step on its own (stub planners, no engine): one rule each for goal, stuck and time limit,
the mud / high-slope accounting, the held target, and no step after the end."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_worlds import FLAT_GOAL, FLAT_START, flat_world, quick_config, ring

from core.lnp import Selection
from core.sim.loop import ClosedLoop, LoopEnded
from core.sim.simulator import Simulator


def _to(x: float, y: float) -> Selection:
    return Selection("goal", None, 0.0, 0.0, 0.0, np.array([x, y, 0.0]), 0.0, "stub: drive there")


NOTHING = Selection("none", None, 0.0, 0.0, 0.0, np.zeros(3), 0.0, "stub: no LNP")


def _loop(world, config, plan, **options) -> ClosedLoop:
    sim = Simulator(world, config, scenario="ahead")
    sim.reset(0)
    return ClosedLoop(sim, plan, config, camera=False, **options)


@pytest.fixture(scope="module")
def worlds():
    """The flat world with a mud patch across the straight route, and the same world with the robot in a pen."""
    return {"mud": flat_world(mud=[(-1.0, 0.0, 2.0, 4.0)]),
            "pen": flat_world(trunks=ring(FLAT_START[:2], 1.1, 10))}


def test_goal_straight_ahead_is_reached_at_the_first_period_within_tolerance(worlds):
    config = quick_config(sim__time_limit_s=30.0)
    loop = _loop(worlds["mud"], config, lambda frame: _to(*FLAT_GOAL))
    assert loop.run() == "goal"
    tol, tr = config.planner.goal_tolerance_m, loop.trajectory
    distances = np.hypot(tr[:, 1] - FLAT_GOAL[0], tr[:, 2] - FLAT_GOAL[1])
    assert distances[-1] <= tol and (distances[:-1] > tol).all()        # it ended at the first one within
    straight = math.dist(FLAT_START[:2], FLAT_GOAL) - tol                 # 9.2 m
    assert loop.path_m == pytest.approx(straight, abs=0.1) and np.abs(tr[:, 2]).max() < 0.01
    assert straight / config.sim.max_speed_mps <= loop.sim.time <= 15.0  # no faster than 1 m/s allows
    assert loop.mud and not loop.high_slope                               # it crossed the patch at x -2 .. 0
    assert loop.plans == math.ceil(loop.ticks / loop.plan_every) and loop.no_lnp_plans == 0
    with pytest.raises(LoopEnded, match="goal"):
        loop.step()


def test_a_robot_that_never_moves_is_stuck_after_exactly_the_timeout(worlds):
    config = quick_config(sim__stuck_timeout_s=2.0)
    loop = _loop(worlds["mud"], config, lambda frame: NOTHING)
    assert loop.run() == "stuck"
    assert loop.ticks == 20 and loop.sim.time == pytest.approx(2.0)       # 2 s at 10 Hz
    assert loop.plans == loop.no_lnp_plans == 10 and loop.path_m == 0.0   # 5 Hz planning, no LNP at all
    assert not loop.mud                                                   # the start is 4 m from the patch


def test_stuck_ends_at_the_first_period_the_rule_holds(worlds):
    """Driving into the pen's trunks: moving for a while, then blocked; stuck where the window first holds."""
    config = quick_config(sim__stuck_timeout_s=1.5, sim__stuck_radius_m=0.3)
    loop = _loop(worlds["pen"], config, lambda frame: _to(*FLAT_GOAL))
    assert loop.run() == "stuck"
    xy, window = loop.trajectory[:, 1:3], loop.stuck_window

    def holds(k: int) -> bool:
        return k >= window and bool((np.hypot(*(xy[k - window:k + 1] - xy[k]).T) < 0.3).all())

    assert holds(loop.ticks) and not any(holds(k) for k in range(loop.ticks))
    assert loop.ticks > window and 0.3 < loop.path_m < 0.5                # it moved first, then the trunks held it
    assert loop.sim.blocked


def test_time_limit_and_the_held_target(worlds):
    """The target is held through planning periods without an LNP; the time limit counts control periods."""
    config = quick_config(sim__time_limit_s=1.9)
    answers = iter([_to(*FLAT_GOAL)] + [NOTHING] * 20)
    loop = _loop(worlds["mud"], config, lambda frame: next(answers))
    steps = [loop.step() for _ in range(10)]
    assert loop.outcome == "time limit" and loop.ticks == 19 and loop.sim.time == pytest.approx(1.9)
    assert [s.ticks for s in steps] == [2] * 9 + [1] and steps[-1].outcome == "time limit"
    assert all(s.outcome is None for s in steps[:-1])
    assert loop.target is not None and loop.target.kind == "goal" and loop.no_lnp_plans == 9
    assert loop.path_m > 0.5                                              # it kept driving on the held target
    assert [s.frame.stamp for s in steps] == pytest.approx([0.2 * i for i in range(10)])


def test_start_within_tolerance_ends_before_any_plan():
    world = flat_world(goal=(FLAT_START[0] + 0.5, FLAT_START[1]))
    loop = _loop(world, quick_config(), lambda frame: pytest.fail("planned after the goal was reached"))
    assert loop.outcome == "goal" and loop.ticks == 0 and loop.plans == 0
    assert loop.trajectory.shape == (1, 4) and loop.goal_distance_m == pytest.approx(0.5)
