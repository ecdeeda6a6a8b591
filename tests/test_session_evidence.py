"""The session carries the evidence-aware planner's state from frame to frame, and only along the frames in order."""

from __future__ import annotations

import pytest

from app.session import Session
from core.config import Config, with_changes
from core.frame import Frame
from core.io import FrameList
from core.presets import PRESETS
from core.synthetic import Scene, make_frame

EVIDENCE = PRESETS["evidence"].changes


def _sequence(n: int) -> list[Frame]:
    frames = []
    for i in range(n):
        f = make_frame(Scene(), x=0.3 * i, width=80, height=60)
        fields = {k: getattr(f, k) for k in ("lidar_points", "pose", "rgb", "depth", "labels", "class_names",
                                             "camera_points", "intrinsics", "T_base_lidar", "T_base_camera", "goal",
                                             "meta")}
        frames.append(Frame(**fields, stamp=0.2 * i, source="seq", index=i))
    return frames


@pytest.fixture()
def session():
    s = Session(FrameList(_sequence(3)), source_name="seq", config=with_changes(Config(), EVIDENCE))
    yield s
    s.close()


def _frames_remembered(session: Session, index: int) -> int:
    session.select_frame(index)
    update = session.wait(timeout=120)
    assert update.error is None
    return update.result.state.memory.frames


def test_frames_in_order_accumulate_and_a_jump_back_restarts(session):
    assert [_frames_remembered(session, i) for i in (0, 1, 2)] == [1, 2, 3]
    assert _frames_remembered(session, 0) == 1                # frame 0 starts afresh
    assert _frames_remembered(session, 2) == 3                # frames 0, 1 were computed in order before it


def test_a_memory_parameter_change_forgets_the_carried_states(session):
    assert [_frames_remembered(session, i) for i in (0, 1)] == [1, 2]
    session.update({"evidence.memory.cell_m": 0.25})
    assert session.wait(timeout=120).result.state.memory.frames == 1      # frame 1 again, from nothing
    assert _frames_remembered(session, 2) == 2


def test_a_cost_change_reuses_the_state_the_frame_started_from(session):
    assert [_frames_remembered(session, i) for i in (0, 1)] == [1, 2]
    session.update({"planner.k_nav": 0.8})                    # the memory does not read it
    assert session.wait(timeout=120).result.state.memory.frames == 2


def test_frame_list_is_a_source():
    frames = _sequence(2)
    source = FrameList(frames, "two")
    assert len(source) == 2 and source[-1] is frames[1] and source.stamps.tolist() == [0.0, 0.2]
    assert source.describe()["frames"] == 2 and source.describe()["kind"] == "frames"
    with pytest.raises(IndexError, match="no frame 2: the source has 2 frame"):
        source[2]
