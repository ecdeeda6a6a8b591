"""The evidence layers: the N-SGP sheet fades the cells without camera data, each in-FoV strip's bars stand at its
counts against the threshold, a click shows the counts and moves the line, and the line shows the camera's labels
and (with a world) the world's mud along it."""

from __future__ import annotations

import types

import numpy as np
import pytest
import viser
from sim_worlds import flat_world, quick_config

from app.scene import WorkbenchScene
from app.scene.line_layers import MUD_LINE_RGB, NO_DATA_RGB
from app.scene.strip_layers import CHART_GAP_ROWS, CHART_SCALE, PASS_RGB, strip_counts
from app.scene.visual_layers import _nav_scale, faded, support_border
from core.config import Config
from core.pipeline import Pipeline


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def drawn(server, frame):
    scene = WorkbenchScene(server)
    result = Pipeline(Config()).run(frame)
    scene.draw(result)
    return scene, result


def _click(scene: WorkbenchScene, lnps, index: int) -> None:
    """A click whose ray comes straight down onto LNP `index` (world frame)."""
    above = lnps.xyz_world[index] + np.array([0.0, 0.0, 20.0])
    scene._clicked("vg_lnps", types.SimpleNamespace(ray_origin=above, ray_direction=np.array([0.0, 0.0, -1.0]),
                                                    client=None))


def _linear(rgb) -> np.ndarray:
    return np.round(255.0 * (np.asarray(rgb) / 255.0) ** 2.2).astype(np.uint8)


def test_unsupported_n_sgp_cells_are_faded(drawn):
    scene, result = drawn
    colors = scene.layers["n_sgp"].points.handle.colors
    plain = _nav_scale().colors(result.n_grid.mean.ravel())
    unsupported = ~result.n_support.supported(result.config.visual.support_radius_rad).ravel()
    assert 0 < unsupported.sum() < unsupported.size                           # the sky above the ground: no data
    assert np.array_equal(colors[~unsupported], plain[~unsupported])
    assert np.array_equal(colors[unsupported], faded(plain, unsupported)[unsupported])
    assert (colors[unsupported].astype(int).sum(axis=1) > plain[unsupported].astype(int).sum(axis=1)).all()
    assert "faded:" in scene.layers["n_sgp"].legend(result)
    border = scene.layers["n_sgp"].border.handle
    want = support_border(~unsupported.reshape(result.n_grid.shape), result.n_grid.azimuth, result.n_grid.elevation)
    assert border is not None and border.visible and border.points.shape == (len(want), 2, 3)


def test_the_support_border_runs_between_supported_and_unsupported_cells():
    azimuth, elevation = np.array([0.0, 0.1, 0.2]), np.array([-0.2, 0.0, 0.2])     # 3 x 3 cells, 0.1 x 0.2 rad
    supported = np.ones((3, 3), bool)
    supported[1, 1] = False                                    # one cell without data in the middle: its 4 edges
    got = {tuple(np.round(edge.ravel(), 6)) for edge in support_border(supported, azimuth, elevation)}
    assert got == {(0.05, -0.1, 0.05, 0.1), (0.15, -0.1, 0.15, 0.1),           # left and right (a fixed)
                   (0.05, -0.1, 0.15, -0.1), (0.05, 0.1, 0.15, 0.1)}           # below and above (b fixed)
    supported[2, :] = False                                    # the top row too: the middle cell's top edge goes
    got = {tuple(np.round(edge.ravel(), 6)) for edge in support_border(supported, azimuth, elevation)}
    assert (0.05, 0.1, 0.15, 0.1) not in got and len(got) == 2 + 1 + 2   # its sides and bottom, the row's 2 others
    assert not support_border(np.ones((3, 3), bool), azimuth, elevation).size


