"""The Tune tab in headless Chromium against a real `vgnav serve --sim ahead --world tiny.yaml`: set up a tiny study
in the GUI (2 configurations of k_nav, 1 seed, goal mode, one worker), Start, wait for its progress to show the
budget done, Load the best into the session (the autosaved config changes by its values), Replay its trial (the
path drawn in the scene); a screenshot of the tab is kept in the test's folder and copied to /work/notes."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import browser_harness as bh
import optuna
import pytest
from tune_support import served_files
from waiting import until

from core.config import load_config
from core.tune import load_study, study_report

pytestmark = pytest.mark.browser

NOTES_SHOT = Path("/work/notes/tune_tab.png")


@pytest.fixture(scope="module")
def browser():
    with bh.chromium() as browser:
        yield browser


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    folder = tmp_path_factory.mktemp("served")
    world, config = served_files(folder)
    state = folder / "state"
    server = bh.Serve(["--sim", "ahead", "--world", str(world), "--config", str(config), "--port", "0",
                       "--state-dir", str(state)]).start()
    yield server, state
    server.stop()


def _pick(page: bh.Page, label: str, value: str) -> None:
    """Choose `value` in the dropdown labelled `label`."""
    page.control(label).click()
    page.page.get_by_role("option", name=value, exact=True).click()
    until(lambda: page.control(label).input_value() == value, 20, poll_s=0.05)


def _panel_text(page: bh.Page) -> str:
    return page.page.evaluate("() => document.body.innerText")


def test_a_tiny_study_from_the_tune_tab_runs_and_its_best_loads_into_the_session(browser, served, tmp_path) -> None:
    server, state = served
    page = bh.Page(browser, server.url, viewport=(1500, 1200))
    try:
        page.tab("Tune")
        assert page.control("Parameter").input_value() == "planner.k_nav"
        page.page.get_by_role("button", name="Start", exact=True).wait_for(timeout=60_000)
        until(lambda: page.page.get_by_role("button", name="Start", exact=True).is_enabled(), 120, poll_s=0.2)
        assert page.control("Scenario").input_value() == "ahead"       # the served world's scenario
        page.type_number("Low", "0.55")
        page.type_number("High", "0.9")
        _pick(page, "Mode", "G")
        page.type_number("Budget", "2")
        page.type_number("Seeds", "1")
        page.type_number("Workers", "1")
        _pick(page, "Sampler", "random")
        page.page.get_by_role("button", name="Start", exact=True).click()
        done = re.compile(r"finished\s+\S+:\s+2 / 2 configurations")
        until(lambda: done.search(_panel_text(page)), 600, poll_s=0.5)
        text = _panel_text(page)
        assert "trials/min" in text and "best #" in text, text
        storage = f"sqlite:///{state / 'tune' / 'tune.db'}"
        names = optuna.get_all_study_names(storage)
        assert len(names) == 1, names
        study, _ = load_study(storage, names[0])
        report = study_report(study, storage)
        assert [c["state"] for c in report["configurations"]] == ["complete", "complete"]
        best = report["best"]
        assert re.search(rf"#{best['number']}: success", page.control("Best").input_value())
        page.page.get_by_role("button", name="Load into session").click()
        page.page.get_by_text(f"Loaded #{best['number']} into the session.").wait_for(timeout=30_000)
        k_nav = best["params"]["planner.k_nav"]
        saved = until(lambda: (c := load_config(state / "config.yaml")).planner.k_nav == k_nav and c, 60)
        assert saved.planner.k_nav == k_nav and 0.55 <= k_nav <= 0.9
        page.page.get_by_role("button", name="Replay", exact=True).click()
        page.page.get_by_text(re.compile(rf"Replayed #{best['number']}, ahead trial 0")).wait_for(timeout=300_000)
        page.page.get_by_text("(as the study measured)").wait_for(timeout=10_000)
        until(lambda: page.page.get_by_role("button", name="Replay", exact=True).is_enabled(), 30, poll_s=0.1)
        page.page.get_by_text("Search space", exact=True).click()          # folded: the study and results fit
        page.page.get_by_text(re.compile("Replayed #")).scroll_into_view_if_needed()
        shot = tmp_path / "tune_tab.png"
        page.page.screenshot(path=str(shot))
        NOTES_SHOT.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, NOTES_SHOT)
        assert shot.stat().st_size > 10_000
    finally:
        page.close()


def test_stop_right_after_start_ten_times_stops_each_study_and_the_next_one_starts(browser, served) -> None:
    """Issue 24 item 2 through the Tune tab: Start, then Stop at once, ten times in a row (a study of one large
    configuration: seeds at their bound); each one ends as stopped and Start is offered again. The seconds from
    Stop to Start offered again are printed (run with -s), not asserted."""
    import time

    server, _ = served
    page = bh.Page(browser, server.url, viewport=(1500, 1200))
    try:
        page.tab("Tune")
        start = page.page.get_by_role("button", name="Start", exact=True)
        stop = page.page.get_by_role("button", name="Stop", exact=True)
        until(lambda: start.is_enabled(), 120, poll_s=0.2)
        _pick(page, "Mode", "G")
        page.type_number("Budget", "1")
        page.type_number("Seeds", "1000")
        page.type_number("Workers", "1")
        seconds = []
        for round_ in range(10):
            start.click()
            until(lambda: stop.is_enabled(), 60, poll_s=0.05)
            stop.click()
            clicked = time.perf_counter()
            until(lambda: start.is_enabled() and re.search(r"stopped\s", _panel_text(page)), 120, poll_s=0.05)
            seconds.append(time.perf_counter() - clicked)
            assert not stop.is_enabled(), round_
        print(f"Tune tab: Stop to Start offered again, 10 rounds: {', '.join(f'{s:.2f}' for s in seconds)} s "
              f"(max {max(seconds):.2f})")
    finally:
        page.close()
