"""The live robot against a real Foxglove SDK server in the test process (scripts/fake_robot.py) streaming the
shipped bags at 10 Hz with the reference node's parameters: frames arrive and their results equal the bag's,
parameters are pushed and read back (accepted, refused), the server is stopped and restarted mid-stream, a
malformed message is counted, a recording reopens as a source; the ROS 1 bag as ros1 channels too."""

from __future__ import annotations

import time

import numpy as np
import pytest
from live_support import ROS1_BAG, ROS2_BAG, robot, same_frame, same_result
from waiting import until

from app.live import LiveLink
from app.session import Session
from core.io import open_source
from core.pipeline import Pipeline


def _link(bag, data_dir) -> tuple[Session, LiveLink, object]:
    source = open_source(bag, progress=False)
    session = Session(source, source_name=str(bag))
    session.wait(timeout=300)
    return session, LiveLink(session, data_dir=data_dir), source


def _compare_live_with_bag(session: Session, link: LiveLink, bag, count: int = 3) -> set[float]:
    """Wait for `count` live frames of distinct stamps; each one's frame and result equal the bag's frame."""
    seen: set[float] = set()
    pipeline = Pipeline(session.config)
    deadline = time.monotonic() + 120
    while len(seen) < count and time.monotonic() < deadline:
        update = session.wait(timeout=60)
        result = update.result
        if result is None or not link.status()["showing_live"] or round(result.frame.stamp, 3) in seen:
            time.sleep(0.05)
            continue
        index = int(np.argmin(np.abs(bag.stamps - result.frame.stamp)))
        same_frame(result.frame, bag[index])
        same_result(result, pipeline.run(bag[index]))
        seen.add(round(result.frame.stamp, 3))
    assert len(seen) >= count, f"only {len(seen)} distinct live frames compared"
    return seen


@pytest.fixture
def ros2(tmp_path):
    fake = robot(ROS2_BAG, read_only=("gp_nav_indpts_sz",))
    session, link, bag = _link(ROS2_BAG, tmp_path)
    yield fake, session, link, bag
    link.close()
    session.close()
    fake.stop()


def test_live_frames_give_the_results_of_the_same_frames_loaded_from_the_bag(ros2) -> None:
    fake, session, link, bag = ros2
    status = link.connect(fake.url)
    assert status["connected"] and status["server"]["name"] == "vgnav fake robot"
    until(lambda: link.status()["shown"] >= 2, 60)
    status = link.status()
    assert status["ros"] == 2
    assert status["streams"]["lidar"] == "/mid/points" and status["streams"]["pose"] == "/ground_truth/state"
    _compare_live_with_bag(session, link, bag, count=4)
    status = link.status()
    assert 0.0 < status["live_rate_hz"] <= 12.0            # 10 Hz streamed (fewer scans when the machine is busy)
    assert 0.0 < status["topics"]["/mid/points"]["rate_hz"] <= 12.0
    assert status["frame_age_s"] is not None and status["frame_age_s"] < 5.0
    assert status["decode_errors"] == {} and status["frame_errors"] == {}
    assert session.source_name == f"live:{fake.url}"


def test_a_push_of_k_nav_is_read_back_by_the_server_and_a_refused_parameter_is_reported(ros2) -> None:
    fake, session, link, _ = ros2
    link.connect(fake.url)
    session.update({"planner.k_nav": 0.77, "geometry.num_inducing": 300})
    plan = link.parameters()                               # a diff only: nothing is sent
    assert fake.sets == [] and fake.refused == []
    to_send = {c.name: (c.robot, c.ours) for c in plan.changes if c.outcome == "to send"}
    assert to_send == {"/vg_nav.k_nav": (0.5, 0.77), "/vg_nav.gp_nav_indpts_sz": (400, 300)}
    assert plan.counts()["unchanged"] == len(plan.changes) - 2
    done = link.push()
    outcome = {c.name: c.outcome for c in done.changes}
    assert outcome["/vg_nav.k_nav"] == "accepted" and outcome["/vg_nav.gp_nav_indpts_sz"] == "refused"
    assert fake.parameters["/vg_nav.k_nav"] == 0.77         # what the server holds now
    assert fake.parameters["/vg_nav.gp_nav_indpts_sz"] == 400
    assert fake.sets == [("/vg_nav.k_nav", 0.77)]           # only what differed was sent
    assert any("reads its parameters once" in note for note in done.notes)
    again = link.push()                                    # the robot holds k_nav now: only the refused one is sent
    assert [c.name for c in again.changes if c.outcome == "accepted"] == []
    assert fake.sets == [("/vg_nav.k_nav", 0.77)]


