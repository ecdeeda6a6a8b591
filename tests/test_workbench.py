"""The workbench in-process (no browser): GUI built from the config model, ordered and coalesced changes, sync
without loops, errors kept apart from the last good result, the share URL refused, fit, snapshots, latency."""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np
import pytest
import viser
from viser import _messages
from waiting import until

from app.latency import LatencyMeter, change_kind
from app.panels.params import label_for, slider_bounds
from app.session import Session
from app.snapshot import config_in, save_snapshot
from app.tour import NEED_VISUAL, STEPS, every, ordinal
from app.viser_shim import emulate_client_update, message_handlers
from app.workbench import disable_share_url, start_workbench
from core.config import Config, iter_params, load_config, param_folders, with_changes
from core.frame import Frame
from core.pipeline import Pipeline
from core.synthetic import Scene, make_frame


@pytest.fixture(scope="module")
def bench(frame, frame_no_mud, tmp_path_factory):
    """A workbench on three frames: default scene, no mud, and one with no finite point (the engine fails on it)."""
    broken = np.full((50, 3), np.nan, np.float32)
    state = tmp_path_factory.mktemp("state")
    session = Session([frame, frame_no_mud, Frame(broken)], source_name="test", state_dir=state)
    handle = start_workbench(session, port=0)
    session.wait(timeout=120)
    until(lambda: handle.workbench.draws >= 1)
    yield handle, session
    handle.stop()
    session.close()


def _user_change(handle, path: str, value) -> None:
    """What a browser change does: the control's value, then its async callback with a client."""
    control = handle.workbench.panels.params.controls[path]
    emulate_client_update(control.handle, control.to_gui(value))


def _click(handle_obj, value) -> None:
    """What a browser click on a button (group) or a checkbox does: its value, then its callbacks with a client."""
    emulate_client_update(handle_obj, value)


def _settle(handle, session) -> None:
    panels = handle.workbench.panels
    assert panels.params.applier.idle(30)
    session.wait(timeout=60)
    until(lambda: handle.workbench.draws and session.result is not None)


def test_every_parameter_has_one_control_with_the_model_range(bench):
    handle, _ = bench
    controls = handle.workbench.panels.params.controls
    shown = [s for s in iter_params(Config()) if s.folder and s.path != "visual.segmenter.navigable_classes"]
    assert set(controls) == {s.path for s in shown}
    outside = {s.path for s in iter_params() if not s.folder}
    assert outside == {s.path for s in iter_params() if s.path == "version" or s.path.startswith("sim.")}
    folders = handle.workbench.panels._folders
    assert list(folders) == [titles for titles, _ in param_folders()]        # the model's folders, in its order
    assert [folders[t].expand_by_default for t, _ in param_folders()] == [open_ for _, open_ in param_folders()]
    for spec in shown:
        control = controls[spec.path]
        if control.kind == "slider":
            low, high, step = slider_bounds(spec)
            assert (control.handle.min, control.handle.max, control.handle.step) == (low, high, step)
            assert spec.ge <= low and high <= spec.le
        assert spec.path in control.handle.hint and (spec.help[:30] in control.handle.hint)
    k_nav = controls["planner.k_nav"]
    assert k_nav.kind == "slider" and (k_nav.handle.min, k_nav.handle.max) == (0.5, 0.99)
    assert controls["planner.goal_x_m"].kind == "number"         # +-1e5 m: a field, validated by the model
    assert label_for(next(s for s in iter_params() if s.path == "geometry.rho_g_m")) == "rho_g (m)"


def test_slider_bounds_stay_inside_the_model_range():
    import dataclasses

    spec = next(s for s in iter_params() if s.path == "geometry.fit.learning_rate")
    floor = dataclasses.replace(spec, ge=1e-6, le=10.0, step=0.01, lower_open=False, upper_open=False)
    assert slider_bounds(floor) == (0.01, 10.0, 0.01)                 # not 0.0, which the model refuses
    odd = dataclasses.replace(floor, ge=0.3, le=0.999)
    assert slider_bounds(odd) == (0.3, 0.99, 0.01)                    # 0.3 * 100 is 30.000000000000004


def test_changes_apply_in_order_and_the_last_wins(bench):
    handle, session = bench
    values = [round(0.5 + 0.01 * i, 2) for i in range(40)]
    for value in values:
        _user_change(handle, "planner.k_dir", value)
    _settle(handle, session)
    assert session.config.planner.k_dir == values[-1]
    until(lambda: session.result.config.planner.k_dir == values[-1])
    assert handle.workbench.panels.params.controls["planner.k_dir"].handle.value == values[-1]
    session.reset()
    _settle(handle, session)


