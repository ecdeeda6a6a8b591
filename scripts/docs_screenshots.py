"""The screenshots docs/ keeps of issue 24's workbench features, taken in headless Chromium (software WebGL).

    .venv/bin/python scripts/docs_screenshots.py [--only lnp|sim]

- docs/lnp-clicked-method-tab.png: the shipped sample's frame 0 on the Method tab, the selected VG-LNP clicked in
  the scene (the camera is put above it so that it lies at the canvas's centre): its numbers above the tabs.
- docs/live-sim-follow.png: `vgnav serve --sim` (scenario mud_behind) after some seconds of driving, on the
  Simulation tab: the camera has followed the robot, the terrain legend is in the panel.
docs/workbench.png (the sample's first frame, mud in view) is scripts/workbench_screenshot.py's.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import browser_harness as bh  # noqa: E402  (the tests' harness: server subprocess and page helpers)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _close_notice(page: bh.Page) -> None:
    notice = page.page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if notice.count():
        notice.locator("button").first.click()


def _pixel(camera, point: np.ndarray, width: float, height: float) -> tuple[float, float]:
    """Where world `point` (m) shows on a canvas of width x height px seen by a viser client `camera` (its pose
    wxyz/position: OpenCV axes, z forward, y down; fov: vertical, rad)."""
    import viser.transforms as vtf

    rotation = vtf.SO3(np.asarray(camera.wxyz)).as_matrix()
    x, y, z = rotation.T @ (np.asarray(point) - np.asarray(camera.position))
    focal = height / 2 / np.tan(camera.fov / 2)
    return width / 2 + focal * x / z, height / 2 + focal * y / z


def lnp_clicked(browser, output: Path) -> None:
    """An in-process workbench on the sample; the selected VG-LNP clicked from above, on the Method tab."""
    from app.session import Session
    from app.workbench import start_workbench
    from core.io import open_source

    with tempfile.TemporaryDirectory() as state:
        session = Session(open_source("sample", progress=False), source_name="sample", state_dir=Path(state))
        handle = start_workbench(session, port=_free_port())
        try:
            session.wait(timeout=120)
            page = bh.Page(browser, f"http://127.0.0.1:{handle.port}", viewport=(1600, 1000))
            page.tab("Method")
            page.settled()
            _close_notice(page)
            result = session.result
            target = result.vg_lnps.xyz_world[result.selected.index]
            (client,) = handle.server.get_clients().values()
            robot = result.frame.pose[:3, 3]
            client.camera.position = tuple(robot + result.frame.pose[:3, :3] @ np.array([-6.0, 3.0, 6.0]))
            client.camera.look_at = tuple(target)
            page.page.wait_for_timeout(3000)                 # the client reports its camera back
            box = page.page.locator("canvas").first.bounding_box()
            u, v = _pixel(client.camera, target, box["width"], box["height"])
            page.page.mouse.click(box["x"] + u, box["y"] + v)
            page.page.get_by_text("Clicked LNP", exact=True).wait_for(timeout=30_000)
            page.page.wait_for_timeout(1500)
            page.page.screenshot(path=str(output))
            page.close()
        finally:
            handle.stop()
            session.close()


def live_sim(browser, output: Path, seconds: float = 14.0) -> None:
    """`vgnav serve --sim` on the Simulation tab after `seconds` s of driving."""
    with tempfile.TemporaryDirectory() as state:
        server = bh.Serve(["--sim", "--port", str(_free_port()), "--state-dir", state]).start()
        try:
            page = bh.Page(browser, server.url, viewport=(1600, 1000))
            page.tab("Simulation")
            page.settled()
            _close_notice(page)
            page.page.get_by_role("button", name="start").click()
            time.sleep(seconds)
            page.page.get_by_role("button", name="pause").click()
            page.page.wait_for_timeout(2500)
            page.page.screenshot(path=str(output))
            page.close()
        finally:
            server.stop()


def main() -> int:
    """Take the screenshots; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("lnp", "sim"), help="take one of them")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = bh.launch(playwright)
        if args.only in (None, "lnp"):
            lnp_clicked(browser, ROOT / "docs" / "lnp-clicked-method-tab.png")
        if args.only in (None, "sim"):
            live_sim(browser, ROOT / "docs" / "live-sim-follow.png")
        browser.close()
    print("wrote docs/lnp-clicked-method-tab.png, docs/live-sim-follow.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
