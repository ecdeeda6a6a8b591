"""The shared session: newest change wins, undo/redo, autosave that survives a restart, errors kept apart."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from app.session import AutosaveError, Session
from app.state_dir import CONFIG_FILE, restore_state
from core.config import Config, config_to_yaml, load_config, with_changes
from core.errors import ConfigError, VGNavError
from core.frame import Frame


class Frames:
    """A list of frames as a source."""

    def __init__(self, frames):
        self.frames = frames

    def __len__(self):
        return len(self.frames)

    def __getitem__(self, i):
        return self.frames[i]

    def describe(self):
        return {"frames": len(self.frames)}


@pytest.fixture()
def session(frame, frame_no_mud, tmp_path):
    s = Session(Frames([frame, frame_no_mud]), source_name="test", state_dir=tmp_path)
    yield s
    s.close()


def test_first_result_and_frame_switch(session):
    first = session.wait()
    assert first.error is None and first.result.frame.uid == session.frame(0).uid
    session.select_frame(1)
    assert session.wait().result.frame.uid == session.frame(1).uid
    with pytest.raises(ConfigError, match=r"0 \.\. 1"):
        session.select_frame(5)


def test_burst_of_changes_ends_on_the_last(session):
    session.wait()
    seen = []
    session.subscribe(lambda u: seen.append(u.result.config.planner.k_nav))
    values = np.linspace(0.5, 0.95, 50)
    threads = [threading.Thread(target=session.update, args=({"planner.k_nav": float(v)},)) for v in values[:-1]]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    session.update({"planner.k_nav": float(values[-1])})
    final = session.wait()
    assert final.result.config.planner.k_nav == pytest.approx(values[-1])
    assert len(seen) < 50                           # queued changes were coalesced


def test_undo_redo_reset(session):
    session.update({"planner.k_nav": 0.7})
    session.update({"planner.k_dir": 0.3})
    assert session.undo() and session.config.planner.k_dir == 0.0 and session.config.planner.k_nav == 0.7
    assert session.redo() and session.config.planner.k_dir == 0.3
    session.reset("planner.k_nav")
    assert session.config.planner.k_nav == 0.5 and session.config.planner.k_dir == 0.3
    session.reset()
    assert session.config == Config()


def test_bad_change_applies_nothing(session):
    before = session.config
    with pytest.raises(ConfigError, match="k_nav"):
        session.update({"planner.k_dir": 0.2, "planner.k_nav": 3.0})
    assert session.config == before


def test_engine_error_keeps_last_good_result(frame, tmp_path):
    bad = Frame(np.full((5, 3), np.nan, np.float32))
    s = Session(Frames([frame, bad]), state_dir=tmp_path)
    try:
        good = s.wait()
        s.select_frame(1)
        failed = s.wait()
        assert "no finite points" in failed.error and failed.result is good.result
    finally:
        s.close()


def test_autosave_restores_config_and_frame(session, tmp_path):
    session.update({"planner.k_nav": 0.77})
    session.select_frame(1)
    restored = restore_state(tmp_path)
    assert restored.config.planner.k_nav == 0.77 and restored.state == {"source": "test", "frame_index": 1}
    assert restored.problems == [] and restored.kept is None


def test_a_bad_saved_value_keeps_every_other_one_and_the_file(frame, tmp_path):
    tuned = with_changes(Config(), {"planner.k_nav": 0.77, "geometry.var_km": 0.7, "geometry.b_min_s_rad": -0.3})
    data = yaml.safe_load(config_to_yaml(tuned))
    data["planner"]["k_dst"] = 50.0                      # out of range (hand-edited, or an older version)
    data["geometry"]["b_max_s_rad"] = -0.5               # in range, but below b_min_s_rad
    data["sensors"]["retired_option"] = True             # a key this version does not know
    (tmp_path / CONFIG_FILE).write_text(original := yaml.safe_dump(data, sort_keys=False))
    restored = restore_state(tmp_path)
    expected = with_changes(tuned, {"geometry.b_max_s_rad": Config().geometry.b_max_s_rad})
    assert restored.config == expected                   # every valid value kept, the bad ones at their defaults
    named = "\n".join(restored.problems)
    assert len(restored.problems) == 3 and "planner.k_dst = 50.0" in named and "allowed range [0.0, 10.0]" in named
    assert "geometry.b_max_s_rad" in named and "sensors.retired_option: unknown parameter" in named
    assert restored.kept.parent == tmp_path and restored.kept.read_text() == original
    assert restore_state(tmp_path).kept == restored.kept                  # a restart keeps no second copy
    s = Session(Frames([frame]), config=restored.config, state_dir=tmp_path)
    try:
        s.update({"planner.k_dir": 0.2})
    finally:
        s.close()
    assert load_config(tmp_path / CONFIG_FILE) == with_changes(expected, {"planner.k_dir": 0.2})
    assert restored.kept.read_text() == original


@pytest.mark.parametrize(("content", "problem"), [(b"planner: {k_nav: [0.7\n", "not valid YAML"),
                                                  (b"\xff\xfe planner", "not UTF-8 text")])
def test_an_unreadable_saved_config_is_kept_aside(tmp_path, content, problem):
    (tmp_path / CONFIG_FILE).write_bytes(content)
    restored = restore_state(tmp_path)
    assert restored.config in (None, Config()) and problem in restored.problems[0]
    assert restored.kept.read_bytes() == content


def _break(state: Path) -> Path:
    """Make `state` unusable even for root: the folder moves away and a regular file takes its name."""
    moved = state.with_name(state.name + ".away")
    os.rename(state, moved)
    state.write_text("not a folder")
    return moved


def _mend(state: Path, moved: Path) -> None:
    state.unlink()
    os.rename(moved, state)


def test_a_failed_autosave_rolls_the_change_back(frame, frame_no_mud, tmp_path):
    state = tmp_path / "state"
    s = Session(Frames([frame, frame_no_mud]), state_dir=state)
    try:
        s.update({"planner.k_nav": 0.7})
        moved = _break(state)
        for change in (lambda: s.update({"planner.k_nav": 0.8}), lambda: s.select_frame(1), s.undo,
                       lambda: s.set_config(Config())):
            with pytest.raises(AutosaveError, match=f"state dir {state}: cannot save"):
                change()
            assert s.config.planner.k_nav == 0.7 and s.frame_index == 0          # memory agrees with the disk
        assert load_config(moved / CONFIG_FILE) == s.config
        errors = []

        def change(value: float) -> None:
            try:
                s.update({"planner.k_dir": value})
            except AutosaveError as exc:
                errors.append(exc)
        threads = [threading.Thread(target=change, args=(0.1 * i,)) for i in range(1, 9)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(errors) == 8 and s.config.planner.k_dir == 0.0           # none of them half-applied
        _mend(state, moved)
        assert s.undo() and s.config.planner.k_nav == 0.5 and load_config(state / CONFIG_FILE) == s.config
        assert s.wait(timeout=60).error is None
    finally:
        s.close()


def test_an_unusable_state_dir_fails_at_start_naming_it(frame, tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(VGNavError, match=f"state dir {tmp_path / 'file' / 'state'}: cannot use it"):
        Session(Frames([frame]), state_dir=tmp_path / "file" / "state")


def test_one_session_per_state_dir(frame, tmp_path):
    first = Session(Frames([frame]), state_dir=tmp_path / "a")
    try:
        first.state_lock.record(url="http://127.0.0.1:8081/")
        with pytest.raises(VGNavError, match=rf"{tmp_path / 'a'} is in use by another vgnav session "
                                             rf"\(pid {os.getpid()}, http://127.0.0.1:8081/\)"):
            Session(Frames([frame]), state_dir=tmp_path / "a")
        others = [Session(Frames([frame]), state_dir=tmp_path / "b"), Session(Frames([frame])),
                  Session(Frames([frame]))]
        for other in others:
            other.close()
    finally:
        first.close()
    again = Session(Frames([frame]), state_dir=tmp_path / "a")             # closed: free again
    again.close()
