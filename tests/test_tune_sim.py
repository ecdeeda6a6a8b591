"""core/tune and `vgnav tune` on real (tiny) sim trials: the local pool and the Ray adapter agree, the CLI's JSON
and --show and --best-config, refusals as one line and exit 2, and a study killed with SIGKILL that resumes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from tune_support import QUICK_SETS, fake_ray, quick_set_args, tiny_world_file
from waiting import until

from app.cli import main
from core.config import Config, load_config, with_changes
from core.sim.world import load_world
from core.tune import LocalPool, RayExecutor, StudyDefinition, StudyRun, parse_space

ROOT = Path(__file__).resolve().parents[1]
REPORT_KEYS = {"study", "storage", "configurations", "best"}
CONFIG_KEYS = {"number", "params", "state", "success_rate", "mud_rate", "slope_rate", "path_m", "profile"}


def _tune_args(world: Path, storage: str, *more: str) -> list[str]:
    return ["tune", "--world", str(world), "--scenario", "ahead", "--mode", "G", "--seeds", "1",
            "--storage", storage, *quick_set_args(), *more]


def _env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "XDG_STATE_HOME": str(tmp_path / "state")}


def test_a_run_that_cannot_reach_ray_leaves_no_study_behind(tmp_path, capsys, monkeypatch) -> None:
    """Issue 24 item 11: the study was made in the storage before Ray was asked."""
    import socket

    import optuna

    monkeypatch.setitem(sys.modules, "ray", fake_ray())
    url = f"sqlite:///{tmp_path / 'ray.db'}"
    with socket.socket() as closed:
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        rc = main(_tune_args(tiny_world_file(tmp_path), url, "--param", "planner.k_nav=0.5:0.9", "--budget", "2",
                             "--ray", f"127.0.0.1:{port}"))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("vgnav tune: error: cannot reach the Ray cluster") and len(err) == 1, err
    assert not (tmp_path / "ray.db").exists() or optuna.get_all_study_names(url) == []


def test_the_local_pool_and_the_ray_adapter_give_the_same_results(tmp_path, monkeypatch) -> None:
    world = load_world(tiny_world_file(tmp_path))
    d = StudyDefinition(scenarios=("ahead",), mode="G", space=parse_space(["planner.k_nav=0.5,0.9"]), seeds=1,
                        sampler="grid", config=with_changes(Config(), QUICK_SETS))
    pooled = StudyRun(d, world, storage=f"sqlite:///{tmp_path / 'pool.db'}", budget=2).run(LocalPool(2))
    monkeypatch.setitem(sys.modules, "ray", fake_ray(cpus=1))
    on_ray = StudyRun(d, world, storage=f"sqlite:///{tmp_path / 'ray.db'}", budget=2).run(RayExecutor("auto"))

    def rows(report):
        return sorted((c["params"]["planner.k_nav"], c["state"], c["success_rate"], c["path_m"])
                      for c in report["configurations"])

    assert rows(pooled) == rows(on_ray)
    assert [r[1] for r in rows(pooled)] == ["complete", "complete"]
    assert all(r[2] == 1.0 and 1.0 < r[3] < 4.0 for r in rows(pooled))  # the goal 2.5 m ahead, 0.8 m tolerance


def test_the_cli_runs_shows_and_writes_the_best_config(tmp_path, capsys) -> None:
    world, url = tiny_world_file(tmp_path), f"sqlite:///{tmp_path / 'cli.db'}"
    args = _tune_args(world, url, "--param", "planner.k_nav=0.5,0.8", "--sampler", "grid", "--budget", "2",
                      "--workers", "2", "--study", "cli", "--json")
    assert main(args) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert set(report) == REPORT_KEYS and report["study"] == "cli" and report["storage"] == url
    assert len(report["configurations"]) == 2 and all(set(c) == CONFIG_KEYS for c in report["configurations"])
    assert set(report["best"]) == CONFIG_KEYS
    assert "[2/2]" in err and "trials/min" in err and "best #" in err
    best = tmp_path / "best.yaml"
    assert main(["tune", "--storage", url, "--study", "cli", "--show", "--json", "--best-config", "-o",
                 str(best)]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown == report
    config = load_config(best)
    assert config.planner.k_nav == report["best"]["params"]["planner.k_nav"] and config.planner.mode == "G"
    assert config.sim.time_limit_s == QUICK_SETS["sim.time_limit_s"]
    assert main(["tune", "--storage", url, "--show", "--json"]) == 0          # no --study: the studies it holds
    listed = json.loads(capsys.readouterr().out)
    assert listed == {"storage": url, "studies": [{"study": "cli", "mode": "G", "scenarios": ["ahead"],
                                                   "configurations": 2, "complete": 2, "best": report["best"]}]}
    assert main(["tune", "--storage", url, "--show"]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0] == f"{url}: 1 study" and text.splitlines()[1].startswith("  cli  G on ahead: 2/2 ")


@pytest.mark.parametrize(("extra", "words"), [
    (["--param", "planner.k_nav=0.5:0.9", "--param", "planner.k_navv=1:2"], ["planner.k_navv", "unknown parameter"]),
    (["--param", "planner.k_nav=0.3:0.9"], ["outside the parameter's range [0.5, 0.99]"]),
    ([], ["search space is empty"]),
    (["--param", "planner.k_nav=0.5:0.9", "--budget", "0"], ["--budget must be between 1 and 10000, not 0"]),
    (["--param", "planner.k_nav=0.5:0.9", "--seeds", "20000"], ["--seeds must be between 1 and 1000, not 20000"]),
    (["--param", "planner.k_nav=0.5:0.9", "--ray", "auto"], ['pip install "vgnav-workbench[ray]"']),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, extra, words) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)                   # Ray not installed
    rc = main(_tune_args(tiny_world_file(tmp_path), f"sqlite:///{tmp_path / 'bad.db'}", *extra))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("vgnav tune: error: ")
    assert all(w in err[0] for w in words), err[0]


@pytest.mark.parametrize("storage", ["sqlite:////no/such/folder/t.db", "postgresql://nobody@127.0.0.1:1/none"])
def test_a_storage_that_cannot_be_opened_is_exit_2(tmp_path, capsys, storage) -> None:
    rc = main(_tune_args(tiny_world_file(tmp_path), storage, "--param", "planner.k_nav=0.5:0.9"))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot be opened" in err[0]


def test_an_unreachable_ray_cluster_is_exit_2(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", fake_ray(refuse="no cluster at 10.9.9.9:6379"))
    rc = main(_tune_args(tiny_world_file(tmp_path), f"sqlite:///{tmp_path / 'r.db'}", "--param",
                         "planner.k_nav=0.5:0.9", "--ray", "10.9.9.9:6379"))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot reach the Ray cluster at '10.9.9.9:6379'" in err[0]


def _completed(url: str, name: str) -> list:
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.load_study(study_name=name, storage=url)
    except Exception:          # not made yet (KeyError), or its tables are being made by the study's process
        return []
    return study.get_trials(states=(TrialState.COMPLETE,))


def test_a_killed_study_resumes_without_losing_or_repeating_a_configuration(tmp_path) -> None:
    import optuna
    from optuna.trial import TrialState

    world, url = tiny_world_file(tmp_path), f"sqlite:///{tmp_path / 'kill.db'}"
    command = [sys.executable, "-m", "app.cli", *_tune_args(world, url, "--param", "planner.k_nav=0.5:0.99",
                                                            "--sampler", "random", "--budget", "4", "--workers", "1",
                                                            "--study", "killed")]
    first = subprocess.Popen(command, cwd=ROOT, env=_env(tmp_path), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        until(lambda: len(_completed(url, "killed")) >= 1 or first.poll() is not None, 120, poll_s=0.25)
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    kept = {t.number: t.params for t in _completed(url, "killed")}
    assert 1 <= len(kept) < 4
    done = subprocess.run(command, cwd=ROOT, env=_env(tmp_path), capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    study = optuna.load_study(study_name="killed", storage=url)
    completed = study.get_trials(states=(TrialState.COMPLETE,))
    assert len(completed) == 4                                          # the budget, none run twice
    assert {t.number: t.params for t in completed if t.number in kept} == kept   # none lost
    assert len({t.params["planner.k_nav"] for t in completed}) == 4
    interrupted = [t for t in study.get_trials() if t.state == TrialState.FAIL]
    resumed = {t.user_attrs.get("resumes") for t in study.get_trials()} - {None}
    assert {t.number for t in interrupted} == resumed                   # each killed one was run again, once
    assert not study.get_trials(states=(TrialState.RUNNING,))