def test_a_sync_between_a_browser_value_and_its_callback_keeps_the_users_value(bench):
    """viser sets a control's value from the browser, then runs its callback: a sync in between must not write the
    session's older value over it (the callback would then submit the old value in the user's name)."""
    handle, session = bench
    controls = handle.workbench.panels.params
    control = controls.controls["planner.k_dir"]
    _user_change(handle, "planner.k_dir", 0.61)
    _settle(handle, session)
    control.handle._impl.value = control.to_gui(0.62)            # the browser's value, its callback not yet run
    controls.sync(session.config)                                 # the session still says 0.61
    assert control.handle.value == control.to_gui(0.62)
    for callback in list(control.handle._impl.update_cb):        # now viser runs the callback
        outcome = callback(viser.GuiEvent(client=object(), client_id=1, target=control.handle))
        if outcome is not None:
            asyncio.run(outcome)
    _settle(handle, session)
    assert session.config.planner.k_dir == 0.62
    session.update({"planner.k_dir": 0.63})                       # a change from elsewhere still shows
    assert control.handle.value == control.to_gui(0.63)
    session.reset()
    _settle(handle, session)


def test_config_changed_elsewhere_shows_in_the_gui(bench):
    handle, session = bench
    controls = handle.workbench.panels.params.controls
    session.update({"planner.k_nav": 0.77, "planner.mode": "G"})
    assert controls["planner.k_nav"].handle.value == 0.77 and controls["planner.mode"].handle.value == "G"
    session.undo()
    assert controls["planner.k_nav"].handle.value == 0.5 and controls["planner.mode"].handle.value == "VG"
    _settle(handle, session)


def test_out_of_range_number_is_reported_and_reverted(bench):
    handle, session = bench
    before = session.config
    _user_change(handle, "planner.goal_x_m", 2e5)
    _settle(handle, session)
    status = handle.workbench.panels.status
    assert session.config == before
    assert "goal_x_m" in status._error_text and "1e+05" in status._error_text.replace("100000.0", "1e+05")
    assert handle.workbench.panels.params.controls["planner.goal_x_m"].handle.value == before.planner.goal_x_m


def test_a_later_good_change_clears_the_not_applied_box(bench):
    handle, session = bench
    status = handle.workbench.panels.status
    _user_change(handle, "planner.goal_x_m", 2e5)
    _settle(handle, session)
    assert status._error_text.startswith("Not applied") and status.error.visible
    _user_change(handle, "planner.k_nav", 0.6)
    _settle(handle, session)
    assert session.config.planner.k_nav == 0.6
    assert status._error_text == "" and not status.error.visible
    session.reset()
    _settle(handle, session)


def test_undo_redo_reset_and_frame_steps_are_measured(bench):
    handle, session = bench
    panels = handle.workbench.panels
    session.update({"planner.k_nav": 0.7})
    _settle(handle, session)

    def samples() -> int:
        return sum(n for _, n in panels.latency.medians().values())

    for group, choice in ((panels.history, "undo"), (panels.history, "redo"), (panels.history, "reset all"),
                          (panels.frames.step_buttons, "next >>"), (panels.frames.step_buttons, "<< prev")):
        before = samples()
        _click(group, choice)
        _settle(handle, session)
        until(lambda before=before: samples() == before + 1)
        assert f'data-count="{before + 1}"' in panels.status.latency_line.content, choice
    assert session.frame_index == 0 and session.config == Config()
    _settle(handle, session)


def test_engine_failure_keeps_the_last_good_result(bench):
    handle, session = bench
    good = session.result
    session.select_frame(2)
    update = session.wait(timeout=60)
    assert "no finite points" in update.error and update.result is good
    until(lambda: "Engine:" in handle.workbench.panels.status._error_text)
    assert 'data-state="error"' in handle.workbench.panels.status.status.content
    session.select_frame(0)
    _settle(handle, session)
    until(lambda: handle.workbench.panels.status._error_text == "")


def test_class_checkboxes_follow_the_frame_and_submit_the_list(bench):
    handle, session = bench
    classes = handle.workbench.panels.classes
    assert set(classes.boxes) == {"grass", "mud"} and classes.boxes["grass"].value
    emulate_client_update(classes.boxes["mud"], True)
    _settle(handle, session)
    assert session.config.visual.segmenter.navigable_classes == ["grass", "mud"]
    until(lambda: session.result.vg_lnps.navigable.all())
    session.reset()
    _settle(handle, session)
    until(lambda: not classes.boxes["mud"].value)


