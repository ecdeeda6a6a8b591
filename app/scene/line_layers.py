"""The line from the LiDAR to the selected (or clicked) LNP over the ground, coloured by what the camera labelled
along it and, in a simulation, beside it the world's truth (mud, high slope), so that "navigable" next to a line
through mud shows at once. The world comes from `WorkbenchScene.set_world` (`vgnav serve --sim`); recorded data
shows the camera's side only. `line_evidence` also feeds the LNP inspector.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from core import visual
from core.line_evidence import NO_DATA, CameraAlong, Line, camera_along
from core.result import FrameResult
from core.transforms import apply

from .colors import NAVIGABLE_RGB, NON_NAVIGABLE_RGB, legend_html
from .layer import Layer, SegmentsNode, polyline

if TYPE_CHECKING:
    from core.sim.along import TruthAlong
    from core.sim.world import World

MUD_LINE_RGB = (70, 35, 10)             # darker than the mud patches it is drawn over
NO_DATA_RGB = (150, 150, 150)
HIGH_SLOPE_RGB = (240, 120, 0)
CLEAR_RGB = (150, 205, 150)
TRUTH_OFFSET_M = 0.3                    # the world's line runs this far to the left of the camera's
LINE_LIFT_M = 0.05                      # both lines float this far above the ground they show


@dataclass(frozen=True)
class LineEvidence:
    """The line to one LNP: what the camera labelled along it and, in a simulation, the world's truth."""

    name: str                  # e.g. 'selected VG-LNP 21' or 'clicked VG-LNP 3'
    camera: CameraAlong | None
    truth: TruthAlong | None

    def text(self) -> str:
        """'camera: mud 1.0-4.3 m, grass 4.4-5.0 m; world: mud 0.6-4.6 m'."""
        parts = []
        if self.camera is not None:
            parts.append("camera: " + runs_text(self.camera.intervals()))
        if self.truth is not None:
            parts.append("world: " + runs_text(self.truth.intervals()))
        return "; ".join(parts)


def runs_text(intervals: list[tuple[float, float, str]]) -> str:
    """'mud 1.0-4.3 m, grass 4.4-5.0 m' ('-' for none)."""
    return ", ".join(f"{name} {a:.1f}-{b:.1f} m" for a, b, name in intervals) or "-"


def line_target(result: FrameResult, picked: tuple[str, int] | None) -> tuple[str, np.ndarray] | None:
    """The LNP whose line is drawn: the clicked one (`picked`: LNP set attribute, index), else the selection."""
    if picked is not None:
        attr, index = picked
        lnps = getattr(result, attr, None)
        if lnps is not None and index < len(lnps):
            return f"clicked {lnps.kind}-LNP {index}", lnps.xyz_world[index]
    sel = result.selected
    if sel is None or sel.kind not in ("lnp", "goal"):
        return None
    kind = result.lnps.kind if sel.kind == "lnp" and result.lnps is not None else ""
    return (f"selected {kind}-LNP {sel.index}" if sel.kind == "lnp" else "goal (goal mode)"), sel.xyz_world


def line_evidence(result: FrameResult, picked: tuple[str, int] | None, world: World | None = None, *,
                  high_slope_deg: float = 15.0, step_m: float = 0.1) -> LineEvidence | None:
    """The evidence along the line to the clicked or selected LNP (world: a core.sim World, or None)."""
    target = line_target(result, picked)
    if target is None:
        return None
    name, xyz = target
    frame = result.frame
    line = Line.toward(frame.T_world_lidar, xyz, step_m=step_m)
    camera = None
    if frame.has_camera:
        nav = result.nav_image or visual.navigability_image(frame, result.config.visual.segmenter)
        camera = camera_along(frame, nav, line)
    truth = None
    if world is not None:
        from core.sim.along import truth_along

        truth = truth_along(world, line, high_slope_deg=high_slope_deg)
    return LineEvidence(name, camera, truth)


