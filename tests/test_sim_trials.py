"""Closed-loop trials: specs and jitter, a short run and its determinism, outcomes on hand-built worlds (goal
straight ahead, a pen that must end stuck, mud on the route or not), Table I metrics and claims, reports."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from sim_worlds import FLAT_GOAL, FLAT_START, flat_world, quick_config, ring

from core.config import Config, with_changes
from core.errors import ConfigError
from core.sim.report import report_data, write_json, write_map
from core.sim.table import claims, format_table, summarize
from core.sim.trials import TrialResult, jittered_start, run_trial, run_trials, trial_specs
from core.sim.world import world_from_dict


@pytest.fixture(scope="module")
def short():
    """A coarse mesh and a 3 s time limit: enough to see the loop work."""
    return with_changes(Config(), {"sim.terrain_min_cell_m": 0.125, "sim.terrain_slope_tol_deg": 2.0,
                                   "sim.time_limit_s": 3.0})


def test_specs_follow_table_1(world):
    specs = trial_specs(world, mode="all", scenario="paper_hsg", trials=2, seed=7)
    assert [(s.row, s.mode, s.scenario) for s in specs[::2]] == [
        ("G-Nav", "G", "paper_hsg"), ("V-Nav:HSG", "V", "paper_hsg"), ("V-Nav:Flat", "V", "paper_flat"),
        ("VG-Nav", "VG", "paper_hsg")]
    assert specs[4].start[2] == pytest.approx(math.pi, abs=1e-6)        # paper_flat faces west
    custom = trial_specs(world, mode="VG", scenario="paper_hsg", trials=1, seed=0, start=(0.0, -20.0, 0.0),
                         goal=(5.0, -25.0))
    assert custom[0].row == "VG-Nav:custom" and custom[0].goal == (5.0, -25.0)
    with pytest.raises(ConfigError, match="positive"):
        trial_specs(world, mode="G", scenario="paper_hsg", trials=0, seed=0)
    with pytest.raises(ConfigError, match="unknown mode"):
        trial_specs(world, mode="X", scenario="paper_hsg", trials=1, seed=0)


def test_jitter_is_bounded_and_seeded(world):
    config = Config()
    specs = trial_specs(world, mode="G", scenario="paper_hsg", trials=20, seed=0)
    starts = np.array([jittered_start(world, s, config) for s in specs])
    nominal = np.array(specs[0].start)
    assert np.abs(starts[:, :2] - nominal[:2]).max() <= config.sim.start_jitter_m
    assert np.abs(starts[:, 2] - nominal[2]).max() <= math.radians(config.sim.start_jitter_deg)
    assert len({tuple(s) for s in starts}) == 20
    assert np.array_equal(starts[3], jittered_start(world, specs[3], config))


def test_short_trial_runs_and_reruns_identically(world, short):
    spec = trial_specs(world, mode="G", scenario="paper_hsg", trials=1, seed=5)[0]
    before = torch.get_num_threads()
    try:
        a, b = run_trials([spec, spec], world, with_changes(short, {"engine.threads": 1}))   # 1 thread: shared CPUs
    finally:
        torch.set_num_threads(before)
    assert a.outcome == "time limit" and not a.success and a.time_s == pytest.approx(3.0)
    assert a.plans == 15 and a.path_m > 1.0                              # 5 Hz planning, moving
    assert np.allclose(a.trajectory, b.trajectory, rtol=0, atol=1e-9)
    assert a.trajectory.shape == (31, 4)                                 # 10 Hz control, t = 0 .. 3 s


def test_scenario_settings_ride_with_the_trials(world, short):
    specs = trial_specs(world, mode="all", scenario="paper_hsg", trials=1, seed=0)
    assert {s.settings for s in specs} == {(("planner.k_nav", 0.7),)}          # both paper scenarios
    for options in ({"keep": {"planner.k_nav"}}, {"settings": False}):             # the caller's, or none
        assert trial_specs(world, mode="VG", scenario="paper_hsg", trials=1, seed=0, **options)[0].settings == ()
    data = world.spec.model_dump(mode="json")
    data["scenarios"]["paper_hsg"]["settings"] = [{"path": "sim.time_limit_s", "value": 1.0, "source": "test"}]
    timed = world_from_dict(data)
    spec = trial_specs(timed, mode="G", scenario="paper_hsg", trials=1, seed=0)[0]
    cfg = with_changes(short, {"engine.threads": 1})
    result = run_trials([spec], timed, cfg)[0]
    assert result.time_s == pytest.approx(1.0) and result.settings == {"sim.time_limit_s": 1.0}   # applied
    kept = trial_specs(timed, mode="G", scenario="paper_hsg", trials=1, seed=0, keep={"sim.time_limit_s"})[0]
    assert run_trials([kept], timed, cfg)[0].time_s == pytest.approx(3.0)                       # the caller's wins
    summary = summarize([result])
    assert summary["G-Nav"]["settings"] == {"sim.time_limit_s": 1.0}
    assert "scenario paper_hsg: sim.time_limit_s = 1.0 (test)" in format_table(summary, timed)


def _one(world, config, **options) -> TrialResult:
    """One G-Nav trial of the world's 'ahead' scenario (run_trials gives the torch thread count back)."""
    spec = trial_specs(world, mode="G", scenario="ahead", trials=1, seed=0, settings=False, **options)[0]
    return run_trials([spec], world, config)[0]


