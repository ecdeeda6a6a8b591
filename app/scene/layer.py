"""The layer contract: one parent node per layer, redrawn only when what it draws has changed.

A layer names the inputs it draws (stage outputs of the FrameResult, display settings); the pipeline's cache
hands back the very same objects for stages it did not recompute, so comparing inputs by identity tells
exactly which layers must be re-sent. That also holds when the session dropped a stale result in between,
which `FrameResult.recomputed` alone would not tell.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from core.result import FrameResult

from . import surfaces

_PRIMITIVE = (int, float, str, bool, bytes, type(None))


def same_inputs(old: Sequence[Any] | None, new: Sequence[Any]) -> bool:
    """True when every input is the same object (values compared for numbers, strings and tuples of them)."""
    if old is None or len(old) != len(new):
        return False
    for a, b in zip(old, new, strict=True):
        if isinstance(a, _PRIMITIVE) or isinstance(b, _PRIMITIVE) or isinstance(a, tuple):
            if a != b:
                return False
        elif a is not b:
            return False
    return True


@dataclass
class View:
    """How the scene draws (GUI state, not engine config): surface projection and point size (m)."""

    projection: str = "sphere"        # sphere | unrolled | reconstructed
    point_size: float = 0.05
    surface_style: str = "points"     # points | mesh
    radii: dict[str, float] = field(default_factory=dict)   # layer key -> display radius (m)
    picked: tuple[str, int] | None = None   # the clicked LNP (its set's FrameResult field, index) on this frame

    def key(self) -> tuple:
        """A hashable summary for layer input signatures (the drawing settings; `picked` is an input of its own)."""
        return (self.projection, self.point_size, self.surface_style, tuple(sorted(self.radii.items())))


class Shown:
    """Something drawn under one parent frame node, shown or hidden by one assignment on that node."""

    node: viser.FrameHandle

    @property
    def visible(self) -> bool:
        """Whether it is shown."""
        return self.node.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.node.visible = bool(value)


class Layer(Shown):
    """One thing drawn in the scene under its own parent node `path`, with a legend and availability."""

    key: str = ""
    title: str = ""
    path: str = ""
    default_visible: bool = True

    def __init__(self, scene: viser.SceneApi, view: View) -> None:
        self.scene, self.view = scene, view
        self.node = scene.add_frame(self.path, show_axes=False, visible=self.default_visible)
        self._drawn: tuple | None = None
        self.sent = 0          # how many times this layer sent data (for tests and the timing readout)

    def unavailable(self, result: FrameResult) -> str | None:
        """Why this layer has nothing to draw for `result` (e.g. no camera), or None when it can be drawn."""
        return None

    def inputs(self, result: FrameResult) -> tuple:
        """What the drawing depends on; compared by identity between results."""
        return (result,)

    def update(self, result: FrameResult) -> bool:
        """Redraw when the inputs changed and the layer is shown (a hidden one catches up when shown); True when
        something was sent."""
        if not self.node.visible:
            return False
        if self.unavailable(result) is not None:
            if self._drawn != ("unavailable",):
                self.clear()
                self._drawn = ("unavailable",)
                return True
            return False
        inputs = self.inputs(result)
        if same_inputs(self._drawn, inputs):
            return False
        self.draw(result, previous=None if self._drawn == ("unavailable",) else self._drawn)
        self._drawn = inputs
        self.sent += 1
        return True

    def invalidate(self) -> None:
        """Forget what was drawn, so the next update redraws."""
        self._drawn = None

    def draw(self, result: FrameResult, previous: tuple | None) -> None:
        """Send this layer's data for `result` (subclasses)."""
        raise NotImplementedError

    def clear(self) -> None:
        """Show nothing (subclasses hide their children)."""

    def legend(self, result: FrameResult) -> str:
        """The layer's legend as HTML (colour scale, swatches)."""
        return ""


class PointsLayer(Layer):
    """A layer drawn as one point cloud child (`points`), plus a surface mesh where the layer sends one."""

    point_shape: str = "circle"

    def __init__(self, scene: viser.SceneApi, view: View) -> None:
        super().__init__(scene, view)
        self.points = PointsNode(scene, f"{self.path}/points", point_shape=self.point_shape)
        self.mesh: viser.MeshHandle | None = None

    def clear(self) -> None:
        """Hide the points and the mesh."""
        self.points.hide()
        if self.mesh is not None:
            self.mesh.visible = False


