"""End to end in headless Chromium against a real `vgnav serve` on synthetic frames built for each check.

One server and one tab serve most tests, in order (each leaves the config as it found it); the restart test
has its own server. Scene content is checked in the decoded websocket frames, the result in the status
element that the workbench sends in the same atomic message group. Latency medians are measured and reported
step by step (`test_latency_medians`, tests/browser_timeline.py), not asserted.
"""

from __future__ import annotations

import importlib.util
import os
import re
import statistics
from pathlib import Path

import browser_harness as bh
import browser_timeline
import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.browser

SERVER_SIDE = ("cost only", "G-SGP refit", "N-SGP refit")


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    return bh.write_sources(tmp_path_factory.mktemp("sources"))


@pytest.fixture(scope="module")
def browser():
    with bh.chromium() as browser:
        yield browser


@pytest.fixture(scope="module")
def served(sources, tmp_path_factory):
    state = tmp_path_factory.mktemp("state")
    server = bh.Serve([str(sources["sequence"]), "--port", "0", "--state-dir", str(state),
                       "--data-dir", str(sources["sequence"].parent)]).start()   # Open path opens from there
    yield server, state
    server.stop()


@pytest.fixture(scope="module")
def page(browser, served):
    server, _ = served
    tab = bh.Page(browser, server.url, viewport=(1280, 800))
    yield tab
    outside = [u for u in tab.requests if not u.startswith((server.url, "blob:", "data:"))]
    tab.close()
    assert outside == [], f"requests left the machine: {outside}"


def _next_generation(page: bh.Page, before: dict, **want) -> dict:
    """Wait for a newer result than `before` whose status has the attributes `want` (dashes for underscores)."""
    expected = {k.replace("_", "-"): v for k, v in want.items()}
    return page.wait_status(lambda s: int(s["generation"]) > int(before["generation"])
                            and all(s.get(k) == v for k, v in expected.items()) and s.get("state") != "computing")


def _canvas_shot(page: bh.Page, path: Path) -> np.ndarray:
    from PIL import Image

    page.page.locator("canvas").first.screenshot(path=str(path))
    return np.asarray(Image.open(path).convert("RGB"), np.int16)


def _layer_toggle(page: bh.Page, title: str):
    return page.page.locator("label", has_text=title).first