class LineLabels(Layer):
    """The line from the LiDAR to the selected (or clicked) LNP over the ground, coloured by what the camera
    labelled there (green navigable, red not, grey no data); in a simulation a second line beside it shows the
    world's truth (brown mud, orange high slope, pale green clear)."""

    key, title, path = "line_labels", "Selected line: camera labels / world truth", "/lnp/line"
    uses_world = True

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.camera = SegmentsNode(scene, f"{self.path}/camera", thickness=0.09)
        self.truth = SegmentsNode(scene, f"{self.path}/world", thickness=0.09)
        self.labels = {side: scene.add_label(f"{self.path}/{side}_label", "", visible=False, font_screen_scale=0.85,
                                             anchor=anchor) for side, anchor in (("camera", "center-left"),
                                                                                 ("world", "center-right"))}
        self.world: World | None = None                 # set by WorkbenchScene.set_world
        self.high_slope_deg = 15.0
        self.evidence: LineEvidence | None = None

    def inputs(self, result: FrameResult) -> tuple:
        sel = result.selected
        return (result.frame, result.nav_image, None if sel is None else (sel.kind, sel.index),
                self.view.picked, id(self.world))

    def draw(self, result: FrameResult, previous) -> None:
        evidence = self.evidence = line_evidence(result, self.view.picked, self.world,
                                                 high_slope_deg=self.high_slope_deg)
        if evidence is None:
            self.clear()
            return
        to_lidar = np.linalg.inv(result.frame.T_world_lidar)
        ground = float(result.frame.pose[2, 3])
        if evidence.camera is not None:
            cam = evidence.camera
            z = _filled_heights(cam.z, ground)
            colors = np.where((cam.navigable == NO_DATA)[:, None], NO_DATA_RGB,
                              np.where((cam.navigable == 1)[:, None], NAVIGABLE_RGB, NON_NAVIGABLE_RGB))
            self.camera.set(self._segments(cam.line, z, 0.0, to_lidar), colors[:-1].astype(np.uint8))
        else:
            self.camera.hide()
        if evidence.truth is not None:
            truth = evidence.truth
            kind = truth.kind
            colors = np.where((kind == "mud")[:, None], MUD_LINE_RGB,
                              np.where((kind == "high slope")[:, None], HIGH_SLOPE_RGB, CLEAR_RGB))
            self.truth.set(self._segments(truth.line, truth.z, TRUTH_OFFSET_M, to_lidar), colors[:-1].astype(np.uint8))
        else:
            self.truth.hide()
        for side, along, offset in (("camera", evidence.camera, -0.25), ("world", evidence.truth,
                                                                         TRUTH_OFFSET_M + 0.25)):
            label = self.labels[side]
            label.visible = along is not None
            if along is None:
                continue
            at = int(0.6 * (along.line.s.size - 1))
            xy = along.line.xy()[at] + offset * np.array([-np.sin(along.line.heading_rad),
                                                           np.cos(along.line.heading_rad)])
            z = _filled_heights(along.z, ground)[at] + 0.3
            label.position = apply(to_lidar, np.array([[xy[0], xy[1], z]]))[0]
            head = f"{evidence.name} - " if side == "camera" else ""
            label.text = f"{head}{side}: {runs_text(along.intervals())}"

    def _segments(self, line: Line, z: np.ndarray, offset_m: float, to_lidar: np.ndarray) -> np.ndarray:
        xy = line.xy()
        left = np.array([-np.sin(line.heading_rad), np.cos(line.heading_rad)])
        world = np.column_stack([xy + offset_m * left, z + LINE_LIFT_M])
        return polyline(apply(to_lidar, world))

    def clear(self) -> None:
        self.camera.hide()
        self.truth.hide()
        for label in self.labels.values():
            label.visible = False

    def legend(self, result: FrameResult) -> str:
        swatches = {"camera: navigable": NAVIGABLE_RGB, "camera: not navigable": NON_NAVIGABLE_RGB,
                    "camera: no data": NO_DATA_RGB}
        if self.world is not None:
            swatches.update({"world: mud": MUD_LINE_RGB, "world: high slope": HIGH_SLOPE_RGB,
                             "world: clear": CLEAR_RGB})
        evidence = self.evidence
        text = "" if evidence is None else f"{evidence.name}: {evidence.text()}"
        where = f"; the world's line {TRUTH_OFFSET_M:g} m to its left" if self.world is not None else \
            " (the world's truth: under vgnav serve --sim)"
        return legend_html(self.title, swatches=swatches, note=f"{text}{where}")


def _filled_heights(z: np.ndarray, ground: float) -> np.ndarray:
    """Heights with the unseen samples interpolated between the seen ones (the base's ground where none is seen)."""
    seen = np.isfinite(z)
    if not seen.any():
        return np.full(z.shape, ground)
    index = np.arange(z.size)
    return np.interp(index, index[seen], z[seen])