def test_share_url_requests_open_nothing(monkeypatch, caplog):
    import viser._viser as viser_module

    opened = []
    monkeypatch.setattr(viser_module, "ViserTunnel", lambda *a, **k: opened.append(a) or pytest.fail("tunnel"))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        disable_share_url(server)
        handlers = message_handlers(server)
        assert _messages.ShareUrlDisconnect not in handlers and len(handlers[_messages.ShareUrlRequest]) == 1
        with caplog.at_level("WARNING", logger="app.workbench"):
            handlers[_messages.ShareUrlRequest][0](7, _messages.ShareUrlRequest())
            assert server.request_share_url() is None
        # Both were answered in this thread by the workbench's refusals, the one handler registered: nothing went
        # to viser's thread pool, where its own handler would have opened the tunnel later.
        assert [r.getMessage().split(":")[0] for r in caplog.records if r.name == "app.workbench"] == [
            "client 7 asked for a share URL", "request_share_url() called"]
        assert opened == [] and server._share_tunnel is None
    finally:
        server.stop()


def test_fit_raises_the_elbo_and_cancel_applies_nothing(frame_no_mud, tmp_path):
    session = Session([frame_no_mud], state_dir=tmp_path,
                      config=with_changes(Config(), {"geometry.fit.iterations": 3, "planner.mode": "G"}))
    try:
        before = session.wait(timeout=120).result.g_gp.elbo
        seen = []
        report = session.fit_g_hyperparameters(callback=lambda i, e: seen.append((i, e)))
        assert not report.cancelled and report.elbo_after > report.elbo_before and seen
        after = session.wait(timeout=60).result.g_gp.elbo
        assert after > before and session.config.geometry.kernel.lengthscale_azimuth_rad != 0.09
        assert load_config(tmp_path / "config.yaml") == session.config          # saved, undoable
        config = session.config
        cancelled = session.fit_g_hyperparameters(callback=lambda i, e: False)
        assert cancelled.cancelled and session.config == config
        assert session.undo() and session.config.geometry.kernel.lengthscale_azimuth_rad == 0.09
    finally:
        session.close()


def test_snapshot_is_standalone_html_with_the_config(bench, tmp_path):
    handle, session = bench
    path = save_snapshot(handle.server, session.config, tmp_path, notes="frame 0")
    page = path.read_text()
    assert "__VISER_EMBED_DATA__" in page and "vgnav-config" in page
    assert load_config_text(config_in(page)) == session.config


def load_config_text(text: str) -> Config:
    """A Config from YAML text."""
    import yaml

    from core.config import config_from_dict

    return config_from_dict(yaml.safe_load(text))


def test_latency_meter_pairs_either_order(frame):
    result = Pipeline(Config()).run(frame)
    samples = []
    meter = LatencyMeter(on_sample=lambda kind, ms: samples.append((kind, ms)))
    t0 = time.perf_counter()
    meter.input(5, t0)
    meter.drawn(result, 5)                       # drawn after the input was stamped
    meter.drawn(result, 7)
    meter.input(7, t0)                           # stamped after it was drawn
    meter.input(6, t0)                           # overtaken by 7: not a sample
    assert [kind for kind, _ in samples] == ["new frame", "new frame"] and len(meter.samples["new frame"]) == 2
    assert change_kind(Pipeline(Config()).run(frame)) == "new frame"


def test_tour_texts_carry_the_frames_numbers(frame):
    vg = Pipeline(Config()).run(frame)
    texts = [step.text(vg) for step in STEPS]
    assert f"{vg.occupancy.n_kept:,}" in texts[1] and f"{len(vg.g_lnps)}" in texts[4]
    assert "k_nav" in texts[7] and "v = " in texts[8]
    lidar_only = Pipeline(Config()).run(make_frame(Scene(mud_ahead=False), camera=False))
    assert [step.text(lidar_only) for step in STEPS][5:8] == [NEED_VISUAL] * 3


