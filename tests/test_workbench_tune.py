"""The workbench's Tune tab in-process: parameters from the config model with their own ranges, a tiny study
started from the GUI run to completion in the background (progress, plot, best list), Load changing the session
by exactly the configuration's values, Stop cancelling a running study, bad input refused in the progress text."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pytest
from tune_support import QUICK_SETS, served_files, tiny_world_file
from waiting import until

from app.commands.serve_cmd import build_session
from app.panels.tune import NO_STORAGE, TunePanel
from app.panels.tune_view import default_range, tunable_params
from app.session import Session
from app.tune_jobs import BackgroundStudy
from app.viser_shim import emulate_client_update
from app.workbench import start_workbench
from core.config import Config, flatten, iter_params, with_changes
from core.sim.trials import run_trial, trial_specs
from core.tune import error_text, load_study, trial_outcomes


@pytest.fixture(scope="module")
def bench(frame, tmp_path_factory):
    """A workbench with its own Tune tab, and a second Tune panel over a tiny flat world (quick trials)."""
    state = tmp_path_factory.mktemp("state")
    session = Session([frame], source_name="test", state_dir=state)
    handle = start_workbench(session, port=0)
    session.wait(timeout=120)
    session.wait(session.update(QUICK_SETS), timeout=120)
    world = tiny_world_file(tmp_path_factory.mktemp("world"))
    with handle.workbench.panels.tabs.add_tab("Tune (tiny world)"):
        panel = TunePanel(handle.server.gui, session, scene=handle.server.scene, folder=state / "tune-test",
                          world=world)
    assert panel.wait_ready(120) and handle.workbench.panels.tune.wait_ready(120)
    yield handle, session, panel
    panel.close()
    handle.stop()
    session.close()


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """`vgnav serve --sim ahead --world tiny.yaml --config quick.yaml`'s session and workbench: its Tune tab."""
    folder = tmp_path_factory.mktemp("served")
    world, config = served_files(folder)
    args = argparse.Namespace(sim="ahead", world=str(world), model_path=[], stand_ins=None, config=str(config),
                              state_dir=str(folder / "state"), source=None)
    session, state = build_session(args)
    handle = start_workbench(session, port=0, state_dir=state)
    tab = handle.workbench.panels.tune
    assert tab.wait_ready(120)
    yield handle, session, tab, world
    handle.stop()
    session.close()


def _set(control, value) -> None:
    emulate_client_update(control, value)


def _configure(panel: TunePanel, *, budget: int, low: float, high: float, scenario: str = "ahead") -> None:
    _set(panel.param, "planner.k_nav")
    _set(panel.low, low)
    _set(panel.high, high)
    _set(panel.add, True)
    for control, value in ((panel.scenario, scenario), (panel.mode, "G"), (panel.budget, budget), (panel.seeds, 1),
                           (panel.sampler, "random"), (panel.workers, 1)):
        _set(control, value)


def test_the_tab_offers_the_models_numeric_and_choice_parameters_with_their_ranges(bench) -> None:
    handle, session, _ = bench
    tab = handle.workbench.panels.tune
    specs = {spec.path: spec for spec in iter_params(Config())}
    offered = set(tab.param.options)
    assert "planner.k_nav" in offered and "planner.mode" not in offered and "version" not in offered
    assert offered == set(tunable_params(session.config))
    assert all(specs[p].annotation in (int, float, bool) or specs[p].choices for p in offered)
    _set(tab.param, "planner.k_nav")
    spec = specs["planner.k_nav"]
    low, high = float(tab.low.value), float(tab.high.value)
    assert (low, high) == default_range(spec) and low < high
    assert tab.low.precision >= 2 and tab.low.step < high - low          # 0.5 shows as 0.5, not 1
    assert (spec.ge is None or low >= spec.ge) and (spec.le is None or high <= spec.le)
    assert tab.mode.value == session.config.planner.mode
    # issue 24: the default is the shipped scenario that poses the paper's question (mud_detour.yaml's)
    assert tab.scenario.value == "mud_behind" and tab.world.spec.name == "mud_detour" and not tab.start.disabled


