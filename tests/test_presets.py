"""Presets by name: the registry, --preset on the commands, the workbench's Presets panel and the REST routes."""

from __future__ import annotations

import json

import pytest
import yaml
from api_support import client_for, module_session, reset  # noqa: F401  (module_session is a fixture)

from app.cli import main
from core.config import Config, get_path, save_config, with_changes
from core.errors import ConfigError
from core.presets import (
    DEFAULT_PRESET,
    PRESETS,
    PROCEDURE,
    apply_preset,
    matching_preset,
    preset_config,
    procedure_diff,
    procedure_paths,
)


def test_every_preset_builds_and_differs_from_reference_where_it_says():
    assert DEFAULT_PRESET == "reference" == next(iter(PRESETS)) and PRESETS["reference"].changes == {}
    assert preset_config("reference") == Config()
    for name, preset in PRESETS.items():
        config = preset_config(name)
        assert preset.help and "\n" not in preset.help
        assert set(procedure_diff(config)) == set(preset.changes), name
        assert matching_preset(config) == name
    for path in PROCEDURE:
        get_path(Config(), path)                                  # every procedure path exists
    with pytest.raises(ConfigError, match="unknown preset 'nope' \\(known: reference, before_issue22, evidence\\)"):
        preset_config("nope")


def test_apply_sets_the_procedure_and_keeps_tuned_values():
    tuned = with_changes(preset_config("before_issue22"), {"planner.k_nav": 0.8, "visual.nav_rows_threshold": 20.0})
    back = apply_preset(tuned, "reference")
    assert procedure_diff(back) == {} and back.planner.k_nav == 0.8 and back.visual.nav_rows_threshold == 20.0
    again = apply_preset(back, "before_issue22")
    assert again == tuned and set(procedure_paths()) >= set(PRESETS["before_issue22"].changes)
    with pytest.raises(ConfigError, match="7-row LNP grid"):     # the node's patterns on a config's own grid
        apply_preset(with_changes(tuned, {"geometry.lnp_grid.elevation_min_rad": 0.2}), "reference")


def test_export_preset_over_config_and_the_procedure_warning(tmp_path, capsys):
    path = tmp_path / "tuned.yaml"
    save_config(with_changes(Config(), {"planner.k_nav": 0.8, "visual.strip_columns": "own_azimuth",
                                        "geometry.kernel.alpha": 5.0}), path)
    assert main(["export", "--config", str(path), "--format", "ros1"]) == 0
    out, err = capsys.readouterr()
    assert yaml.safe_load(out)["k_nav"] == 0.8
    assert "not the node's procedure (it follows no preset): visual.strip_columns = 'own_azimuth' (node: " \
           "'node_order')" in err
    assert "the node has no key for these, so the robot runs its own values: geometry.kernel.alpha = 5.0 " \
           "(node: 10.0)" in err
    assert main(["export", "--config", str(path), "--preset", "reference", "--format", "ros1"]) == 0
    out, err = capsys.readouterr()
    assert "not the node's procedure" not in err and f"exported {path} with preset reference" in err
    assert yaml.safe_load(out)["k_nav"] == 0.8
    assert main(["export", "--defaults", "--preset", "before_issue22", "--format", "config"]) == 0
    out, err = capsys.readouterr()
    assert yaml.safe_load(out)["visual"]["strip_columns"] == "own_azimuth" and "warning" not in err


def test_run_takes_a_preset(capsys):
    assert main(["run", "sample", "--frames", "0", "--mode", "VG", "--preset", "before_issue22", "--json"]) == 0
    old = json.loads(capsys.readouterr().out)["frames"][0]
    assert main(["run", "sample", "--frames", "0", "--mode", "VG", "--json"]) == 0
    new = json.loads(capsys.readouterr().out)["frames"][0]
    assert old["selected"] != new["selected"]                   # the sample frame's choice differs by procedure


def test_presets_listed_in_every_commands_help(capsys):
    for command in ("serve", "run", "sim", "tune", "export"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "--preset NAME" in text
        for name, preset in PRESETS.items():
            assert f"  {name}" in text and preset.help in text, (command, name)


def test_rest_lists_and_applies_presets(session, tmp_path):
    reset(session)
    client = client_for(session, tmp_path)
    listed = client.get("/api/presets").json()
    assert [p["name"] for p in listed["presets"]] == list(PRESETS) and listed["current"] == "reference"
    schema = client.get("/openapi.json").json()
    assert schema["components"]["schemas"]["PresetName"]["enum"] == list(PRESETS)
    client.patch("/api/config", json={"planner": {"k_nav": 0.8}})
    applied = client.post("/api/presets/before_issue22")
    assert applied.status_code == 200 and applied.json()["config"]["planner"]["k_nav"] == 0.8
    assert applied.json()["config"]["visual"]["strip_columns"] == "own_azimuth"
    now = client.get("/api/presets").json()
    assert now["current"] == "before_issue22" and now["differs_from_reference"]["visual.strip_columns"] == [
        "node_order", "own_azimuth"]
    assert client.post("/api/config/undo").json()["changed"] is True
    assert client.get("/api/presets").json()["current"] == "reference"
    on = client.post("/api/presets/evidence").json()["config"]
    assert on["evidence"]["enabled"] is True and on["motion"]["turn_in_place_rad"] == 0.5
    assert client.get("/api/presets").json()["current"] == "evidence"
    assert client.post("/api/config/undo").json()["changed"] is True
    bad = client.post("/api/presets/nope")
    assert bad.status_code == 422
    reset(session)


def test_evidence_preset_switches_the_planner_on_and_reference_switches_it_off():
    tuned = with_changes(Config(), {"evidence.route.mud_margin_m": 0.4, "planner.k_nav": 0.8})
    on = apply_preset(tuned, "evidence")
    assert on.evidence.enabled and on.motion.turn_in_place_rad == 0.5 and matching_preset(on) == "evidence"
    assert on.evidence.route.mud_margin_m == 0.4 and on.planner.k_nav == 0.8      # tuned values kept
    off = apply_preset(on, "reference")
    assert not off.evidence.enabled and off.motion.turn_in_place_rad == Config().motion.turn_in_place_rad
    assert off.evidence.route.mud_margin_m == 0.4 and matching_preset(off) == "reference"
    assert {"evidence.enabled", "motion.turn_in_place_rad"} <= set(procedure_paths())
