"""The evidence layers in headless Chromium against real `vgnav serve` processes: the N-SGP sheet's faded cells,
the strips' chart and the selected line reach the page; a real click on an in-FoV VG-LNP in the canvas shows its
strip counts in the inspector and on its strip's label; under `--sim` the line carries the world's mud."""

from __future__ import annotations

import math
import re

import browser_harness as bh
import numpy as np
import pytest
import yaml
from sim_worlds import flat_world, quick_config

from core.config import Config, save_config, with_changes
from core.io import load_frame
from core.pipeline import Pipeline

pytestmark = pytest.mark.browser

FOV_Y_RAD = 1.3089969389957472        # viser's initial camera field of view (vertical)


@pytest.fixture(scope="module")
def browser():
    with bh.chromium() as browser:
        yield browser


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    return bh.write_sources(tmp_path_factory.mktemp("sources"))


def _messages(page: bh.Page) -> list[dict]:
    return page.messages_since(0)


def _label_texts(messages: list[dict], name: str) -> list[str]:
    return [t for t in bh.prop_values(messages, name, "text") if t]


def _screen(point: np.ndarray, eye: np.ndarray, target: np.ndarray, box: dict) -> tuple[float, float]:
    """Page pixel of a world point under a look-at camera (up +z, vertical FoV FOV_Y_RAD) filling `box`."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = point - eye
    depth, scale = d @ forward, math.tan(FOV_Y_RAD / 2)
    x = (d @ right) / (depth * scale * box["width"] / box["height"])
    y = (d @ up) / (depth * scale)
    return box["x"] + (x + 1) / 2 * box["width"], box["y"] + (1 - y) / 2 * box["height"]


def test_layers_reach_the_page_and_a_click_shows_the_strip_counts(browser, sources, tmp_path):
    server = bh.Serve([str(sources["sequence"]), "--port", "0", "--state-dir", str(tmp_path / "state")]).start()
    try:
        page = bh.Page(browser, server.url, viewport=(1400, 900))
        page.settled()
        messages = _messages(page)
        for node in ("/camera/strips/outlines", "/camera/strips/bars", "/lnp/line/camera"):
            assert bh.scene_updates(messages, node), f"{node} never reached the page"
        frame = load_frame(sources["sequence"] / "frame_000000.npz")
        result = Pipeline(Config()).run(frame)           # what the server computed for frame 0 (defaults)
        lnps = result.vg_lnps
        sheet = bh.prop_values(messages, "/camera/n_sgp/points", "colors")[-1].reshape(-1, 3)
        unsupported = ~result.n_support.supported(result.config.visual.support_radius_rad).ravel()
        assert unsupported.any() and sheet.shape[0] == unsupported.size
        assert sheet[unsupported].astype(int).min() > 60                    # faded toward a light grey
        page.tab("Layers")
        assert "without camera data" in page.page.locator("body").inner_text()
        # a real click on the canvas: aim at each in-FoV VG-LNP under the initial camera until the inspector shows one
        pose = frame.pose
        eye = pose[:3, :3] @ np.array([-11.0, -5.0, 12.0]) + pose[:3, 3]
        target = pose[:3, :3] @ np.array([3.0, 0.0, 0.0]) + pose[:3, 3]
        box = page.page.locator("canvas").first.bounding_box()
        clicked = None
        for i in np.flatnonzero(lnps.in_fov):
            x, y = _screen(lnps.xyz_world[i], eye, target, box)
            page.page.mouse.click(x, y)
            try:
                page.page.get_by_text("navigable rows (score)").first.wait_for(timeout=3000)
            except Exception:   # hidden behind another LNP or the frustum: try the next
                continue
            clicked = int(i)
            break
        assert clicked is not None, "no click on an in-FoV VG-LNP reached the inspector"
        text = page.page.locator("body").inner_text()
        index = int(re.search(r"VG-LNP (\d+)(?: - selected)? \(VG-Nav\)", text).group(1))   # the inspector's head
        assert lnps.in_fov[index]
        assert f"{lnps.nav_score[index]:.2f} of {result.n_grid.shape[0]}" in text
        assert f"{lnps.supported_rows[index]:.2f} (within" in text and "camera along the line" in text
        page.page.wait_for_timeout(300)
        labels = _label_texts(page.messages_since(0), "/camera/strips/clicked_label")
        assert labels and labels[-1].startswith(f"clicked VG-LNP {index}: nav {lnps.nav_score[index]:.1f}")
        page.close()
    finally:
        server.stop()


def test_the_line_shows_the_worlds_mud_under_sim(browser, tmp_path):
    world = flat_world(mud=[(-1.0, 0.0, 2.0, 4.0)])              # x -2 .. 0, across the way from (-6, 0) east
    world_file = tmp_path / "muddy.yaml"
    world_file.write_text(yaml.safe_dump(world.spec.model_dump(mode="json")))
    config_file = tmp_path / "vg.yaml"
    save_config(with_changes(quick_config(), {"planner.mode": "VG"}), config_file)
    server = bh.Serve(["--sim", "ahead", "--world", str(world_file), "--config", str(config_file), "--port", "0",
                       "--state-dir", str(tmp_path / "state")]).start()
    try:
        page = bh.Page(browser, server.url, viewport=(1400, 900))
        page.settled()
        page.page.wait_for_timeout(500)
        messages = _messages(page)
        assert bh.scene_updates(messages, "/lnp/line/world")
        world_text = _label_texts(messages, "/lnp/line/world_label")
        assert world_text and world_text[-1].startswith("world: ") and "mud" in world_text[-1]
        camera_text = _label_texts(messages, "/lnp/line/camera_label")[-1]
        assert "camera: " in camera_text and "mud" in camera_text            # the camera sees the box too
        page.tab("Layers")
        assert "world: mud" in page.page.locator("body").inner_text()       # the legend's swatch under --sim
        page.close()
    finally:
        server.stop()
