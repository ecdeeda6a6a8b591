"""The 3D scene: incremental updates (only changed layers, colours only for cost changes), float32 clouds,
group poses, picking, iso-level, availability without a camera, and the compare view."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.scene import WorkbenchScene, ground_lines
from app.scene.colors import Scale, legend_html
from app.scene.compare import CompareView
from app.scene.picking import describe_lnp, nearest_on_ray
from app.scene.surfaces import grid_faces, threshold_crossings, unrolled
from app.viser_shim import watch_outgoing
from core.config import Config, with_changes
from core.grids import GridPrediction
from core.pipeline import Pipeline
from core.synthetic import Scene, make_frame


class Wire:
    """Records every message the server queues (what a browser would receive)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.messages: list = []
        watch_outgoing(server, lambda message: self.messages.append(message))

    def take(self) -> list:
        out, self.messages = self.messages, []
        return out


def _named(messages, prefix: str) -> list:
    return [m for m in messages if getattr(m, "name", "").startswith(prefix)]


def _updated_props(messages, prefix: str) -> set[str]:
    props = set()
    for m in _named(messages, prefix):
        props |= set(getattr(m, "updates", {}) or {})
        if hasattr(m, "props"):
            props.add(f"new:{type(m).__name__}")
    return props


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def drawn(server, frame):
    pipeline = Pipeline(Config())
    scene = WorkbenchScene(server)
    wire = Wire(server)
    first = pipeline.run(frame)
    sent = scene.draw(first)
    return scene, pipeline, wire, first, sent


def test_first_draw_sends_every_layer_in_float32(drawn):
    scene, _, wire, first, sent = drawn
    assert {"raw", "variance", "vg_lnps", "n_sgp", "selection", "robot", "goal"} <= set(sent)
    clouds = [m for m in wire.take() if type(m).__name__ == "PointCloudMessage"]
    assert clouds and all(m.props.precision == "float32" and m.props.points.dtype == np.float32 for m in clouds)
    group = scene.groups["/lidar"]
    np.testing.assert_allclose(group.position, first.frame.T_world_lidar[:3, 3])


def test_cost_change_resends_lnp_colours_only(drawn, frame):
    scene, pipeline, wire, *_ = drawn
    wire.take()
    result = pipeline.run(frame, with_changes(pipeline.config, {"planner.k_nav": 0.8}))
    sent = scene.draw(result)
    assert set(sent) <= {"g_lnps", "vg_lnps", "selection"} and "vg_lnps" in sent
    messages = wire.take()
    assert not _named(messages, "/lidar") and not _named(messages, "/geometry") and not _named(messages, "/camera")
    assert _updated_props(messages, "/lnp/vg") == {"batched_colors"}      # positions are not re-sent


def test_class_toggle_recolours_the_cloud_and_refits_n_sgp(drawn, frame):
    scene, pipeline, wire, *_ = drawn
    wire.take()
    before = scene.layers["vg_lnps"].batches["non-navigable"].positions.shape[0]
    toggled = with_changes(pipeline.config, {"visual.segmenter.navigable_classes": ["grass", "mud"]})
    result = pipeline.run(frame, toggled)
    sent = set(scene.draw(result))
    assert {"camera_nav", "n_sgp", "vg_lnps"} <= sent and not sent & {"raw", "variance", "occupancy", "mean"}
    messages = wire.take()
    assert _updated_props(messages, "/camera/nav") == {"colors"}             # same points, new colours
    assert before > 0 and scene.layers["vg_lnps"].batches["non-navigable"].positions.shape[0] == 0


def test_refit_redraws_the_variance_but_not_the_cloud(drawn, frame):
    scene, pipeline, wire, *_ = drawn
    wire.take()
    result = pipeline.run(frame, with_changes(pipeline.config, {"geometry.num_inducing": 200}))
    sent = set(scene.draw(result))
    assert "variance" in sent and "raw" not in sent and "camera_nav" not in sent
    assert "mean" not in sent                                  # hidden layers are not sent ...
    assert _named(wire.take(), "/geometry/variance")
    scene.set_visible("mean", True)                            # ... until they are shown
    assert _named(wire.take(), "/geometry/mean")
    scene.set_visible("mean", False)


