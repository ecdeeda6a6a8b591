"""The shipped world that poses the paper's question (issue 24 item 1; samples/worlds/mud_detour.yaml, mud_behind):
G-Nav's straight path crosses mud the camera sees, a way round it exists without mud or high slope, and it is the
default of tuning, the live sim and the shipped sample."""

from __future__ import annotations

import heapq
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from core.config import Config, with_changes
from core.io import open_source
from core.sim import STUDY_SCENARIO, STUDY_WORLD, load_world, run_trial, trial_specs
from core.sim.world import DEFAULT_WORLD, shipped_world_for

ROOT = Path(__file__).resolve().parents[1]
CELL_M = 0.2


@pytest.fixture(scope="module")
def study():
    world = load_world(STUDY_WORLD)
    scenario = world.scenario(STUDY_SCENARIO)
    return world, (scenario.start.x_m, scenario.start.y_m), (scenario.goal.x_m, scenario.goal.y_m)


def _straight(world, start, goal, n: int = 4000) -> tuple[float, float]:
    """(length, mud length) of the straight segment, m."""
    t = np.linspace(0.0, 1.0, n)
    x, y = start[0] + (goal[0] - start[0]) * t, start[1] + (goal[1] - start[1]) * t
    length = math.dist(start, goal)
    return length, float(world.in_mud(x, y).mean() * length)


def _way_round(world, start, goal, high_slope_deg: float) -> list[tuple[float, float]] | None:
    """The shortest 8-connected path on a CELL_M grid through cells that are not mud, not steeper than
    high_slope_deg and a robot radius clear of trunks and the map's edge (Dijkstra); None when there is none."""
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1, CELL_M) + CELL_M / 2, np.arange(y0, y1, CELL_M) + CELL_M / 2
    gx, gy = np.meshgrid(xs, ys)                                            # [rows, cols]
    radius = world.robot_radius_m
    free = ~world.in_mud(gx, gy) & (world.slope_deg(gx, gy) <= high_slope_deg) & \
        (world.trunk_clearance(gx, gy) >= radius) & world.inside(gx, gy, radius)

    def cell(p):
        return int((p[1] - y0) // CELL_M), int((p[0] - x0) // CELL_M)

    source, target = cell(start), cell(goal)
    best, previous, queue = {source: 0.0}, {}, [(0.0, source)]
    steps = [(di, dj, math.hypot(di, dj) * CELL_M) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    while queue:
        cost, here = heapq.heappop(queue)
        if here == target:
            path = [here]
            while path[-1] in previous:
                path.append(previous[path[-1]])
            return [(xs[j], ys[i]) for i, j in reversed(path)]
        if cost > best[here]:
            continue
        for di, dj, step in steps:
            i, j = here[0] + di, here[1] + dj
            inside = 0 <= i < free.shape[0] and 0 <= j < free.shape[1]
            if inside and free[i, j] and cost + step < best.get((i, j), 1e18):
                best[(i, j)] = cost + step
                previous[(i, j)] = here
                heapq.heappush(queue, (cost + step, (i, j)))
    return None


def test_the_straight_path_crosses_mud_and_a_way_round_exists(study) -> None:
    world, start, goal = study
    length, mud = _straight(world, start, goal)
    assert mud >= 5.0 and length < 25.0                                   # 6.4 of 23.4 m
    high_slope = Config().sim.high_slope_deg
    path = _way_round(world, start, goal, high_slope)
    assert path is not None
    xy = np.array(path)
    assert not world.in_mud(xy[:, 0], xy[:, 1]).any() and world.slope_deg(xy[:, 0], xy[:, 1]).max() <= high_slope
    detour = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
    assert detour < 1.5 * length, detour                                  # round the patch, not the world
    # Without the mud layer the search would take the straight line: the patch is what it goes round.
    assert detour > length + 0.5


def test_it_is_the_default_of_tuning_the_live_sim_and_the_sample(study) -> None:
    from app.commands import serve_cmd, tune_cmd
    from app.rest.routes_tune import TuneStart

    _, _, goal = study
    assert shipped_world_for(STUDY_SCENARIO) == STUDY_WORLD and shipped_world_for("paper_hsg") == DEFAULT_WORLD
    assert tune_cmd.DEFAULT_SCENARIO == serve_cmd.DEFAULT_SIM == STUDY_SCENARIO
    assert TuneStart(params=["planner.k_nav=0.5:0.9"]).scenarios == [STUDY_SCENARIO]
    sys.path.insert(0, str(ROOT / "samples"))
    from make_samples import MUD_IN_VIEW, mud_share

    with open_source("sample", progress=False) as sample:
        first = sample[0]
        assert mud_share(first) >= MUD_IN_VIEW                            # the first frame a user sees shows mud
        assert tuple(first.goal) == goal                                  # a drive of the study scenario


def _trial(world, mode: str, k_nav: float | None = None, *, on_frame=None):
    spec = trial_specs(world, mode=mode, scenario=STUDY_SCENARIO, trials=1, seed=0)[0]
    config = with_changes(Config(), {"sim.time_limit_s": 60.0} | ({"planner.k_nav": k_nav} if k_nav else {}))
    return run_trial(spec, world, config, on_frame=on_frame)


@pytest.mark.slow
def test_g_nav_drives_through_mud_its_camera_saw_first(study) -> None:
    world, _, _ = study
    seen: list[float] = []

    def frame_seen(i: int, frame) -> None:
        mud = frame.class_names.index("mud")
        if frame.labels is not None and (frame.labels == mud).mean() > 0.01:
            seen.append(frame.stamp)

    result = _trial(world, "G", on_frame=frame_seen)
    assert result.outcome == "goal" and result.mud and not result.high_slope
    t = result.trajectory
    entered = t[np.argmax(world.in_mud(t[:, 1], t[:, 2])), 0]
    assert seen and seen[0] < entered - 0.5                               # in view before it drove in


@pytest.mark.slow
def test_vg_navs_k_nav_decides_whether_it_goes_round(study) -> None:
    """With the reference's k_nav 0.5 VG-Nav turns to the goal as G-Nav does and crosses the patch; with k_nav 0.9
    it keeps to what its camera sees, turns wide and reaches the goal round the patch."""
    world, _, _ = study
    low, high = _trial(world, "VG", 0.5), _trial(world, "VG", 0.9)
    assert low.outcome == "goal" and low.mud
    assert high.outcome == "goal" and not high.mud and not high.high_slope and high.path_m > low.path_m
