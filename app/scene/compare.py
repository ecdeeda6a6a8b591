"""The compare view: the same frame under several runs as copies side by side (G-Nav, V-Nav and VG-Nav, or
two presets' VG-Nav), each with its LNPs coloured by that run's cost (shape by status), the chosen LNP and the
command arc."""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from core.result import FrameResult
from core.transforms import apply

from .colors import LIDAR_RGB, SELECTED_RGB
from .geometry_layers import cost_scale
from .layer import PointsNode, Shown
from .markers import Markers
from .robot_layers import command_arc
from .visual_layers import STATUS_SHAPES

MODES = ("G", "V", "VG")
SPACING_M = 22.0     # lateral distance between the copies (robot's y axis)
RAW_STRIDE = 3       # every 3rd LiDAR point in the copies
LABEL_Z_M = 3.0      # height of a copy's label over its LiDAR origin
LABEL_STAGGER_M = 4.0  # draw_runs: each further run's label this much higher, so long labels do not overlap


class CompareCopy:
    """One run's copy under /compare/<key>, titled `title` (a mode, or a preset's VG-Nav); `mode` is the mode the
    run asked for."""

    def __init__(self, scene: viser.SceneApi, mode: str, *, key: str | None = None, title: str | None = None) -> None:
        self.scene, self.mode = scene, mode
        self.title = title or f"{mode}-Nav"
        self.path = f"/compare/{key or mode}"
        self.node = scene.add_frame(self.path, show_axes=False)
        self.raw = PointsNode(scene, f"{self.path}/raw")
        self.batches = {status: Markers(scene, f"{self.path}/lnps/{status}", shape=shape, size=0.34)
                        for status, shape in STATUS_SHAPES.items()}
        self.ring = scene.add_icosphere(f"{self.path}/selected", radius=0.45, color=SELECTED_RGB, wireframe=True,
                                        subdivisions=1, cast_shadow=False, visible=False)
        self.path_line = None
        self.label = scene.add_label(f"{self.path}/label", self.title, position=(0.0, 0.0, LABEL_Z_M),
                                     font_screen_scale=1.3)

    def draw(self, result: FrameResult, offset_m: float) -> None:
        """Place the copy `offset_m` to the robot's left and draw `result` in it."""
        frame = result.frame
        T = frame.T_world_lidar
        self.node.wxyz = vtf.SO3.from_matrix(T[:3, :3]).wxyz
        self.node.position = T[:3, 3] + T[:3, :3] @ np.array([0.0, offset_m, 0.0])
        points = frame.lidar_points[::RAW_STRIDE]
        self.raw.set(points[np.all(np.isfinite(points), axis=1)], LIDAR_RGB, point_size=0.04)
        lnps = result.lnps
        scale = cost_scale()
        for status, batch in self.batches.items():
            if lnps is None:
                batch.hide()
                continue
            pick = (lnps.status == status) if lnps.kind != "G" else np.full(len(lnps), status == "navigable")
            batch.set(lnps.xyz_lidar[pick], scale.colors(lnps.cost[pick]))
        sel, cmd = result.selected, result.command
        to_lidar = np.linalg.inv(T)
        if sel is not None and sel.moves:
            self.ring.position = apply(to_lidar, sel.xyz_world[None, :])[0]
            self.ring.visible = True
            where = f"a* {sel.azimuth:+.2f} rad"
        else:
            self.ring.visible = False
            where = sel.kind if sel is not None else "none"
        arc = apply(np.linalg.inv(frame.T_base_lidar), command_arc(cmd.v, cmd.w))
        segments = np.stack([arc[:-1], arc[1:]], axis=1).astype(np.float32)
        if self.path_line is None:
            self.path_line = self.scene.add_line_segments(f"{self.path}/command", segments, SELECTED_RGB,
                                                          thickness=0.05)
        else:
            self.path_line.points = segments
        asked = "" if result.mode_used == self.mode else f" (ran as {result.mode_used})"
        self.label.text = f"{self.title}{asked}: {where}, v {cmd.v:.2f} m/s, w {cmd.w:+.2f} rad/s"


class CompareView(Shown):
    """Copies side by side under /compare, hidden until shown: the three modes, or two presets' VG-Nav."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.node = scene.add_frame("/compare", show_axes=False, visible=False)
        self.copies = {mode: CompareCopy(scene, mode) for mode in MODES}

    def draw(self, results: dict[str, FrameResult]) -> None:
        """Draw each mode's result in its copy: V-Nav to the left, G-Nav in the middle, VG-Nav to the right."""
        offsets = {"V": SPACING_M, "G": 0.0, "VG": -SPACING_M}
        self._show(set(results))
        for mode, result in results.items():
            self.copies[mode].draw(result, offsets[mode])

    def draw_runs(self, runs: dict[str, tuple[str, FrameResult]]) -> None:
        """Draw runs {key: (title, result)} left to right in their order (e.g. two presets' VG-Nav), SPACING_M apart,
        each label LABEL_STAGGER_M (m) above the one before."""
        self._show(set(runs))
        for i, (key, (title, result)) in enumerate(runs.items()):
            copy = self.copies.get(key)
            if copy is None or copy.title != title:
                copy = self.copies[key] = CompareCopy(self.scene, result.config.planner.mode, key=key, title=title)
            copy.node.visible = True
            copy.label.position = (0.0, 0.0, LABEL_Z_M + LABEL_STAGGER_M * i)
            copy.draw(result, SPACING_M * ((len(runs) - 1) / 2 - i))

    def _show(self, keys: set[str]) -> None:
        for key, copy in self.copies.items():
            copy.node.visible = key in keys
