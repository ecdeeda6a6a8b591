"""The mud-entry trace: it reruns a trial bit for bit, finds the entry at the right plan, samples the truth along
the selected direction as computed by hand, and its CLI face rejects bad input with one line and exit 2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from sim_worlds import flat_world, quick_config

import app.cli as cli
from core.sim.trace import VERDICTS, Chosen, PlanRecord, format_trace, trace_trial, verdict
from core.sim.trials import run_trials, trial_specs

MUD = (-1.0, 0.0, 2.0, 4.0)      # centre x, y, size along x, y (m): x -2 .. 0, y -2 .. 2, across the route


@pytest.fixture(scope="module")
def muddy():
    return flat_world(mud=[MUD])


def _spec(world, mode):
    return trial_specs(world, mode=mode, scenario="ahead", trials=1, seed=0, settings=False)[0]


# With every return fitted (the node), the flat ground's far returns put the goal 10 m ahead inside the free range from
# the first plan, so goal mode drives the whole trial; these tests trace LNP choices: returns past rho_g dropped.
FREE = {"geometry__far_points": "free"}


def test_the_traced_trial_is_the_trial_run_trials_runs(muddy):
    config = quick_config(sim__time_limit_s=2.0, **FREE)
    spec = _spec(muddy, "VG")
    trace = trace_trial(spec, muddy, config)
    alone = run_trials([spec], muddy, config)[0]
    assert np.array_equal(trace.result.trajectory, alone.trajectory)
    assert len(trace.plans) == alone.plans == 10
    assert [p.index for p in trace.plans] == list(range(10))
    first = trace.plans[0]
    assert (first.x_m, first.y_m, first.time_s) == (-6.0, 0.0, 0.0) and not first.in_mud
    assert first.chosen is not None and first.chosen.lnp_kind == "VG" and first.chosen.threshold == 16.5
    assert first.in_fov_navigable + first.in_fov_blocked > 0 and first.camera_from_m is not None
    c = first.chosen                                                 # the strip's camera-backed rows beside its score
    assert 0 < c.supported_rows <= c.rows and c.supported_nav_rows <= min(c.supported_rows, c.nav_score) + 1e-9
    json.dumps(trace.to_dict(), allow_nan=False)                     # the --json record is strict JSON


def test_the_entry_is_found_at_its_plan_and_the_ray_shows_the_patch(muddy):
    config = quick_config(sim__time_limit_s=6.0, **FREE)
    trace = trace_trial(_spec(muddy, "G"), muddy, config)
    xy = trace.result.trajectory[:, 1:3]
    inside = (xy[:, 0] >= -2.0) & (xy[:, 0] <= 0.0) & (np.abs(xy[:, 1]) <= 2.0)
    row = int(np.argmax(inside))                                     # the first control period on the patch
    per_plan = round(config.sim.control_rate_hz / config.sim.plan_rate_hz)
    assert inside.any() and len(trace.entries) == 1
    entry = trace.entries[0]
    assert entry.plan == (row - 1) // per_plan and (entry.x_m, entry.y_m) == tuple(xy[row])
    assert -2.0 <= entry.x_m <= -2.0 + config.sim.max_speed_mps / config.sim.control_rate_hz   # one period's step
    assert entry.held_plan == entry.plan and entry.category == "goal"        # near the goal, it heads straight at it
    assert entry.committed_plan == 0 and entry.committed_category == "geometric"   # every G-LNP lay beyond the patch
    checked = 0
    for plan in trace.plans:
        heading = math.radians(plan.heading_deg)
        if plan.in_mud or abs(heading) > math.radians(10):
            continue
        lx, ly = plan.lidar_xy
        by_hand = ((-2.0 - lx) / math.cos(heading), (0.0 - lx) / math.cos(heading))
        assert abs(ly) < 0.5 and len(plan.mud_along_m) == 1
        assert plan.mud_along_m[0] == pytest.approx(by_hand, abs=0.051)   # within one 0.05 m sample
        checked += 1
    assert checked >= entry.plan
    report = format_trace(trace, last=3)
    assert "mud entry 1 at t = " in report and f"during plan {entry.plan} " in report
    assert len(report.splitlines()) == 1 + 1 + 1 + 3 + 1 + 2 + 1             # trial, entry, header, 3 plans, why,
    assert VERDICTS["goal"] in report and VERDICTS["geometric"] in report     # the contact verdict
    assert "score/thr   sup  snav" in report.splitlines()[2]                 # G-Nav: no strip, '-' in the column
    assert report.splitlines()[-1] == "contact verdict: time limit away from any obstacle (0 contact spells before)"


@pytest.fixture
def vgnav(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    return cli.main


@pytest.mark.parametrize(("args", "message"), [
    (["--scenario", "nowhere", "--mode", "VG", "--trace", "0"], "unknown scenario 'nowhere'"),
    (["--mode", "VG", "--trace", "-1"], "trial index -1 is not one of 0..14"),
    (["--mode", "VG", "--trials", "3", "--trace", "3"], "trial index 3 is not one of 0..2"),
    (["--trace", "0"], "choose --mode G, V or VG"),
])
def test_bad_trace_input_exits_2_with_one_line(vgnav, capsys, args, message):
    assert vgnav(["sim", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_cli_trace_prints_every_plan_as_json(vgnav, capsys, tmp_path, muddy):
    world = tmp_path / "muddy.yaml"
    world.write_text(yaml.safe_dump(muddy.spec.model_dump(mode="json")))
    changes = ["sim.time_limit_s=1.0", "sim.terrain_min_cell_m=0.25", "sim.terrain_max_cell_m=1.0",
               "sim.terrain_slope_tol_deg=3.0", "engine.threads=1"]
    assert vgnav(["sim", "--world", str(world), "--scenario", "ahead", "--mode", "G", "--trace", "0", "--json",
                  *(f"--set={c}" for c in changes)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["spec"]["row"] == "G-Nav:ahead" and len(data["plans"]) == data["result"]["plans"] == 5
    assert data["entries"] == [] and data["plans"][0]["mud_along_m"][0][0] > 3.0


def _record(*, in_fov=True, navigable=True, along=((1.0, 3.0),), camera=(0.9, 7.5), camera_mud=(1.0, 3.0),
            kind="VG", score=18.0, costed_as="") -> PlanRecord:
    chosen = Chosen("lnp", kind, azimuth_deg=0.0, elevation_deg=4.1, range_m=5.0, distance_m=5.0, in_fov=in_fov,
                    navigable=navigable, nav_score=score if in_fov else None, threshold=16.5, rows=30,
                    supported_rows=12.0 if in_fov else None, supported_nav_rows=3.5 if in_fov else None, cost=0.2,
                    c_g=0.4, term_dst=0.5, term_dir=0.0, term_elv=1.0, best_in_fov_cost=0.3, costed_as=costed_as)
    return PlanRecord(0, 0.0, 0.0, 0.0, 0.0, False, chosen, 5, 6, 40, (0.0, 0.0), 0.0, 10.0, list(along), *camera,
                      camera_mud)


@pytest.mark.parametrize(("record", "category", "figures"), [
    (_record(in_fov=False), "outside_fov", "cost 0.200 vs best navigable in-FoV LNP cost 0.300"),
    (_record(navigable=False), "non_navigable", "score 18.0 > 16.5 of 30 rows, 12.0 supported (3.5 navigable)"),
    (_record(navigable=False, score=16.5, costed_as="undecided"), "at_threshold",
     "score 16.5 <= 16.5 of 30 rows, 12.0 supported (3.5 navigable), mud on its line 1.0-3.0 m"),
    (_record(), "strip_passed",
     "mud 1.0-3.0 m (score 18.0 > 16.5 of 30 rows, 12.0 supported (3.5 navigable); camera saw mud 1.0-3.0 m)"),
    (_record(along=((0.3, 2.0),), camera_mud=None), "unseen_near", "(0.9 m) and no mud seen in the strip"),
    (_record(along=((0.3, 2.0),)), "strip_passed", "camera saw mud 1.0-3.0 m"),     # seen farther: not unseen
    (_record(along=((6.0, 8.0),)), "off_line", "(1.00 m beside it"),                # mud only past the LNP
    (_record(kind="G"), "geometric", "mud on the line 1.0-3.0 m"),
])
def test_each_verdict_follows_from_its_record(record, category, figures):
    got, line = verdict(record, (2.0, 1.0))
    assert got == category and line.startswith(VERDICTS[category]) and figures in line