def test_strip_bars_stand_at_the_counts(drawn):
    scene, result = drawn
    layer = scene.layers["lnp_strips"]
    lnps, grid = result.vg_lnps, result.n_grid
    in_fov = np.flatnonzero(lnps.in_fov)
    segments = layer.bars.handle.points                                        # (n, 2, 3) LiDAR frame, on the sphere
    radius = np.linalg.norm(segments.reshape(-1, 3), axis=1)
    assert np.allclose(radius, 0.98 * result.config.display.nav_surface_radius_m, atol=1e-3)   # 2 % before it
    elevation = np.arcsin(segments[..., 2] / np.linalg.norm(segments, axis=2))
    db = grid.elevation[1] - grid.elevation[0]
    base = grid.elevation[-1] + db / 2 + CHART_GAP_ROWS * db
    tops = {round(float(h), 3) for h in (np.max(elevation, axis=1) - base) / (CHART_SCALE * db)}
    for i in in_fov:                                     # each bar's top: its count of rows, in the chart's scale
        counts = strip_counts(result, int(i))
        for rows in (counts.navigable_rows, counts.supported_rows, counts.supported_nav_rows):
            assert round(rows, 3) in tops or rows == 0
    assert round(result.config.visual.nav_rows_threshold, 3) in tops             # the threshold line
    colors = layer.bars.handle.colors.reshape(-1, 3)
    passed = int(lnps.navigable[in_fov].sum())
    assert passed == 0 or (colors == _linear(PASS_RGB)).all(axis=1).any()


def test_a_click_labels_the_strip_and_moves_the_line(drawn, server):
    scene, result = drawn
    lnps = result.vg_lnps
    index = int(np.flatnonzero(lnps.in_fov)[0])
    shown = []
    scene._on_pick = lambda text, client: shown.append(text)
    _click(scene, lnps, index)
    counts = strip_counts(result, index)
    assert scene.view.picked == ("vg_lnps", index)
    label = scene.layers["lnp_strips"].labels["clicked"]
    assert label.visible and label.text == f"clicked VG-LNP {index}: {counts.text()}"
    assert f"nav {lnps.nav_score[index]:.1f}" in label.text and f"data {lnps.supported_rows[index]:.1f}" in label.text
    text = shown[-1]
    for row in ("navigable rows (score)", "rows with camera data", "navigable rows with data", "strip columns",
                "camera along the line"):
        assert row in text
    assert f"{lnps.supported_rows[index]:.2f}" in text and f"of {result.n_grid.shape[0]} " in text
    line = scene.layers["line_labels"]
    assert line.labels["camera"].text.startswith(f"clicked VG-LNP {index} - camera: ")
    assert np.allclose(line.evidence.camera.line.xy()[-1], lnps.xyz_world[index, :2], atol=0.06)   # one step
    scene.draw(Pipeline(Config()).run(make_moved()))                          # a new frame forgets the click
    assert scene.view.picked is None and not label.visible


def make_moved():
    from core.synthetic import make_frame

    return make_frame(x=0.5)


def test_the_line_shows_the_cameras_mud_and_the_worlds(server):
    from core.sim.simulator import Simulator

    world = flat_world(mud=[(-1.0, 0.0, 2.0, 4.0)])              # x -2 .. 0 across the way from (-6, 0) east
    config = quick_config()
    frame = Simulator(world, config, scenario="ahead").reset(0)
    result = Pipeline(config).run(frame)
    scene = WorkbenchScene(server)
    scene.draw(result)
    line = scene.layers["line_labels"]
    assert line.truth.handle is None and line.evidence.truth is None              # recorded data: the camera alone
    scene.set_world(world, high_slope_deg=config.sim.high_slope_deg)
    scene.redraw()
    truth = line.evidence.truth
    assert truth is not None and line.labels["world"].text.startswith("world: ")
    s = truth.line.s
    xy = truth.line.xy()
    expect = (xy[:, 0] >= -2.0) & (xy[:, 0] <= 0.0)                                # by hand: the box on the line
    assert np.array_equal(truth.mud, expect) and expect.any()
    colors = line.truth.handle.colors[:, 0]                                        # one colour per segment start
    assert (colors[expect[:-1]] == _linear(MUD_LINE_RGB)).all()
    camera = line.evidence.camera
    seen = camera.navigable >= 0
    inside = (xy[:, 0] >= -1.8) & (xy[:, 0] <= -0.2)      # a pixel of the (halved) label image off the box's edges
    assert (camera.navigable[seen & inside] == 0).all() and (camera.navigable[seen & ~expect] == 1).any()
    assert (line.camera.handle.colors[:, 0][~seen[:-1]] == _linear(NO_DATA_RGB)).all()
    assert s[-1] == pytest.approx(truth.line.reach_m, abs=0.1)
