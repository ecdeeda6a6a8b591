"""Workbench tools in-process: presets and downloads, recording that plays back offline, LNP picking, the goal
gizmo, playing frames, and the compare panel."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from test_workbench import _click
from waiting import until

from app.session import Session
from app.snapshot import Recorder, config_in
from app.workbench import start_workbench
from core.synthetic import Scene, make_frame


@pytest.fixture(scope="module")
def bench(frame, frame_no_mud, tmp_path_factory):
    state = tmp_path_factory.mktemp("state")
    session = Session([frame, frame_no_mud, make_frame(Scene(mud_ahead=False), x=1.0)], source_name="t",
                      state_dir=state)
    handle = start_workbench(session, port=0)
    session.wait(timeout=120)
    until(lambda: handle.workbench.draws >= 1)
    yield handle, session, state
    handle.stop()
    session.close()


def test_presets_save_load_diff_reset_and_downloads(bench):
    handle, session, state = bench
    presets = handle.workbench.panels.presets
    session.update({"planner.k_nav": 0.8, "geometry.var_km": 0.7})
    presets.save("tuned")
    assert (state / "presets" / "tuned.yaml").exists() and "tuned" in presets.presets.options
    presets.show(session.config)
    assert "planner.k_nav" in presets.diff.content and "geometry.var_km" in presets.diff.content
    session.reset("geometry.var_km")
    assert session.config.geometry.var_km == 0.5 and session.config.planner.k_nav == 0.8
    session.reset()
    presets.load("tuned")
    assert session.config.planner.k_nav == 0.8 and session.config.geometry.var_km == 0.7
    name, text = presets.export("our config YAML")
    assert name.endswith(".yaml") and yaml.safe_load(text)["planner"]["k_nav"] == 0.8
    name, text = presets.export("ROS 1 vg_nav.yaml")
    assert name == "vg_nav.yaml" and yaml.safe_load(text)["k_nav"] == 0.8
    presets.load_text(b"planner: {k_nav: 7}\n", "bad.yaml")                       # out of range: refused
    assert "k_nav" in handle.workbench.panels.status._error_text and session.config.planner.k_nav == 0.8
    presets.load_text(b"\xff\xfe", "binary.yaml")
    assert "not UTF-8" in handle.workbench.panels.status._error_text
    session.reset()
    session.wait(timeout=60)


def test_built_in_presets_come_first_read_only_and_keep_tuned_values(bench):
    handle, session, state = bench
    presets = handle.workbench.panels.presets
    assert presets.presets.options[:2] == ("reference (built-in)", "before_issue22 (built-in)")
    session.update({"planner.k_nav": 0.8})
    presets.load("before_issue22")
    assert session.config.visual.strip_columns == "own_azimuth" and session.config.planner.k_nav == 0.8
    presets.show(session.config)
    assert "Procedure: preset before_issue22, not the node's." in presets.diff.content
    presets.save("reference")                                               # a built-in name: refused
    assert "built-in preset (read-only)" in handle.workbench.panels.status._error_text
    assert not (state / "presets" / "reference.yaml").exists()
    presets.load("reference")
    presets.show(session.config)
    assert "Procedure: the node's (preset reference)." in presets.diff.content and session.config.planner.k_nav == 0.8
    assert session.undo() and session.config.visual.strip_columns == "own_azimuth"      # each load is undoable
    session.reset()
    session.wait(timeout=60)
    status = handle.workbench.panels.status
    until(lambda: status._state == "ok" and status._generation == session.generation)
    generation = session.generation
    presets.load("reference")                        # the procedure in force: nothing to run, the badge stays ok
    assert session.generation == generation and status._state == "ok"


def test_recording_plays_back_offline(bench, tmp_path):
    handle, session, _ = bench
    recorder = Recorder(handle.server, tmp_path)
    recorder.start()
    for index in (1, 2, 0):
        session.wait(session.select_frame(index), timeout=60)
        until(lambda index=index: handle.workbench.scene.result.frame is session.frame(index))
        assert recorder.result_drawn()
    path = recorder.stop(session.config, notes="three frames")
    page = path.read_text()
    assert recorder.results == 3 and "__VISER_EMBED_DATA__" in page
    assert yaml.safe_load(config_in(page)) == session.config.model_dump(mode="json")
    assert recorder.stop(session.config) is None                                     # not recording any more


def test_clicking_an_lnp_shows_its_numbers(bench):
    handle, session, _ = bench
    session.wait(session.select_frame(0), timeout=60)
    scene = handle.workbench.scene
    until(lambda: scene.result is not None and scene.result.frame is session.frame(0))
    lnps = scene.result.vg_lnps
    target = lnps.xyz_world[3]
    origin = target + np.array([0.0, 0.0, 6.0])
    scene._clicked("vg_lnps", SimpleNamespace(ray_origin=tuple(origin), ray_direction=(0.0, 0.0, -1.0),
                                              client=None))
    text = handle.workbench.panels.pick.text.content                  # above the tabs (issue 24 item 6)
    assert "VG-LNP 3" in text and f"{lnps.azimuth[3]:+.3f} rad" in text and scene.picked.visible


def test_dragging_the_goal_sets_the_planner_goal(bench):
    handle, session, _ = bench
    handle.workbench._goal_moved(4.25, -3.5)
    config = session.config.planner
    assert (config.goal_x_m, config.goal_y_m, config.use_frame_goal) == (4.25, -3.5, False)
    update = session.wait(timeout=60)
    np.testing.assert_allclose(update.result.goal_xy, [4.25, -3.5])
    session.reset()
    session.wait(timeout=60)


def test_play_advances_frames_and_pause_stops(bench):
    handle, session, _ = bench
    frames = handle.workbench.panels.frames
    frames.rate.value = 20.0
    start = session.frame_index
    frames.play()
    until(lambda: session.frame_index != start, 60)
    frames.pause()
    until(lambda: not frames.playing, 60)         # the player thread has ended: nothing advances the frame now
    stopped = session.frame_index
    session.wait(timeout=60)                      # the stopped frame's run finishes without a further step
    assert session.frame_index == stopped and not frames.playing


def test_compare_panel_runs_three_modes(bench):
    handle = bench[0]
    compare = handle.workbench.panels.compare
    compare.toggle.value = True
    compare.view.visible = True
    compare.refresh()
    assert compare.wait_idle(120)
    assert set(compare.results) == {"G", "V", "VG"}
    assert "| VG |" in compare.table.content and "Modes compared on frame" in compare.table.content
    rows = [line for line in compare.table.content.splitlines() if line.startswith("|")]
    assert rows[0].split("|")[2:5] == [" G ", " V ", " VG "]          # the modes head columns: none is cut off
    assert all(row.count("|") == 5 for row in rows)                   # four columns fit the panel (issue 24)
    compare.toggle.value = False


def test_unticking_compare_hides_its_table_with_the_view(bench):
    handle = bench[0]
    compare = handle.workbench.panels.compare
    _click(compare.toggle, True)
    assert compare.table.visible and compare.view.visible
    assert compare.wait_idle(120) and "Modes compared on frame" in compare.table.content
    _click(compare.toggle, False)
    assert not compare.table.visible and not compare.view.visible
    _click(compare.toggle, True)                       # ticked again: no table of an earlier run meanwhile
    assert compare.table.visible and "Modes compared" not in compare.table.content
    assert compare.wait_idle(120) and "Modes compared on frame" in compare.table.content
    _click(compare.toggle, False)


def test_compare_panel_puts_two_presets_vg_nav_side_by_side(bench):
    from core.presets import apply_preset

    handle, session, _ = bench
    compare = handle.workbench.panels.compare
    _click(compare.toggle, True)
    assert compare.wait_idle(120)
    _click(compare.what, "two presets' VG-Nav")
    assert not compare.preset_a.disabled
    _click(compare.preset_a, "reference")
    _click(compare.preset_b, "before_issue22")
    assert compare.wait_idle(120)
    titles = {key: title for key, (title, _) in compare.runs.items()}
    assert titles == {"A": "preset reference", "B": "preset before_issue22"} and not compare.results
    for key, name in (("A", "reference"), ("B", "before_issue22")):
        ran = compare.runs[key][1]
        want = apply_preset(session.config, name)            # the preset's procedure over the session's config
        assert ran.config.planner.mode == "VG" and ran.config.visual == want.visual
        assert ran.config.geometry == want.geometry and ran.frame is session.result.frame
    assert compare.runs["A"][1].config.visual.angle_frame != compare.runs["B"][1].config.visual.angle_frame
    table = compare.table.content
    assert "Presets' VG-Nav compared on frame" in table
    assert "| preset reference |" in table and "| preset before_issue22 |" in table
    left, right = (compare.view.copies[k].node.position for k in ("A", "B"))
    T = session.result.frame.T_world_lidar
    assert np.allclose(np.linalg.solve(T[:3, :3], np.asarray(left) - np.asarray(right)), (0.0, 22.0, 0.0))
    heights = [compare.view.copies[k].label.position[2] for k in ("A", "B")]
    assert heights[1] - heights[0] == pytest.approx(4.0)                 # the long labels do not overlap
    assert not any(compare.view.copies[m].node.visible for m in ("G", "V", "VG"))
    _click(compare.what, "modes G / V / VG")
    assert compare.wait_idle(120) and set(compare.results) == {"G", "V", "VG"} and not compare.runs
    assert not compare.view.copies["A"].node.visible
    _click(compare.toggle, False)


def test_serve_restores_the_autosaved_config_source_and_frame(tmp_path):
    import argparse

    from app.commands.serve_cmd import build_session
    from core.io import save_sequence

    save_sequence([make_frame(camera=False), make_frame(camera=False, x=1.0)], tmp_path / "seq")
    args = argparse.Namespace(source=str(tmp_path / "seq"), config=None, sim=None, state_dir=str(tmp_path / "state"))
    first, _ = build_session(args)
    first.update({"planner.k_nav": 0.66})
    first.select_frame(1)
    first.close()
    again, _ = build_session(argparse.Namespace(source=None, config=None, sim=None, state_dir=str(tmp_path / "state")))
    try:
        assert again.config.planner.k_nav == 0.66 and again.frame_index == 1
        assert again.source_name == str((tmp_path / "seq").resolve())
    finally:
        again.close()


class _Browser:
    """A client that records the files the server sends it as downloads."""

    def __init__(self) -> None:
        self.files: list[tuple[str, bytes]] = []

    def send_file_download(self, name: str, content: bytes, save_immediately: bool = False) -> None:
        self.files.append((name, content))


def test_snapshots_and_recordings_are_offered_for_download_from_the_browser(bench, tmp_path):
    """Issue 24 item 8: a recording that stopped itself (full) was on the server's disk only, and an earlier file
    could not be fetched again (an exposed server's user has no other way to it)."""
    from app.snapshot import SnapshotPanel

    handle, session, _ = bench
    panel = SnapshotPanel(handle.server.gui, handle.server, folder=tmp_path / "snaps",
                          config=lambda: session.config, describe=lambda: "frame 0")
    browser = _Browser()
    first = panel.snapshot(browser)
    assert browser.files == [(first.name, first.read_bytes())] and f"downloaded as {first.name}" in panel.info.content
    panel.recorder.start()
    session.wait(session.select_frame(1), timeout=60)
    until(lambda: handle.workbench.scene.result.frame is session.frame(1))
    panel.recorder.capacity = panel.recorder.results + 1      # the next drawn result fills it: it stops itself
    panel.result_drawn()
    panel.result_drawn()
    recording = panel.saved[-1]
    assert recording.name.startswith("recording-") and not panel.recorder.recording
    assert panel.files.options[0] == recording.name and first.name in panel.files.options
    assert "Download" in panel.info.content                  # nobody clicked stop: the panel says where it is
    panel.files.value = recording.name
    panel.download(browser)
    assert browser.files[-1] == (recording.name, recording.read_bytes())
    session.wait(session.select_frame(0), timeout=60)


def test_an_upload_through_the_scene_over_our_limit_is_refused_before_viser_buffers_it(bench):
    """Issue 24 item 10: viser holds an upload in memory whole, with no size cap of ours."""
    from viser import _messages

    from app.viser_shim import message_handlers
    from app.workbench import SCENE_UPLOAD_LIMIT

    handle, _, _ = bench
    server, panels = handle.server, handle.workbench.panels
    button = panels.frames.upload
    handlers = message_handlers(server)
    start = _messages.FileTransferStartUpload(source_component_uuid=button._impl.uuid, transfer_uuid="t-big",
                                              filename="huge.bag", mime_type="*/*", part_count=3,
                                              size_bytes=SCENE_UPLOAD_LIMIT + 1)
    for handler in handlers[_messages.FileTransferStartUpload]:
        handler(1, start)
    assert "t-big" not in server.gui._current_file_upload_states
    assert "huge.bag" in panels.status._error_text and "over the limit" in panels.status._error_text
    # A client that declares a small file and sends more: dropped at the first byte past what it declared.
    small = _messages.FileTransferStartUpload(source_component_uuid=button._impl.uuid, transfer_uuid="t-lie",
                                              filename="lie.bag", mime_type="*/*", part_count=2, size_bytes=10)
    for handler in handlers[_messages.FileTransferStartUpload]:
        handler(1, small)
    assert "t-lie" in server.gui._current_file_upload_states
    part = _messages.FileTransferPart(source_component_uuid=button._impl.uuid, transfer_uuid="t-lie", part_index=0,
                                      content=b"x" * 1000)
    for handler in handlers[_messages.FileTransferPart]:
        handler(1, part)
    assert "t-lie" not in server.gui._current_file_upload_states
    panels.show_error("")


@pytest.mark.parametrize("updates", [{"value": "abc"}, {"value": float("nan")}, {"value": float("inf")},
                                     {"value": [1, 2]}, {"nonsense": 1}])
def test_garbage_gui_updates_from_a_raw_websocket_are_one_warning_line(bench, caplog, updates):
    """Issue 24 item 10: viser printed its own tracebacks for NaN, inf or garbage sent over the websocket."""
    import asyncio
    import inspect
    import logging

    from viser import _messages

    from app.viser_shim import message_handlers

    handle, session, _ = bench
    control = handle.workbench.panels.params.controls["planner.k_nav"]
    before = session.config.planner.k_nav
    message = _messages.GuiUpdateMessage(uuid=control.handle._impl.uuid, updates=updates)
    with caplog.at_level(logging.WARNING, logger="app.viser_shim"):
        for handler in message_handlers(handle.server)[_messages.GuiUpdateMessage]:
            outcome = handler(1, message)
            if inspect.iscoroutine(outcome):
                asyncio.run(outcome)
    assert session.config.planner.k_nav == before and control.handle.value == control.to_gui(before)
    lines = [r.getMessage() for r in caplog.records if r.name == "app.viser_shim"]
    assert len(lines) == 1 and "k_nav" in lines[0] and "dropped" in lines[0], lines