def test_new_frame_moves_the_groups_and_redraws_the_cloud(drawn):
    scene, pipeline, *_ = drawn
    moved = make_frame(Scene(mud_ahead=False), x=2.0, yaw=0.3)
    result = pipeline.run(moved)
    assert "raw" in scene.draw(result)
    np.testing.assert_allclose(scene.groups["/geometry"].position, moved.T_world_lidar[:3, 3])


def test_lidar_only_frame_marks_visual_layers_unavailable(server):
    result = Pipeline(Config()).run(make_frame(camera=False))
    scene = WorkbenchScene(server)
    scene.draw(result)
    for key in ("camera_rgb", "camera_nav", "n_sgp", "vg_lnps", "camera_view"):
        assert "no camera" in scene.layers[key].unavailable(result)
    assert scene.layers["variance"].unavailable(result) is None
    assert "camera_nav" not in scene.legends(result) and "variance" in scene.legends(result)


def test_nearest_on_ray_picks_the_point_the_ray_passes():
    points = np.array([[5.0, 0.0, 0.0], [5.0, 2.0, 0.0], [-5.0, 0.0, 0.0]])
    origin = np.array([0.0, 0.0, 10.0])
    assert nearest_on_ray(points, origin, points[1] - origin) == 1
    assert nearest_on_ray(points, origin, np.array([0.0, 0.0, 1.0])) is None          # pointing away
    assert nearest_on_ray(points[:0], origin, np.array([1.0, 0.0, 0.0])) is None


def test_lnp_details_name_every_cost_term(drawn):
    _, _, _, first, _ = drawn
    lnps = first.vg_lnps
    index = int(np.argmin(lnps.cost))           # the LNP of least C_vg (the node's goal mode may have won the plan)
    text = describe_lnp(lnps, index, selected=True, mode="VG")
    for word in ("a (azimuth)", "rho", "d_tg term", "C_g", "cost (C_vg)", "status", "selected"):
        assert word in text
    assert f"{lnps.c_g[index]:.3f}" in text


def test_threshold_crossings_interpolate_hand_case():
    var = np.array([[0.0, 0.0], [1.0, 0.2], [1.0, 1.0]])     # rows = elevations -0.1, 0, 0.1
    grid = GridPrediction(np.array([0.0, 0.5]), np.array([-0.1, 0.0, 0.1]), np.zeros_like(var), var)
    a, b = threshold_crossings(grid, 0.5)
    order = np.argsort(a)
    np.testing.assert_allclose(a[order], [0.0, 0.5])
    np.testing.assert_allclose(b[order], [-0.05, 0.0375])    # col 0: 0 -> 1 over 0.1; col 1: 0.2 -> 1


def test_grid_faces_wrap_and_unrolled_sheets():
    assert grid_faces(3, 4, wrap=True).shape == (2 * 2 * 4, 3) and grid_faces(3, 4, wrap=False).max() == 11
    left, right = unrolled(np.array([0.5, -0.5]), np.zeros(2), "variance")
    assert left[1] > 0 > right[1]                            # +a (left of the robot) is drawn on the left
    assert ground_lines(2.0, 1.0).shape == (10, 2, 3)


def test_cost_scale_and_legend():
    scale = Scale("cost", 0.0, 1.0)
    low, high = scale.colors(np.array([0.0, 1.0]))
    assert low[1] > low[0] and high[0] > high[1]             # green for 0, red for the mask value 1
    html = legend_html("V", scale, marks={"V_th": 0.25})
    assert "V_th = 0.25" in html and "left:25.0%" in html


def test_compare_view_draws_the_three_modes(server, frame):
    view = CompareView(server.scene)
    results = {m: Pipeline(with_changes(Config(), {"planner.mode": m})).run(frame) for m in ("G", "V", "VG")}
    view.draw(results)
    g, vg = view.copies["G"], view.copies["VG"]
    assert g.batches["navigable"].positions.shape[0] == len(results["G"].g_lnps)
    assert vg.batches["non-navigable"].positions.shape[0] > 0          # the mud ahead is masked in VG only
    assert "VG-Nav" in vg.label.text and "v " in vg.label.text
