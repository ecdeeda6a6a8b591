"""The live robot in headless Chromium against a real `vgnav serve` and the fake robot (a Foxglove SDK server in
the test process streaming samples/sample_ros2 at 10 Hz): connect from the Frames tab, see the live frames
update, record 5 s, reopen the recording as the source, change k_nav, send it to the robot and see it confirmed;
the screenshot of the tab goes to docs/live-robot.png."""

from __future__ import annotations

import re
import time
from pathlib import Path

import browser_harness as bh
import httpx
import pytest
from live_support import robot
from waiting import until

pytestmark = pytest.mark.browser

PORT = 18510
SHOT = Path(__file__).resolve().parents[1] / "docs" / "live-robot.png"


def _text(page: bh.Page) -> str:
    return page.page.evaluate("() => document.body.innerText")


def _shown(page: bh.Page) -> int:
    match = re.search(r"shown (\d+)", _text(page))
    return int(match.group(1)) if match else -1


def test_connect_follow_record_reopen_and_push_from_the_frames_tab(tmp_path) -> None:
    fake = robot()
    server = bh.Serve(["--port", str(PORT), "--strict-port", "--state-dir", str(tmp_path / "state")]).start()
    try:
        with bh.chromium() as browser:
            page = bh.Page(browser, server.url, viewport=(1500, 1300))
            try:
                page.tab("Frames")
                page.page.get_by_text("Live robot (Foxglove WebSocket)").click()
                url = page.control("Robot URL")
                url.fill(fake.url)
                url.press("Enter")
                page.page.get_by_role("button", name="Connect", exact=True).click()
                page.page.get_by_text(f"connected to {fake.url}").wait_for(timeout=60_000)
                first = until(lambda: (n := _shown(page)) > 0 and n, 60)
                until(lambda: _shown(page) >= first + 3, 60)                 # the live frames update
                clicked = time.monotonic()
                page.page.get_by_role("button", name="Record", exact=True).click()
                page.page.get_by_text(re.compile(r"recording live-\d+-\d+\.mcap:")).wait_for(timeout=20_000)
                time.sleep(5.0)
                page.page.get_by_role("button", name="Stop", exact=True).click()
                page.page.get_by_text(re.compile(r"last recording: live-")).wait_for(timeout=20_000)
                took = time.monotonic() - clicked
                name = re.search(r"last recording: (live-\d+-\d+\.mcap)", _text(page)).group(1)
                page.page.get_by_role("button", name="Open recording", exact=True).click()
                page.page.get_by_text(re.compile(rf"{re.escape(name)}: frame 0 of \d+")).wait_for(timeout=60_000)
                frames = int(re.search(rf"{re.escape(name)}: frame 0 of (\d+)", _text(page)).group(1))
                described = httpx.get(f"http://127.0.0.1:{PORT}/api/frames", timeout=30).json()["describe"]
                print(f"recording: {frames} frames over {described['duration_s']:.2f} s of log time; Record to "
                      f"'last recording' shown: {took:.2f} s")
                assert 4.0 <= described["duration_s"] <= took + 0.5           # about the 5 s between the clicks
                assert frames >= 20                                          # 10 Hz sent; a frame needs all topics
                base = f"http://127.0.0.1:{PORT}"                             # the REST API (viser is on PORT + 1)
                changed = httpx.patch(f"{base}/api/config", json={"planner": {"k_nav": 0.77}}, timeout=30)
                assert changed.status_code == 200
                page.page.get_by_role("button", name="Send to robot...").click()
                page.page.get_by_text("Not sent yet.").wait_for(timeout=30_000)
                assert fake.parameters["/vg_nav.k_nav"] == 0.5               # nothing sent before the confirm
                page.page.get_by_role("button", name="Confirm: send 1 change(s) to the robot").click()
                page.page.get_by_text("Sent.").wait_for(timeout=30_000)
                page.page.get_by_text("accepted", exact=True).wait_for(timeout=10_000)
                assert fake.parameters["/vg_nav.k_nav"] == 0.77
                assert "reads its parameters once" in _text(page)
                page.page.get_by_text("Sent.").scroll_into_view_if_needed()
                page.page.wait_for_timeout(500)
                SHOT.parent.mkdir(exist_ok=True)
                width = page.page.viewport_size["width"]
                page.page.screenshot(path=str(SHOT), clip={"x": width - 420, "y": 0, "width": 420, "height": 1100})
                live = httpx.get(f"{base}/api/live", timeout=30).json()
                assert live["connected"] and live["paused"]          # opening the recording paused the live feed
                assert live["plan"]["counts"]["accepted"] == 1
            finally:
                page.close()
    finally:
        server.stop()
        fake.stop()
