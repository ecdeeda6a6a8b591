"""The shared session: newest change wins, undo/redo, autosave that survives a restart, errors kept apart."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from app.session import Session, restore_state
from core.config import Config
from core.errors import ConfigError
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
    config, state = restore_state(tmp_path)
    assert config.planner.k_nav == 0.77 and state == {"source": "test", "frame_index": 1}