def test_the_server_stopped_and_restarted_mid_stream_is_reconnected_and_the_last_frame_stays(ros2) -> None:
    fake, session, link, _ = ros2
    link.connect(fake.url)
    until(lambda: link.status()["shown"] >= 3, 60)
    fake.stop()
    until(lambda: not link.status()["connected"], 20)
    status = until(lambda: (s := link.status())["state"].startswith("reconnecting") and s, 20)
    assert "connection refused" in status["state"] or "closed" in status["state"]
    time.sleep(1.0)                                       # a scan that came before the drop may still be shown
    session.wait(timeout=60)
    frame = session.frame()
    time.sleep(1.5)
    assert session.frame() is frame and link.status()["showing_live"]     # the last frame stays on screen
    shown = link.status()["shown"]
    fake.start()                                                          # the same port again
    until(lambda: link.status()["connected"], 30)
    assert link.status()["reconnects"] == 1
    until(lambda: link.status()["shown"] >= shown + 3, 60)               # frames flow again


def test_a_malformed_message_is_counted_under_its_topic_and_the_stream_goes_on(ros2) -> None:
    fake, _, link, _ = ros2
    link.connect(fake.url)
    until(lambda: link.status()["shown"] >= 2, 60)
    fake.inject("/mid/points", b"\x00\x01\x00\x00garbage")
    fake.inject("/ground_truth/state", b"")
    status = until(lambda: (s := link.status())["decode_errors"].get("/mid/points") and s, 20)
    assert status["decode_errors"] == {"/mid/points": 1, "/ground_truth/state": 1}
    assert status["topics"]["/mid/points"]["first_error"]
    shown = status["shown"]
    until(lambda: link.status()["shown"] >= shown + 3, 60)
    assert link.status()["connected"]


def test_pause_freezes_the_frame_while_the_stream_goes_on_and_a_recording_reopens_as_the_bag(ros2, tmp_path) -> None:
    fake, session, link, bag = ros2
    link.connect(fake.url)
    until(lambda: link.status()["shown"] >= 2, 60)
    link.pause(True)
    session.wait(timeout=60)
    index, scans = session.frame_index, link.status()["scans"]
    name = link.start_recording(seconds=1.5)
    until(lambda: link.status()["recording"] is None, 20)
    assert session.frame_index == index and link.status()["scans"] >= scans + 10     # frozen; the stream went on
    assert link.status()["last_recording"] == name and (tmp_path / name).is_file()
    assert not list(tmp_path.glob(".*.part"))
    with open_source(tmp_path / name, progress=False) as recording:
        described = recording.describe()
        assert len(recording) >= 10
        assert described["extrinsics"]["lidar"]["source"] == "tf_static"
        assert set(described["streams"]) == {"lidar", "labels", "depth", "color", "camera_info", "pose", "goal",
                                              "tf_static"}
        for i in (0, len(recording) // 2, len(recording) - 1):
            frame = recording[i]
            same_frame(frame, bag[int(np.argmin(np.abs(bag.stamps - frame.stamp)))])
    link.pause(False)
    until(lambda: session.frame_index > index, 30)


def test_a_ros1_robot_streams_ros1msg_channels_and_takes_ros1_parameter_names(tmp_path) -> None:
    fake = robot(ROS1_BAG)
    session, link, bag = _link(ROS1_BAG, tmp_path)
    try:
        link.connect(fake.url)
        until(lambda: link.status()["shown"] >= 2, 60)
        assert link.status()["ros"] == 1
        assert {c.encoding for c in link.stream.chosen_channels()} == {"ros1"}
        _compare_live_with_bag(session, link, bag, count=3)
        name = link.start_recording(seconds=1.0)
        until(lambda: link.status()["recording"] is None, 20)
        with open_source(tmp_path / name, progress=False) as recording:
            assert recording.describe()["format"] == "MCAP (ros1 profile)"
            frame = recording[len(recording) // 2]
            same_frame(frame, bag[int(np.argmin(np.abs(bag.stamps - frame.stamp)))])
        session.update({"planner.k_nav": 0.77})
        done = link.push()
        assert {c.name: c.outcome for c in done.changes}["/k_nav"] == "accepted"
        assert fake.parameters["/k_nav"] == 0.77
    finally:
        link.close()
        session.close()
        fake.stop()
