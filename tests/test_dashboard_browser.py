"""The dashboard in headless Chromium against a real server with the viser scene: no console errors, no request
leaves 127.0.0.1, k_nav edited in the form reaches the API and the scene, a scene slider reaches the form."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import httpx
import pytest
from api_support import running, sample_session
from waiting import until

pytestmark = pytest.mark.browser

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]


@pytest.fixture(scope="module")
def chromium():
    """Debian's Chromium through Playwright."""
    playwright = pytest.importorskip("playwright.sync_api")
    executable = shutil.which("chromium")
    if executable is None:
        pytest.skip("chromium is not installed")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def test_dashboard_edits_k_nav_and_follows_the_scene(chromium, tmp_path: Path) -> None:
    session = sample_session(tmp_path / "state")
    requests, sockets, problems = [], [], []
    try:
        with running(session, scene=True, data_dir=tmp_path / "data", state_dir=tmp_path / "state") as handle:
            origin = f"127.0.0.1:{handle.port}"
            page = chromium.new_page(viewport={"width": 1500, "height": 950})
            page.on("request", lambda r: requests.append(r.url))
            page.on("websocket", lambda ws: sockets.append(ws.url))
            page.on("console", lambda m: problems.append(f"console {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(f"page error {e}"))
            page.goto(handle.url)
            page.wait_for_selector("body[data-ready=true]", timeout=60_000)
            page.locator("#selection dd[data-key=selected]").wait_for(timeout=60_000)

            # the form -> the API and the scene
            k_nav = page.locator("[data-path='planner.k_nav'] input")
            k_nav.fill("0.8")
            k_nav.press("Enter")
            api = f"http://{origin}/api"
            until(lambda: httpx.get(f"{api}/config").json()["planner"]["k_nav"] == 0.8)
            session.wait(timeout=60)
            assert session.result.config.planner.k_nav == 0.8             # what the scene draws
            control = handle.scene.workbench.panels.params.controls["planner.k_nav"]
            until(lambda: abs(control.handle.value - 0.8) < 1e-9)        # the scene's own slider
            scene = page.frame_locator("#scene-frame")
            label = scene.locator("label", has_text="k_nav").first
            thumb = scene.locator(f"[id='{label.get_attribute('for')}'] [role=slider]")
            until(lambda: thumb.get_attribute("aria-valuenow") == "0.8")  # as the browser shows it

            # a value out of range: the form says why, nothing is sent
            k_nav.fill("1.5")
            k_nav.press("Enter")
            message = page.locator("[data-path='planner.k_nav'] .msg")
            assert "allowed [0.5, 0.99]" in message.inner_text()
            assert httpx.get(f"{api}/config").json()["planner"]["k_nav"] == 0.8

            # the scene's slider -> the API and the form
            k_nav.fill("0.8")
            k_nav.press("Enter")
            page.locator("h2").first.click()                              # leave the field
            thumb.focus()
            thumb.press("ArrowRight")
            until(lambda: httpx.get(f"{api}/config").json()["planner"]["k_nav"] == pytest.approx(0.81))
            until(lambda: k_nav.input_value() == "0.81")

            shot = Path(os.environ.get("VGNAV_SCREENSHOT", tmp_path / "dashboard.png"))
            page.wait_for_timeout(1500)
            page.screenshot(path=str(shot))
            page.close()
    finally:
        session.close()
    assert problems == []
    outside = [u for u in requests + sockets if not u.startswith(("blob:", "data:"))
               and u.split("//", 1)[-1].split("/", 1)[0] != origin]
    assert outside == [] and any("/scene" in u for u in sockets)
    assert len(requests) > 5


def test_exposed_dashboard_and_scene_work_with_the_token_only(chromium, tmp_path: Path) -> None:
    session = sample_session(tmp_path / "state")
    try:
        with running(session, host="0.0.0.0", scene=True, data_dir=tmp_path / "data") as handle:
            local = handle.url.replace(handle.url.split("//", 1)[1].split("/", 1)[0], f"127.0.0.1:{handle.port}")
            stranger = chromium.new_page()
            assert stranger.goto(local.split("?")[0]).status == 401          # no token: nothing is served
            stranger.close()
            page = chromium.new_page(viewport={"width": 1200, "height": 800})
            page.goto(local)                                                  # ?token= -> cookie -> redirect
            assert "token=" not in page.url
            page.wait_for_selector("body[data-ready=true]", timeout=60_000)
            scene = page.frame_locator("#scene-frame")
            scene.locator("label", has_text="k_nav").first.wait_for(timeout=60_000)   # websocket through the proxy
            page.close()
    finally:
        session.close()