def test_goal_straight_ahead_on_flat_ground_is_reached():
    """Flat ground, the goal 10 m ahead, a mud patch 6 m off the route: reached along the straight line."""
    config = quick_config(sim__time_limit_s=30.0)
    result = _one(flat_world(mud=[(-1.0, 6.0, 2.0, 4.0)]), config)
    tol = config.planner.goal_tolerance_m
    straight = math.dist(FLAT_START[:2], FLAT_GOAL) - tol                       # 9.2 m to the tolerance circle
    assert result.outcome == "goal" and result.success and not result.stuck
    assert straight / config.sim.max_speed_mps <= result.time_s <= 20.0        # 1 m/s at most; 200 periods
    assert result.path_m == pytest.approx(straight, rel=0.02)
    assert np.abs(result.trajectory[:, 2]).max() < 0.1                          # it kept to the line y = 0
    assert tol - config.sim.max_speed_mps / config.sim.control_rate_hz <= result.goal_distance_m <= tol
    assert not result.mud and not result.high_slope and result.no_lnp_plans == 0


def test_mud_on_the_route_is_counted():
    """The same route with the patch across it (x -2 .. 0 m); the time limit ends the run past it."""
    result = _one(flat_world(mud=[(-1.0, 0.0, 2.0, 4.0)]), quick_config(sim__time_limit_s=8.0))
    x = result.trajectory[:, 1]
    assert result.mud and result.outcome == "time limit" and x[-1] > 0.0       # it crossed the whole patch


def test_a_robot_penned_in_by_trunks_ends_stuck_at_the_timeout():
    """Trunks all round the start (free disc 0.83 m across, less than the 1 m stuck radius), the goal outside:
    whatever the robot does, the stuck rule holds first after exactly sim.stuck_timeout_s."""
    config = quick_config(sim__stuck_timeout_s=3.0, sim__stuck_radius_m=1.0, sim__time_limit_s=20.0)
    result = _one(flat_world(trunks=ring(FLAT_START[:2], 1.1, 10)), config)
    assert result.outcome == "stuck" and result.stuck and not result.success
    assert result.time_s == pytest.approx(3.0) and result.trajectory.shape == (31, 4)
    # the node's patterns find no G-LNP among the trunks, and without one it tries no goal mode: the robot stays
    assert result.plans == result.no_lnp_plans == 15 and result.path_m == 0.0


def _fake(row, mode, i, success, mud, slope, path=25.0, stuck=False):
    return TrialResult(row=row, mode=mode, scenario="paper_hsg", index=i, seed=0, start=(15.0, -4.0, -1.57),
                       goal=(-4.0, -16.0), success=success, outcome="goal" if success else
                       ("stuck" if stuck else "time limit"), path_m=path, time_s=30.0, mean_speed_mps=0.8,
                       max_speed_mps=1.0, mud=mud, high_slope=slope, stuck=stuck, goal_distance_m=0.7, plans=150,
                       no_lnp_plans=0, engine_ms=50.0, render_ms=20.0, trajectory=np.zeros((2, 4)))