class PointsNode:
    """A point cloud child that is created once and then updated in place (float32 positions)."""

    def __init__(self, scene: viser.SceneApi, name: str, *, point_size: float = 0.05,
                 point_shape: str = "circle") -> None:
        self.scene, self.name = scene, name
        self.point_size, self.point_shape = point_size, point_shape
        self.handle: viser.PointCloudHandle | None = None

    def set(self, points: np.ndarray, colors: np.ndarray | tuple[int, int, int], *,
            point_size: float | None = None) -> None:
        """Show `points` (n, 3) m with colours (n, 3) uint8 or one RGB; an empty set hides the node."""
        points = np.asarray(points, np.float32).reshape(-1, 3)
        size = self.point_size if point_size is None else point_size
        if points.shape[0] == 0:
            if self.handle is not None:
                self.handle.visible = False
            return
        colors = np.asarray(colors, np.uint8)
        if self.handle is None:
            self.handle = self.scene.add_point_cloud(self.name, points, colors, point_size=size,
                                                     point_shape=self.point_shape, precision="float32",
                                                     point_shading="flat")
            return
        self.handle.points = points
        self.handle.colors = colors
        if self.handle.point_size != size:
            self.handle.point_size = size
        self.handle.visible = True

    def recolor(self, colors: np.ndarray) -> None:
        """Change only the colours (same number of points)."""
        if self.handle is not None:
            self.handle.colors = np.asarray(colors, np.uint8)

    def hide(self) -> None:
        """Hide the node (keeps its data)."""
        if self.handle is not None:
            self.handle.visible = False


def draw_grid(layer: Layer, points: PointsNode, mesh, grid, pos: np.ndarray, colors: np.ndarray):
    """Draw grid cells as points or as a vertex-coloured mesh (display.surface_style); returns the mesh handle."""
    if layer.view.surface_style == "mesh" and grid.shape[0] > 1:
        points.hide()
        tri = surfaces.grid_mesh(pos, colors, grid.shape, wrap=surfaces.full_circle(grid) and
                                 layer.view.projection != "unrolled")
        return layer.scene.add_mesh_trimesh(f"{layer.path}/mesh", tri, cast_shadow=False, receive_shadow=False)
    if mesh is not None:
        mesh.visible = False
    points.set(pos, colors, point_size=layer.view.point_size * 1.6)
    return mesh


class SegmentsNode:
    """A line-segments child created once and then updated in place: (n, 2, 3) float32 points, per-segment colours."""

    def __init__(self, scene: viser.SceneApi, name: str, *, thickness: float = 0.05, units: str = "world") -> None:
        self.scene, self.name = scene, name
        self.thickness, self.units = thickness, units          # units: "world" (m) or "screen" (px)
        self.handle: viser.LineSegmentsHandle | None = None

    def set(self, segments: np.ndarray, colors: np.ndarray | tuple[int, int, int]) -> None:
        """Show `segments` (n, 2, 3) m with colours (n, 3) uint8 (one per segment) or one RGB; empty hides the node."""
        segments = np.asarray(segments, np.float32).reshape(-1, 2, 3)
        if segments.shape[0] == 0:
            self.hide()
            return
        colors = _linear(np.asarray(colors, np.uint8))
        colors = np.ascontiguousarray(np.broadcast_to(colors.reshape(-1, 1, 3) if colors.ndim == 2 else colors,
                                                      segments.shape))      # viser takes one colour per end point
        if self.handle is None:
            self.handle = self.scene.add_line_segments(self.name, segments, colors, thickness=self.thickness,
                                                       thickness_units=self.units)
            return
        self.handle.points = segments
        self.handle.colors = colors
        self.handle.visible = True

    def hide(self) -> None:
        """Hide the node (keeps its data)."""
        if self.handle is not None:
            self.handle.visible = False


def _linear(colors: np.ndarray) -> np.ndarray:
    """sRGB colours (uint8) as the linear values viser's line shader expects, so lines show the colour asked for
    (it brightens what it is given: a 50 % grey is drawn at about 73 %)."""
    return np.round(255.0 * (colors / 255.0) ** 2.2).astype(np.uint8)


def polyline(points: np.ndarray) -> np.ndarray:
    """(n - 1, 2, 3) segments joining consecutive points (n, 3)."""
    points = np.asarray(points, np.float32)
    return np.stack([points[:-1], points[1:]], axis=1)