def test_a_tiny_study_runs_to_its_budget_and_its_best_loads_into_the_session(bench) -> None:
    _, session, panel = bench
    _configure(panel, budget=2, low=0.55, high=0.9)
    assert panel.space == ["planner.k_nav=0.55:0.9"]
    _set(panel.start, True)
    assert panel.running() or "finished" in panel.progress.content     # the click returned while it runs
    until(lambda: not panel.running() and "finished" in panel.progress.content, 300, poll_s=0.1)
    text = panel.progress.content
    assert "2 / 2 configurations" in text and "trials/min" in text and "best #" in text, text
    assert len(panel.report["configurations"]) == 2
    assert all(c["state"] == "complete" for c in panel.report["configurations"])
    assert len(panel.plot.figure.data) == 3          # success, best so far, success against k_nav
    assert sorted(panel.plot.figure.data[2].x) == sorted(c["params"]["planner.k_nav"]
                                                         for c in panel.report["configurations"])
    row = panel.selected()
    assert row is not None and row["number"] == panel.report["best"]["number"]
    assert len(panel.best.options) == 2 and panel.best.value == panel.best.options[0]
    k_nav = row["params"]["planner.k_nav"]
    assert 0.55 <= k_nav <= 0.9 and "planner.k_nav" in panel.diff.content
    before = flatten(session.config.model_dump(mode="json"))
    _set(panel.load, True)
    after = flatten(session.config.model_dump(mode="json"))
    assert {p: v for p, v in after.items() if before[p] != v} == {"planner.k_nav": k_nav}
    assert f"Loaded #{row['number']}" in panel.diff.content


def test_stop_cancels_a_running_study(bench) -> None:
    _, _, panel = bench
    _configure(panel, budget=40, low=0.5, high=0.95)
    _set(panel.start, True)
    assert panel.running() and not panel.stop.disabled
    _set(panel.start, True)                                # a second start while it runs is refused
    assert "a study is running" in panel.progress.content
    until(lambda: panel.report and panel.report["configurations"], 300, poll_s=0.1)
    _set(panel.stop, True)
    until(lambda: not panel.running(), 120, poll_s=0.1)
    text = panel.progress.content
    assert "stopped" in text and "/ 40 configurations" in text, text
    done = [c for c in panel.report["configurations"] if c["state"] == "complete"]
    assert len(done) < 40 and "running" not in {c["state"] for c in panel.report["configurations"]}
    assert not panel.start.disabled and panel.stop.disabled


def test_bad_input_is_refused_in_the_progress_text(bench) -> None:
    _, _, panel = bench
    _set(panel.clear, True)
    _set(panel.param, "planner.k_nav")
    _set(panel.low, 0.0)
    _set(panel.high, 5.0)
    _set(panel.add, True)
    assert panel.space == [] and "outside the parameter's range" in panel.progress.content
    _set(panel.low, 0.6)
    _set(panel.high, 0.8)
    _set(panel.budget, 0)
    _set(panel.start, True)
    assert not panel.running() and "--budget must be between 1 and 10000, not 0" in panel.progress.content


def test_a_study_that_raises_ends_with_the_studys_own_one_line_error_text() -> None:
    class Raising:
        name = "raising"

        def run(self, executor, *, progress, cancel) -> None:
            raise ValueError("storage gone\nat the end")

    ended = []
    job = BackgroundStudy(Raising(), executor=None, on_end=ended.append).start()
    job.thread.join(10)
    assert job.error == error_text(ValueError("storage gone\nat the end")) == "ValueError: storage gone at the end"
    assert ended == [job]