def test_summary_claims_and_table(world):
    results = ([_fake("G-Nav", "G", i, True, True, False, path=22.0 + 0.1 * i) for i in range(15)]
               + [_fake("V-Nav:HSG", "V", i, False, False, i < 9, stuck=True) for i in range(15)]
               + [_fake("VG-Nav", "VG", i, True, i == 0, False, path=29.0) for i in range(14)]
               + [_fake("VG-Nav", "VG", 14, True, False, False, path=40.0)])     # too long: > 1.5 x 22.5 m
    summary = summarize(results)
    g = summary["G-Nav"]
    assert g["reached"] == 15 and g["avoid_mud"] == 0.0 and g["avoid_slope"] == 1.0
    assert g["path_m"]["mean"] == pytest.approx(22.7) and g["path_m"]["std"] == pytest.approx(
        np.std([22.0 + 0.1 * i for i in range(15)], ddof=1))
    assert summary["V-Nav:HSG"]["path_m"] is None and summary["V-Nav:HSG"]["stuck"] == 15
    assert summary["V-Nav:HSG"]["avoid_slope"] == pytest.approx(6 / 15)
    verdicts = {c["claim"]: (c["count"], c["holds"]) for c in claims(summary, results)}
    assert verdicts == {
        "VG-Nav reaches the goal, avoids mud and high slope, path <= 1.5 x straight line": (13, False),
        "G-Nav avoids high slope": (15, True),
        "G-Nav crosses the mud on its straight path in most trials": (15, True),
        "V-Nav facing the hill enters high-slope ground in most trials": (9, True)}
    scenario = [_fake("VG-Nav:launch_detour", "VG", i, True, False, False, path=25.0) for i in range(3)]
    assert [(c["row"], c["count"], c["needed"], c["holds"]) for c in claims(summarize(scenario), scenario)] == [
        ("VG-Nav:launch_detour", 3, 3, True)]                     # a world's own scenario gets the mode's claims
    table = format_table(summary, world)
    assert "22.70 +/- 0.45 | 22.54 +/- 0.15" in table
    assert "V-Nav:HSG" in table and "40% | 0%" in table


def test_report_files(world, tmp_path):
    results = [_fake("G-Nav", "G", 0, True, True, False)]
    results[0].trajectory = np.array([[0.0, 15.0, -4.0, -1.57], [1.0, 14.0, -5.0, -2.0]])
    summary = summarize(results)
    data = report_data(results, summary, claims(summary, results), world, Config(), extra={"wall_s": 1.0})
    path = write_json(data, tmp_path / "report.json")
    loaded = json.loads(path.read_text())
    assert loaded["trials"][0]["trajectory"][1] == [1.0, 14.0, -5.0, -2.0]
    assert loaded["summary"]["G-Nav"]["reached"] == 1 and loaded["config_changes"] == {}
    figure = write_map(world, results, tmp_path / "map.png", cell_m=0.5)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_vg_nav_closed_loop_trial(world):
    """One full VG-Nav trial of the paper's scenario with the default config (about a minute)."""
    spec = trial_specs(world, mode="VG", scenario="paper_hsg", trials=1, seed=0)[0]
    cfg = Config()
    result = run_trial(spec, world, cfg)
    assert result.outcome == "goal" and result.plans > 20 and result.path_m > 3.0
    x, y = result.trajectory[:, 1:3].T
    assert result.mud == bool(world.in_mud(x, y).any())                                # the flags are the
    assert result.high_slope == bool((world.slope_deg(x, y) > cfg.sim.high_slope_deg).any())   # trajectory's
    assert result.path_m == pytest.approx(np.hypot(np.diff(x), np.diff(y)).sum())
    end = math.dist((x[-1], y[-1]), spec.goal)
    assert (end <= cfg.planner.goal_tolerance_m) == (result.outcome == "goal")


@pytest.mark.slow
def test_parallel_workers_give_the_same_trials(world, short):
    """Two worker processes (spawned, one thread each) reproduce the in-process trials exactly."""
    specs = trial_specs(world, mode="G", scenario="paper_hsg", trials=2, seed=1)
    config = with_changes(short, {"engine.threads": 1})
    before = torch.get_num_threads()
    try:
        serial = run_trials(specs, world, config)
    finally:
        torch.set_num_threads(before)
    parallel = run_trials(specs, world, config, workers=2)
    for a, b in zip(serial, parallel, strict=True):
        assert (a.row, a.index) == (b.row, b.index)
        assert np.array_equal(a.trajectory, b.trajectory)
