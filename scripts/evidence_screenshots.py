"""Screenshots of why an LNP is judged as it is (issue 22), for docs/:

- docs/nsgp_support.png: the shipped sample, surfaces unrolled; the N-SGP sheet with the cells the camera has no
  data for faded, each in-FoV strip's chart (navigable rows, rows with camera data, the navigable ones among
  those, the threshold line), one LNP clicked: its strip's label and the inspector's counts.
- docs/line_labels_sim.png: `vgnav serve --sim paper_flat` with k_nav 0.7 (the paper's simulation setting), the
  selected LNP clicked: its line coloured by the camera's labels and, beside it, the world's mud.

    .venv/bin/python scripts/evidence_screenshots.py [--out docs]

The workbench runs in this process (so the script can place the browser's camera and click an LNP as a user
would), on a fresh state, in headless Chromium with software WebGL.
"""

from __future__ import annotations

import argparse
import sys
import types
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT)]

import browser_harness as bh  # noqa: E402  (the tests' harness: headless Chromium and page helpers)

VIEWPORT = (1300, 820)


def _serve(source, config):
    from app.session import Session
    from app.workbench import start_workbench

    session = Session(source, source_name="shot", config=config, state_dir=None)
    session.wait(timeout=300)
    return session, start_workbench(session, port=0)


def _shoot(browser, handle, path: Path, *, hide: tuple[str, ...], projection: str | None, click: int | None,
           eye: tuple[float, float, float], target: tuple[float, float, float], scroll_to: str) -> None:
    """Open the page, set the layers, click LNP `click` of the VG set, aim the camera (LiDAR frame m), save."""
    from app.panels.layers import PROJECTIONS

    workbench = handle.workbench
    page = bh.Page(browser, handle.url, viewport=VIEWPORT)
    page.tab("Layers")
    page.settled()
    notice = page.page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if notice.count():
        notice.locator("button").first.click()
    for key in hide:
        workbench.panels.layers.set_visible(key, False)
    if projection is not None:
        workbench.panels.layers.projection.value = PROJECTIONS[projection]
        workbench.scene.view.projection = projection
        workbench.redraw()
    result = workbench.session.result
    if click is not None:
        above = result.vg_lnps.xyz_world[click] + np.array([0.0, 0.0, 20.0])
        workbench.scene._clicked("vg_lnps", types.SimpleNamespace(ray_origin=above, client=None,
                                                                  ray_direction=np.array([0.0, 0.0, -1.0])))
    T = result.frame.T_world_lidar
    for client in handle.server.get_clients().values():
        client.camera.position = tuple(T[:3, :3] @ np.array(eye) + T[:3, 3])
        client.camera.look_at = tuple(T[:3, :3] @ np.array(target) + T[:3, 3])
        client.camera.up_direction = (0.0, 0.0, 1.0)
    page.page.wait_for_timeout(3500)
    page.page.get_by_text(scroll_to).first.scroll_into_view_if_needed()
    page.page.wait_for_timeout(500)
    page.page.screenshot(path=str(path))
    page.close()
    _shrink(path)
    print(f"wrote {path}: {workbench.panels.layers.inspector.content.splitlines()[0]}")
    for line in workbench.panels.layers.inspector.content.splitlines()[-6:]:
        print("   ", line)


def _shrink(path: Path) -> None:
    """Quantize to 256 colours (a few hundred kB instead of a few MB)."""
    from PIL import Image

    Image.open(path).convert("RGB").quantize(colors=256, dither=Image.Dither.NONE).save(path, optimize=True)


def main() -> int:
    """Take both screenshots; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs", help="folder for the PNGs (default docs/)")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    from app.livesim import LiveSource, attach_live_sim
    from core.config import Config, with_changes
    from core.io import open_source
    from core.sim import Simulator, load_world

    with sync_playwright() as playwright:
        browser = bh.launch(playwright)
        session, handle = _serve(open_source("sample", progress=False), Config())
        try:
            lnps = session.result.vg_lnps
            in_fov = np.flatnonzero(lnps.in_fov)
            _shoot(browser, handle, args.out / "nsgp_support.png",
                   hide=("raw", "variance", "camera_nav", "camera_view"), projection="unrolled",
                   click=int(in_fov[len(in_fov) // 2]), eye=(5.0, 0.0, 9.7), target=(11.0, 0.0, 9.7),
                   scroll_to="navigable rows (score)")
        finally:
            handle.stop()
            session.close()
        config = with_changes(Config(), {"planner.k_nav": 0.7})
        source = LiveSource(Simulator(load_world(), config, scenario="paper_flat"))
        session, handle = _serve(source, config)
        try:
            attach_live_sim(handle.workbench, "paper_flat")
            selected = session.result.selected
            _shoot(browser, handle, args.out / "line_labels_sim.png",
                   hide=("raw", "variance", "n_sgp", "lnp_strips", "camera_view"), projection=None,
                   click=selected.index if selected.kind == "lnp" else None, eye=(-3.0, -1.0, 4.5),
                   target=(3.5, 0.5, 0.0), scroll_to="world along the line")
        finally:
            handle.stop()
            session.close()
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
