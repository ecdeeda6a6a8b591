"""`vgnav sim`: bad input is one line and exit 2; a tiny run prints one JSON object and writes its files."""

from __future__ import annotations

import json

import pytest

import app.cli as cli


@pytest.fixture
def vgnav(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))     # the other commands are not needed here
    return cli.main


@pytest.mark.parametrize(("args", "message"), [
    (["--trials", "0"], "--trials: '0' is not a positive whole number"),
    (["--trials", "-2"], "--trials: '-2' is not a positive whole number"),
    (["--scenario", "nowhere"], "unknown scenario 'nowhere'"),
    (["--start", "2.393,-5.187,0"], "start (2.39, -5.19) is inside tree 12"),
    (["--start", "40,0,0"], "start (40.00, 0.00) is off the map"),
    (["--start", "-40,0,0"], "start (-40.00, 0.00) is off the map"),      # a leading minus is a value here
    (["--goal", "-99,0"], "goal (-99.00, 0.00) is off the map"),
    (["--start", "1,2"], "--start: '1,2' is not X,Y,YAW"),
    (["--goal", "0,99"], "goal (0.00, 99.00) is off the map"),
    (["--set", "planner.k_nav=3"], "planner.k_nav = 3"),
    (["--set", "sim.nothing=1"], "unknown parameter 'sim.nothing'"),
    (["--world", "no/such/world.yaml"], "cannot read world file"),
])
def test_bad_input_exits_2_with_one_line(vgnav, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(vgnav(["sim", *args]))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_wrong_world_field_exits_2(vgnav, capsys, tmp_path):
    bad = tmp_path / "world.yaml"
    bad.write_text("name: w\nterrain: {x_range_m: [0, 1]}\n")
    assert vgnav(["sim", "--world", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "terrain.y_range_m: missing field" in err and "Traceback" not in err


def test_tiny_run_prints_one_json_object(vgnav, capsys, tmp_path):
    out = tmp_path / "sim"
    code = vgnav(["sim", "--mode", "G", "--trials", "1", "--json", "--out", str(out), "--set", "sim.time_limit_s=2",
                  "--set", "sim.terrain_min_cell_m=0.25", "--set", "sim.terrain_slope_tol_deg=3"])
    assert code == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert [t["row"] for t in data["trials"]] == ["G-Nav"]
    assert {"mode", "success", "path_m", "mud", "high_slope", "stuck"} <= set(data["trials"][0])
    assert data["summary"]["G-Nav"]["trials"] == 1
    assert data["summary"]["G-Nav"]["settings"] == {"planner.k_nav": 0.7}      # paper_hsg's documented setting
    report = json.loads((out / "report.json").read_text())
    assert report["scenario_settings"]["paper_hsg"][0]["path"] == "planner.k_nav"
    assert (out / "report.json").exists() and (out / "map.png").exists()
    assert "[1/1] G-Nav #0" in captured.err


def test_user_settings_beat_scenario_settings(vgnav, capsys, tmp_path):
    base = ["sim", "--mode", "G", "--trials", "1", "--json", "--out", str(tmp_path), "--set", "sim.time_limit_s=1",
            "--set", "sim.terrain_min_cell_m=0.25", "--set", "sim.terrain_slope_tol_deg=3"]
    assert vgnav([*base, "--set", "planner.k_nav=0.6"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["G-Nav"]["settings"] == {}
    assert vgnav([*base, "--no-scenario-settings"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["G-Nav"]["settings"] == {}


def test_record_writes_frames_and_a_ros2_bag(vgnav, capsys, tmp_path):
    from core.io import open_source

    record = tmp_path / "run"
    code = vgnav(["sim", "--mode", "G", "--trials", "1", "--out", str(tmp_path / "out"), "--record", str(record),
                  "--record-every", "2", "--set", "sim.time_limit_s=2", "--set", "sim.terrain_min_cell_m=0.25",
                  "--set", "sim.terrain_slope_tol_deg=3"])
    assert code == 0
    frames = open_source(record / "frames")
    bag = open_source(record / "bag", progress=False)
    assert len(frames) == len(bag) == 5                                 # 10 planning frames, every 2nd
    assert frames[0].meta["lidar_shape"] == [16, 1800] and frames[0].rgb is not None   # recorded with the camera
    assert (frames[1].labels == bag[1].labels).all()
    assert "recorded 5 frames" in capsys.readouterr().err
    assert vgnav(["sim", "--mode", "G", "--trials", "1", "--record", str(record)]) == 2   # not empty: refused


def _world_with_sensors(tmp_path, profile: str):
    import yaml

    from core.sim.world import DEFAULT_WORLD

    data = yaml.safe_load(DEFAULT_WORLD.read_text())
    data["scenarios"]["paper_hsg"]["sensors"] = profile
    path = tmp_path / "world.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_scenario_runs_with_its_own_sensor_profile_unless_sensors_is_given(vgnav, capsys, tmp_path):
    world = _world_with_sensors(tmp_path, "reference_gazebo")
    base = ["sim", "--world", str(world), "--mode", "G", "--trials", "1", "--json", "--out", str(tmp_path / "o"),
            "--set", "sim.time_limit_s=1", "--set", "sim.terrain_min_cell_m=0.25",
            "--set", "sim.terrain_slope_tol_deg=3"]
    assert vgnav(base) == 0
    settings = json.loads(capsys.readouterr().out)["summary"]["G-Nav"]["settings"]
    assert settings["sim.lidar_max_range_m"] == 6.0 and settings["sim.camera_width_px"] == 640
    assert settings["planner.k_nav"] == 0.7                      # the scenario's own setting, over its profile
    report = json.loads((tmp_path / "o" / "report.json").read_text())["scenario_settings"]["paper_hsg"]
    assert {r["path"]: r["source"] for r in report}["sim.lidar_max_range_m"] == "sensor profile reference_gazebo"
    assert vgnav([*base, "--sensors", "ours"]) == 0              # asked for: replaces the scenario's profile
    assert json.loads(capsys.readouterr().out)["summary"]["G-Nav"]["settings"] == {"planner.k_nav": 0.7}


def test_an_unknown_scenario_sensor_profile_exits_2(vgnav, capsys, tmp_path):
    assert vgnav(["sim", "--world", str(_world_with_sensors(tmp_path, "kinect")), "--describe"]) == 2
    err = capsys.readouterr().err
    assert "scenarios.paper_hsg.sensors = 'kinect': unknown sensor profile (known: ours, reference_gazebo)" in err
    assert "Traceback" not in err