def test_without_a_state_dir_the_tab_stores_nothing_and_says_why(bench, tmp_path) -> None:
    handle, session, _ = bench
    before = set(Path(tempfile.gettempdir()).glob("vgnav-tune-*"))
    with handle.workbench.panels.tabs.add_tab("Tune (no state dir)"):
        panel = TunePanel(handle.server.gui, session, scene=handle.server.scene, folder=None,
                          world=tiny_world_file(tmp_path))
    assert panel.wait_ready(120)
    assert panel.storage is None and panel.start.disabled and panel.progress.content == NO_STORAGE
    panel.start_study()
    assert not panel.running() and panel.job is None
    assert panel.progress.content == f"**Refused:** {NO_STORAGE}" and "no state directory" in NO_STORAGE
    assert set(Path(tempfile.gettempdir()).glob("vgnav-tune-*")) == before


def test_a_study_started_from_the_tab_of_a_served_world_runs_on_that_world(served) -> None:
    _, _, tab, world = served
    assert tab.scenario.options == ("ahead",) and tab.world_path == str(world.resolve())   # the tiny world's only one
    _configure(tab, budget=1, low=0.6, high=0.9)
    _set(tab.start, True)
    until(lambda: not tab.running() and "finished" in tab.progress.content, 300, poll_s=0.1)
    assert "1 / 1 configurations" in tab.progress.content, tab.progress.content
    run = tab.job.run
    assert run.world.path == str(world) and run.definition.world == str(world.resolve())
    study, definition = load_study(tab.storage, run.name)                  # what the storage keeps
    assert definition.world == str(world.resolve()) and definition.scenarios == ("ahead",)
    assert [o["scenario"] for o in study.trials[0].user_attrs["outcomes"]] == ["ahead"]


def test_replay_runs_the_picked_trial_again_as_the_study_ran_it_and_draws_its_path(served) -> None:
    _, _, tab, _ = served
    if tab.job is None or not tab.report or not tab.report["configurations"]:
        _configure(tab, budget=1, low=0.6, high=0.9)
        _set(tab.start, True)
    until(lambda: not tab.running() and tab.selected() is not None, 300, poll_s=0.1)
    row, run = tab.selected(), tab.job.run
    assert tab.replay.trial.options == ("ahead trial 0: seed (0, 0)",) and not tab.replay.button.disabled
    _set(tab.replay.button, True)
    until(lambda: tab.replay.thread is not None and not tab.replay.running(), 300, poll_s=0.1)
    assert tab.replay.result is not None, tab.replay.text.content
    assert not tab.replay.button.disabled                                     # offered again
    spec = trial_specs(run.world, mode="G", scenario="ahead", trials=1, seed=0)[0]   # built here, not by the tab
    config = with_changes(Config(), {**QUICK_SETS, **row["params"], "planner.mode": "G"})
    expected = run_trial(spec, run.world, config)
    replayed = tab.replay.result
    assert replayed.trajectory.shape == expected.trajectory.shape and len(expected.trajectory) > 10
    np.testing.assert_allclose(replayed.trajectory, expected.trajectory, atol=1e-9, rtol=0)
    assert (replayed.outcome, replayed.path_m, replayed.seed) == (expected.outcome, expected.path_m, 0)
    measured = trial_outcomes(run.study, row["number"])[0]                     # what the study's process measured
    assert measured["outcome"] == expected.outcome and abs(measured["path_m"] - expected.path_m) < 1e-6
    assert f"**Replayed** #{row['number']}, ahead trial 0" in tab.replay.text.content
    assert "(as the study measured)" in tab.replay.text.content, tab.replay.text.content
    drawn = tab.replay.layer.trajectory.points                                  # (N - 1, 2, 3) segments
    np.testing.assert_allclose(drawn[:, 0, :2], expected.trajectory[:-1, 1:3], atol=1e-5)
    assert tab.replay.layer.node.visible
    assert tab.replay.legend.visible and "slope" in tab.replay.legend.content      # issue 24 item 7: a legend
    _set(tab.replay.shown, False)
    assert not tab.replay.layer.node.visible and not tab.replay.legend.visible
    _set(tab.replay.shown, True)