def test_page_loads_and_renders_the_scene(page, tmp_path):
    status = page.status()
    assert status["state"] == "ok" and status["frame"] == "0" and status["mode"] == "VG"
    page.page.wait_for_timeout(1500)
    full = _canvas_shot(page, tmp_path / "scene.png")
    page.tab("Layers")
    shown = ["Raw LiDAR cloud", "Variance surface", "Navigability cloud", "N-SGP navigability", "VG-LNPs",
             "Selected LNP", "Robot, LiDAR", "Camera frustum", "Goal (drag"]
    for title in shown:
        page.control(_layer_toggle(page, title).inner_text().strip()).click()
    page.page.wait_for_timeout(2500)
    empty = _canvas_shot(page, tmp_path / "empty.png")
    for title in shown:
        page.control(_layer_toggle(page, title).inner_text().strip()).click()
    page.tab("Method")
    background = np.median(empty.reshape(-1, 3), axis=0)
    drawn = np.abs(full - background).sum(axis=2) > 60
    changed = np.abs(full - empty).sum(axis=2) > 60
    assert drawn.mean() > 0.05, "the scene is (nearly) blank"
    assert changed.mean() > 0.05, "the layers do not change the render"
    assert len(np.unique(full.reshape(-1, 3)[drawn.ravel()] // 32, axis=0)) > 12   # many colours, not one blob


def test_k_nav_changes_the_selected_lnp(page):
    before = page.status()
    assert before["selected-status"] == "outside-fov"             # k_nav 0.5: the goal side wins
    mark = len(page.frames)
    page.press("k_nav", "End")
    after = _next_generation(page, before, k_nav="0.9900")
    assert after["selected-status"] == "navigable" and after["selected-azimuth"] != before["selected-azimuth"]
    moved = bh.prop_values(page.messages_since(mark), "/lnp/selected/highlight", "position")
    moved += [m for m in page.messages_since(mark) if m.get("name") == "/lnp/selected/highlight"
              and m.get("type") == "SetPositionMessage"]
    assert moved, "the highlight of the selected LNP did not move"
    page.press("k_nav", "Home")
    _next_generation(page, after, k_nav="0.5000", selected_status="outside-fov")


def test_arrow_keys_on_a_slider_move_the_slider_not_the_camera(page):
    before = page.status()
    marks = browser_timeline.mark(page.page)
    page.control("k_nav").focus()
    page.page.keyboard.down("ArrowRight")        # held: viser's client would turn the camera while it is down
    page.page.wait_for_timeout(600)
    page.page.keyboard.up("ArrowRight")
    after = _next_generation(page, before, k_nav="0.5100")
    page.page.wait_for_timeout(800)
    sent = [kind for _, kind in browser_timeline.since(page.page, marks)["sends"]]
    assert "GuiUpdateMessage" in sent and "ViewerCameraMessage" not in sent, sent
    page.press("k_nav", "ArrowLeft")
    _next_generation(page, after, k_nav="0.5000")


def test_frame_slider_loads_another_frame(page, sources):
    from core.io import load_frame

    points = load_frame(sources["sequence"] / "frame_000002.npz").lidar_points
    page.tab("Frames")
    for want in ("1", "2"):                      # frame 2 is 1 m further on (frames 0 and 1 share their cloud)
        before = page.status()
        mark = len(page.frames)
        page.press("Frame", "ArrowRight")
        _next_generation(page, before, frame=want)
    clouds = bh.prop_values(page.messages_since(mark), "/lidar/raw/points", "points")
    assert clouds and clouds[-1].size == 3 * int(np.isfinite(points).all(axis=1).sum())
    np.testing.assert_allclose(clouds[-1].reshape(-1, 3)[:100], points[np.isfinite(points).all(axis=1)][:100])
    before = page.status()
    page.press("Frame", "ArrowLeft")
    _next_generation(page, before, frame="1")
    page.tab("Method")


def test_mud_toggle_changes_the_vg_lnp_colours(page):
    before = page.status()
    assert before["frame"] == "1" and abs(float(before["selected-azimuth"])) > 0.2    # it avoids the mud
    mark = len(page.frames)
    page.control("mud navigable").click()
    after = _next_generation(page, before)
    assert abs(float(after["selected-azimuth"])) < 0.15                                 # now straight on
    messages = page.messages_since(mark)
    colours = [v for name in ("navigable", "non-navigable") for v in
               bh.prop_values(messages, f"/lnp/vg/{name}", "batched_colors")]
    assert colours, "no VG-LNP colour update was sent"
    assert not bh.prop_values(messages, "/lidar/raw/points", "points")                  # nothing else re-sent
    page.control("mud navigable").click()
    _next_generation(page, after, selected_azimuth=before["selected-azimuth"])


def test_inducing_count_refits_and_updates_the_variance_layer(page):
    before = page.status()
    mark = len(page.frames)
    for _ in range(10):                                   # 400 -> 300 (a step of 10 may keep the same stride)
        page.press("num_inducing", "ArrowLeft")
    page.wait_status(lambda s: page.slider_value("num_inducing") == 300 and s["elbo"] != before["elbo"])
    messages = page.messages_since(mark)
    assert bh.prop_values(messages, "/geometry/variance/points", "colors"), "the variance layer was not re-sent"
    for _ in range(10):
        page.press("num_inducing", "ArrowRight")
    page.wait_status(lambda s: s["elbo"] == before["elbo"])


def test_fit_button_raises_the_elbo(page):
    page.page.get_by_text("Fit hyperparameters (ELBO)", exact=True).click()
    page.type_number("fit iterations", "3")
    before = page.wait_status(lambda s: s.get("state") == "ok")
    page.page.get_by_role("button", name="Fit G-SGP hyperparameters (ELBO)").click()
    readout = page.page.locator("[data-testid=fit]")
    page.page.wait_for_function("() => (document.querySelector('[data-testid=fit]') || {}).innerText"
                                "?.includes('last fit')", timeout=180_000)
    after = _next_generation(page, before)
    assert float(after["elbo"]) > float(before["elbo"])
    assert "last fit" in readout.inner_text() and "&rarr;" not in readout.inner_text()
    page.page.get_by_role("button", name="undo").click()          # back to the reference kernel
    page.wait_status(lambda s: s.get("elbo") == before["elbo"])
    page.page.get_by_role("button", name="undo").click()          # and to 50 iterations
    page.page.wait_for_function("() => document.querySelector('[data-testid=diff]') === null || "
                                "!document.body.innerText.includes('geometry.fit.iterations')", timeout=30_000)


def test_out_of_range_number_shows_the_error_and_keeps_the_result(page):
    before = page.settled()
    page.type_number("goal_x (m)", "200000")
    page.page.wait_for_selector("[data-testid=error]", timeout=30_000)
    text = page.error_text()
    assert "goal_x_m" in text and "allowed" in text
    assert float(page.control("goal_x (m)").input_value()) == 12.0
    assert page.status()["generation"] == before["generation"]


def test_a_typo_in_a_number_field_keeps_the_value_and_says_so(page):
    """Issue 24 item 10: 'abc' in a number field emptied it without a word (viser's number input drops the
    letters); the field gets its value back on leaving it, with a note beside it."""
    before = page.settled()
    field = page.control("goal_x (m)")
    field.click()
    field.press("Control+a")
    field.type("abc")
    field.press("Tab")
    note = page.page.locator(".vgnav-number-note").first
    note.wait_for(timeout=10_000)
    assert "not a number" in note.inner_text() and "12" in note.inner_text()
    assert float(page.control("goal_x (m)").input_value()) == 12.0
    page.page.wait_for_timeout(1000)
    assert page.status()["generation"] == before["generation"]


def test_unreadable_upload_shows_the_error(page, sources):
    before = page.settled()
    page.tab("Frames")
    with page.page.expect_file_chooser() as chooser:
        page.page.get_by_role("button", name="Upload a frame or bag").click()
    chooser.value.set_files(str(sources["broken"]))
    page.page.wait_for_function("() => (document.querySelector('[data-testid=error]') || {}).innerText"
                                "?.includes('broken.npz')", timeout=30_000)
    assert page.status()["frame"] == before["frame"] and page.status()["state"] == "ok"
    page.tab("Method")


def test_a_frame_the_engine_fails_on_keeps_the_last_result(page, served):
    server, _ = served
    before = page.status()
    page.tab("Frames")
    page.press("Frame", "End")                                       # frame 3: no finite point
    failed = page.wait_status(lambda s: s.get("state") == "error")
    assert failed["frame"] == before["frame"]                       # the last good result is still shown
    assert "no finite points" in page.error_text()
    page.press("Frame", "Home")
    page.wait_status(lambda s: s.get("state") == "ok" and s.get("frame") == "0")
    page.tab("Method")
    assert server.alive


def test_two_tabs_see_the_same_state(browser, served, page):
    server, _ = served
    other = bh.Page(browser, server.url, viewport=(1000, 700))
    try:
        before = page.status()
        page.press("k_nav", "ArrowRight")
        after = _next_generation(page, before, k_nav="0.5100")
        other.wait_status(lambda s: s.get("generation") == after["generation"])
        assert other.slider_value("k_nav") == 0.51
        other.press("k_nav", "ArrowLeft")
        _next_generation(page, after, k_nav="0.5000")
        assert page.slider_value("k_nav") == 0.5
    finally:
        other.close()


def test_a_burst_of_50_moves_ends_on_the_last_without_backlog(page):
    before = page.status()
    control = page.control("k_nav")
    control.focus()
    start = len(page.probe()["inputs"])
    control.evaluate("""(thumb) => { const keys = Array(30).fill('ArrowRight').concat(Array(20).fill('ArrowLeft'));
        keys.forEach((key, i) => setTimeout(() => thumb.dispatchEvent(new KeyboardEvent('keydown',
            {key, code: key, bubbles: true, cancelable: true})), 20 * i)); }""")   # 50 moves in 1 s
    try:
        # the way up passes 0.60 too: wait for every move to be sent, then for the result to settle
        page.page.wait_for_function(f"window.__wb.inputs.length >= {start + 50}", timeout=20_000)
        final = page.settled()
        assert final["k-nav"] == "0.6000" and int(final["generation"]) > int(before["generation"])
        inputs = page.probe()["inputs"][start:]
        span_ms = inputs[-1][0] - inputs[0][0]
        print(f"\nburst: 50 key moves over {span_ms:.0f} ms")
        assert len(inputs) == 50 and span_ms < 3000
        shown = {a["generation"] for _, a in page.probe()["status"]
                 if int(a["generation"]) > int(before["generation"]) and a["state"] == "ok"}
        assert len(shown) < 50                                       # queued moves were coalesced
        page.page.wait_for_timeout(1500)
        assert page.status()["generation"] == final["generation"] and page.status()["state"] == "ok"   # no backlog
        assert page.slider_value("k_nav") == 0.6
    finally:                                                         # the next tests start from the defaults
        page.press("k_nav", "Home")
        page.wait_status(lambda s: s.get("k-nav") == "0.5000" and s.get("state") == "ok")


def test_compare_view_tour_and_snapshot(page, served, browser, tmp_path):
    _, state = served
    page.tab("Tools")
    page.control("Compare G / V / VG side by side").click()
    page.page.get_by_text("Modes compared on frame").wait_for(timeout=120_000)
    page.page.wait_for_timeout(2000)
    page.page.screenshot(path=str(tmp_path / "compare.png"))
    page.control("Compare G / V / VG side by side").click()
    page.page.get_by_role("button", name="start").click()
    page.page.get_by_text("1. Raw LiDAR cloud P_l").wait_for(timeout=30_000)
    for _ in range(8):
        page.page.get_by_role("button", name="next >>").click()
    page.page.get_by_text("9. Selection and command").wait_for(timeout=30_000)
    page.page.get_by_role("button", name="end").click()
    page.page.get_by_text("Snapshots and recordings", exact=True).click()
    page.page.get_by_role("button", name="Save HTML snapshot").click()
    page.page.get_by_text(re.compile(r"^Saved \(")).wait_for(timeout=60_000)
    files = sorted((state / "snapshots").glob("snapshot-*.html"))
    assert files
    offline = browser.new_page(viewport={"width": 900, "height": 600})
    requests = []
    offline.on("request", lambda r: requests.append(r.url))
    offline.goto(files[-1].as_uri())
    offline.wait_for_selector("canvas", timeout=60_000)
    offline.wait_for_timeout(3000)
    offline.screenshot(path=str(tmp_path / "snapshot.png"))
    config = yaml.safe_load(offline.locator("#vgnav-config").text_content())
    offline.close()
    assert config["planner"]["k_nav"] == 0.5
    assert all(u.startswith(("file:", "data:", "blob:")) for u in requests), requests
    page.tab("Method")


def test_download_button_starts_the_download_itself(page, tmp_path):
    page.tab("Tools")
    page.page.get_by_text("Presets and files", exact=True).click()
    with page.page.expect_download(timeout=20_000) as started:     # no notification link to click
        page.page.get_by_role("button", name="Download config").click()
    download = started.value
    assert download.suggested_filename == "vgnav_config.yaml"
    download.save_as(tmp_path / download.suggested_filename)
    assert yaml.safe_load((tmp_path / download.suggested_filename).read_text())["planner"]["k_nav"] == 0.5
    page.page.get_by_text("Presets and files", exact=True).click()
    page.tab("Method")


def test_lidar_only_source_runs_g_nav_with_visual_layers_unavailable(page, sources):
    targets = [sources["lidar_only"]]
    if importlib.util.find_spec("core.io.files") is not None:
        targets.append(sources["kitti"])                             # a KITTI .bin scan
    for target in targets:
        before = page.status()
        page.tab("Frames")
        page.control("Open path").fill(str(target))
        page.page.get_by_role("button", name="Open source").click()
        status = _next_generation(page, before, mode="G")
        assert status["state"] == "ok" and "selected-kind" in status
        page.tab("Layers")
        assert page.page.get_by_text("no camera", exact=False).count() >= 3
    page.tab("Frames")
    page.control("Open path").fill(str(sources["sequence"]))
    before = page.status()
    page.page.get_by_role("button", name="Open source").click()
    _next_generation(page, before, mode="VG")
    page.tab("Method")


def test_latency_medians(page, tmp_path):
    """Input event to the websocket frame carrying the result, and each step before and after (ms, medians of 20;
    reported, not asserted: timings go in benchmarks, and this machine's are noisy)."""
    runs = bh.latency_runs(page, 20)
    print("\n" + bh.median_table(runs))
    out = Path(os.environ.get("VGNAV_LATENCY_JSON", tmp_path / "latency.json"))
    bh.dump(out, {"medians_ms": {name: {key: statistics.median(values) for key, values in samples.items()
                                        if key != "kind"} for name, samples in runs.items()},
                  "samples_ms": runs})
    for name, kind in zip(runs, SERVER_SIDE, strict=True):
        samples = runs[name]
        assert len(samples["received"]) == 20 and set(samples["kind"]) == {kind}, (name, samples["kind"])
        for sent, server_in, received in zip(samples["sent"], samples["server in"], samples["received"], strict=True):
            assert 0 <= sent <= server_in <= received, (name, sent, server_in, received)   # one clock


def test_kill_9_after_a_change_keeps_it(browser, sources, tmp_path):
    state = tmp_path / "state"
    args = [str(sources["sequence"]), "--port", "0", "--state-dir", str(state)]
    server = bh.Serve(args).start()
    try:
        tab = bh.Page(browser, server.url, viewport=(1000, 700))
        before = tab.status()
        for _ in range(3):
            tab.press("k_nav", "ArrowRight")
        _next_generation(tab, before, k_nav="0.5300")
        tab.close()
        server.kill9()
        assert not server.alive
        server = bh.Serve(args).start()
        tab = bh.Page(browser, server.url, viewport=(1000, 700))
        assert tab.status()["k-nav"] == "0.5300" and tab.slider_value("k_nav") == 0.53
        tab.close()
    finally:
        server.stop()
