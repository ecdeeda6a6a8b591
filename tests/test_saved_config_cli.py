"""`vgnav run` and `vgnav sim` act on the workbench's saved config by default, as export does, and say so on
stderr; --defaults takes the reference values, --config a file (issue 24 item 5)."""

from __future__ import annotations

import json

import pytest

import app.cli as cli
from app.state_dir import CONFIG_FILE
from core.config import Config, save_config, with_changes

QUICK = {"sim.time_limit_s": 1.0, "sim.terrain_min_cell_m": 0.25, "sim.terrain_slope_tol_deg": 3.0, "sim.trials": 1}


@pytest.fixture
def vgnav(monkeypatch, capsys):
    monkeypatch.setattr(cli, "COMMANDS", ("run", "sim"))

    def run(*argv):
        status = cli.main([str(a) for a in argv])
        out = capsys.readouterr()
        return status, out.out, out.err
    return run


@pytest.fixture
def state(tmp_path):
    """A state dir whose saved config is tuned: G-Nav, k_nav 0.6, quick trials."""
    folder = tmp_path / "state"
    save_config(with_changes(Config(), {"planner.mode": "G", "planner.k_nav": 0.6, **QUICK}), folder / CONFIG_FILE)
    return folder


def test_run_takes_the_saved_config_and_says_so(vgnav, state) -> None:
    status, out, err = vgnav("run", "sample", "--frames", "0", "--json", "--state-dir", state)
    assert status == 0 and json.loads(out)["summary"]["mode"] == "G"
    assert f"vgnav run: using the workbench's saved config {state / CONFIG_FILE}" in err


def test_run_defaults_takes_the_reference_values(vgnav, state) -> None:
    status, out, err = vgnav("run", "sample", "--frames", "0", "--json", "--state-dir", state, "--defaults")
    assert status == 0 and json.loads(out)["summary"]["mode"] == Config().planner.mode != "G"
    assert "vgnav run: using the reference defaults (--defaults)" in err


def test_run_without_a_saved_config_says_it_uses_the_defaults(vgnav, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "empty"))
    status, out, err = vgnav("run", "sample", "--frames", "0", "--json")
    assert status == 0 and json.loads(out)["summary"]["mode"] == Config().planner.mode
    assert "vgnav run: using the reference defaults (no saved config in " in err


def test_sim_takes_the_saved_config_and_its_values_beat_the_scenarios(vgnav, state, tmp_path) -> None:
    status, out, err = vgnav("sim", "--mode", "G", "--json", "--out", tmp_path / "o", "--state-dir", state)
    data = json.loads(out)
    assert status == 0 and len(data["trials"]) == 1                        # sim.trials = 1 from the saved config
    assert data["summary"]["G-Nav"]["settings"] == {}                      # its k_nav 0.6 beats the scenario's
    assert f"vgnav sim: using the workbench's saved config {state / CONFIG_FILE}" in err


def test_sim_defaults_runs_the_reference_values_with_the_scenarios_settings(vgnav, state, tmp_path) -> None:
    sets = [a for path, value in QUICK.items() if path != "sim.trials" for a in ("--set", f"{path}={value}")]
    status, out, err = vgnav("sim", "--mode", "G", "--json", "--out", tmp_path / "o", "--state-dir", state,
                             "--defaults", "--trials", "1", *sets)
    assert status == 0 and json.loads(out)["summary"]["G-Nav"]["settings"] == {"planner.k_nav": 0.7}
    assert "vgnav sim: using the reference defaults (--defaults)" in err


def test_an_explicit_state_dir_without_a_saved_config_is_one_line(vgnav, tmp_path) -> None:
    status, _, err = vgnav("sim", "--mode", "G", "--state-dir", tmp_path / "nothing", "--describe")
    assert status == 2 and err.count("\n") == 1 and "no saved config in this state directory" in err