def test_tour_says_the_inducing_count_asked_and_used_in_plain_english(frame):
    result = Pipeline(Config()).run(frame, with_changes(Config(), {"geometry.num_inducing": 100}))
    used, n = result.g_gp.num_inducing, result.g_gp.num_data
    assert used == len(range(0, n, n // 100)) != 100                      # the reference's stride rounds up
    text = STEPS[2].text(result)
    assert f"**M = {used}** inducing points (M = 100 asked" in text and f"every {ordinal(n // 100)} point" in text
    exact = Pipeline(Config()).run(frame, with_changes(Config(), {"geometry.inducing": "kmeans"}))
    assert "**M = 400** inducing points for n" in STEPS[2].text(exact)
    assert "Every azimuth column is kept" in STEPS[1].text(result)                 # the node strides none
    strided = Pipeline(Config()).run(frame, with_changes(Config(), {"geometry.azimuth_stride": 3}))
    assert "Every 3rd azimuth column is kept" in STEPS[1].text(strided)
    assert [ordinal(k) for k in (1, 2, 3, 4, 11, 12, 13, 21, 22, 23, 101, 111, 112)] == \
        ["1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "23rd", "101st", "111th", "112th"]
    assert every(1, "point") == "every point"


def test_two_sessions_do_not_share_controls(frame, tmp_path):
    """Two workbenches (two servers) each follow their own session; one server is shared by its tabs."""
    one = Session([frame], state_dir=tmp_path / "a")
    two = Session([frame], state_dir=tmp_path / "b")
    a, b = start_workbench(one, port=0), start_workbench(two, port=0)
    try:
        assert a.port != b.port
        one.update({"planner.k_nav": 0.6})
        assert a.workbench.panels.params.controls["planner.k_nav"].handle.value == 0.6
        assert b.workbench.panels.params.controls["planner.k_nav"].handle.value == 0.5
    finally:
        a.stop(), b.stop(), one.close(), two.close()


def test_concurrent_changes_from_threads_end_consistent(bench):
    handle, session = bench
    threads = [threading.Thread(target=_user_change, args=(handle, "planner.k_elv", round(0.1 * i, 1)))
               for i in range(10)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    _settle(handle, session)
    shown = handle.workbench.panels.params.controls["planner.k_elv"].handle.value
    assert session.config.planner.k_elv == shown                     # GUI and session agree
    session.reset()
    _settle(handle, session)


def test_the_tours_markdown_has_no_stray_asterisk_and_names_the_robot_files_gains(frame):
    """Issue 24 item 9: step 9 showed 'rho = 5.00 m**' (the a* and rho* asterisks broke the bold), and its motion
    law named k_b where the exported KB is motion.k_heading."""
    import re

    vg = Pipeline(Config()).run(frame)
    for step in STEPS:
        text = step.text(vg)
        star = re.search(r"[A-Za-z]\*(?!\*)[ =,|)]", text)          # a* or rho* as a name: markdown emphasis
        assert star is None, (step.title, text[max(0, star.start() - 30):star.end() + 30])
        assert text.replace("\\*", "").count("**") % 2 == 0, (step.title, text)
    selection = STEPS[8].text(vg)
    assert "a\\* = " in selection and "rho\\* = " in selection
    assert "KP" in selection and "KA" in selection and "motion.k_heading" in selection and "KB" in selection


def test_a_clicked_lnp_shows_its_numbers_above_the_tabs_whichever_tab_is_open(bench):
    """Issue 24 item 6: the inspector sat at the bottom of the Layers tab, out of view; on the other tabs (the
    Method tab where one tunes) a click showed nothing."""
    from types import SimpleNamespace

    handle, session = bench
    _settle(handle, session)
    workbench, result = handle.workbench, session.result
    lnps = result.vg_lnps
    target = lnps.xyz_world[len(lnps) // 2]
    event = SimpleNamespace(ray_origin=tuple(target + (0.0, 0.0, 10.0)), ray_direction=(0.0, 0.0, -1.0), client=None)
    pick = workbench.panels.pick
    assert not pick.folder.visible                            # nothing clicked yet: no empty box above the tabs
    workbench.scene._clicked("vg_lnps", event)
    assert pick.folder.visible and f"**VG-LNP {len(lnps) // 2}**" in pick.text.content and "C_vg" in pick.text.content
    import re

    rows = [line for line in pick.text.content.splitlines() if line.startswith("| ")]
    assert all(len(re.split(r"(?<!\\)\|", row)) == 4 for row in rows), rows    # |a| inside a cell is escaped
    assert pick.folder._impl.parent_container_id == "root"   # in no tab: seen on Method, Layers, Frames, Tools, Tune
    assert pick.folder.order < workbench.panels.tabs.order
    _click(pick.dismiss, True)
    assert not pick.folder.visible
