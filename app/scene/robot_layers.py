"""The robot and what it decides: body, LiDAR and camera frames, the selected LNP with the motion command as
an arrow along the arc (v, w) would drive, and the goal as a draggable gizmo (world frame)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser
import viser.transforms as vtf

from core.result import FrameResult
from core.transforms import apply

from .colors import SELECTED_RGB, legend_html
from .layer import Layer

JACKAL_SIZE_M = (0.508, 0.430, 0.25)   # length, width, height of the Jackal's body
COMMAND_HORIZON_S = 2.0                 # the command arc shows where (v, w) drives in this time


def _wxyz(T: np.ndarray) -> np.ndarray:
    return vtf.SO3.from_matrix(T[:3, :3]).wxyz


def command_arc(v: float, w: float, horizon_s: float = COMMAND_HORIZON_S, steps: int = 24) -> np.ndarray:
    """(steps + 1, 3) points (base frame, m) of the unicycle path under (v m/s, w rad/s) for `horizon_s`."""
    t = np.linspace(0.0, horizon_s, steps + 1)
    if abs(w) < 1e-9:
        x, y = v * t, np.zeros_like(t)
    else:
        x, y = v / w * np.sin(w * t), v / w * (1.0 - np.cos(w * t))
    return np.stack([x, y, np.full_like(t, 0.05)], axis=1)


class Robot(Layer):
    """The Jackal's body, its LiDAR and camera frames."""

    key, title, path = "robot", "Robot, LiDAR and camera frames", "/robot"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        _, width, height = JACKAL_SIZE_M
        scene.add_box(f"{self.path}/body", color=(230, 180, 40), dimensions=JACKAL_SIZE_M,
                      position=(0.0, 0.0, 0.06 + height / 2), cast_shadow=False)
        for i, (x, y) in enumerate([(s * 0.18, t * (width / 2 + 0.04)) for s in (-1, 1) for t in (-1, 1)]):
            scene.add_cylinder(f"{self.path}/wheel_{i}", radius=0.1, height=0.08, color=(30, 30, 30),
                               wxyz=vtf.SO3.from_x_radians(np.pi / 2).wxyz, position=(x, y, 0.1), cast_shadow=False)
        self.lidar_axes = scene.add_frame(f"{self.path}/lidar_frame", axes_length=0.3, axes_radius=0.012)
        self.camera_axes = scene.add_frame(f"{self.path}/camera_frame", axes_length=0.25, axes_radius=0.01)

    def inputs(self, result: FrameResult) -> tuple:
        return (result.frame,)

    def draw(self, result: FrameResult, previous) -> None:
        frame = result.frame
        self.node.wxyz, self.node.position = _wxyz(frame.pose), frame.pose[:3, 3]
        self.lidar_axes.wxyz, self.lidar_axes.position = _wxyz(frame.T_base_lidar), frame.T_base_lidar[:3, 3]
        self.camera_axes.visible = frame.has_camera
        self.camera_axes.wxyz, self.camera_axes.position = _wxyz(frame.T_base_camera), frame.T_base_camera[:3, 3]

    def legend(self, result: FrameResult) -> str:
        x, y = result.frame.pose[:2, 3]
        yaw = np.arctan2(result.frame.pose[1, 0], result.frame.pose[0, 0])
        return legend_html(self.title, note=f"pose x {x:.2f} m, y {y:.2f} m, yaw {yaw:.2f} rad")


class Selection(Layer):
    """The selected LNP (or the goal in goal mode), highlighted, and the command (v, w) as an arc with an arrow."""

    key, title, path = "selection", "Selected LNP and command", "/lnp/selected"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.ring = scene.add_icosphere(f"{self.path}/highlight", radius=0.42, color=SELECTED_RGB, wireframe=True,
                                        subdivisions=1, cast_shadow=False, visible=False)
        self.line = None
        self.arrow = None
        self.label = scene.add_label(f"{self.path}/label", "", position=(0.0, 0.0, 0.7), visible=False)

    def inputs(self, result: FrameResult) -> tuple:
        sel, cmd = result.selected, result.command
        return (result.frame, None if sel is None else (sel.kind, sel.index, tuple(np.round(sel.xyz_world, 6))),
                (round(cmd.v, 6), round(cmd.w, 6)))

    def draw(self, result: FrameResult, previous) -> None:
        sel, cmd, frame = result.selected, result.command, result.frame
        # Under the /lnp group, which sits at T_world_lidar: bring the world point into the LiDAR frame.
        if sel is not None and sel.moves:
            local = apply(np.linalg.inv(frame.T_world_lidar), sel.xyz_world[None, :])[0]
            self.ring.position, self.ring.visible = local, True
            self.label.position = local + np.array([0.0, 0.0, 0.6])
            self.label.text = f"{sel.kind}: a* {sel.azimuth:+.2f} rad, rho* {sel.rho:.2f} m"
            self.label.visible = True
        else:
            self.ring.visible = False
            self.label.text = "stop: " + (sel.reason if sel is not None else "no selection")
            self.label.position, self.label.visible = (0.0, 0.0, 1.0), True
        base_in_lidar = np.linalg.inv(frame.T_base_lidar)
        arc = apply(base_in_lidar, command_arc(cmd.v, cmd.w))
        segments = np.stack([arc[:-1], arc[1:]], axis=1).astype(np.float32)
        if self.line is None:
            self.line = self.scene.add_line_segments(f"{self.path}/command_path", segments, SELECTED_RGB,
                                                     thickness=0.04)
            self.arrow = self.scene.add_arrows(f"{self.path}/command_arrow", segments[-1:], SELECTED_RGB,
                                               shaft_radius=0.03, head_radius=0.12, head_length=0.25)
        else:
            self.line.points = segments
            self.arrow.points = segments[-1:]

    def clear(self) -> None:
        self.ring.visible = self.label.visible = False

    def legend(self, result: FrameResult) -> str:
        sel, cmd = result.selected, result.command
        why = sel.reason if sel is not None else "nothing selected"
        clip = " (clipped to the limits)" if cmd.clipped else ""
        return legend_html(self.title, swatches={"selected": SELECTED_RGB},
                           note=f"{why}; v = {cmd.v:.2f} m/s, w = {cmd.w:+.2f} rad/s{clip}; arc = "
                                f"{COMMAND_HORIZON_S:g} s of (v, w)")


class Goal(Layer):
    """The navigation goal (world x, y) as a flag with a gizmo; dragging it sets the planner's goal."""

    key, title, path = "goal", "Goal (drag to move)", "/world/goal"

    def __init__(self, scene, view, on_moved: Callable[[float, float], None] | None = None) -> None:
        super().__init__(scene, view)
        self.gizmo = scene.add_transform_controls(f"{self.path}/gizmo", scale=1.2, active_axes=(True, True, False),
                                                  disable_rotations=True, depth_test=False)
        scene.add_cylinder(f"{self.path}/gizmo/pole", radius=0.04, height=1.5, color=(20, 20, 20),
                           position=(0.0, 0.0, 0.75), cast_shadow=False)
        scene.add_box(f"{self.path}/gizmo/flag", color=(230, 30, 30), dimensions=(0.02, 0.5, 0.3),
                      position=(0.0, 0.25, 1.35), cast_shadow=False)
        scene.add_label(f"{self.path}/gizmo/label", "goal", position=(0.0, 0.0, 1.7))
        self._on_moved = on_moved

        @self.gizmo.on_update
        def _(event: viser.TransformControlsEvent) -> None:
            if event.phase == "end" and self._on_moved is not None and event.client is not None:
                x, y = (float(v) for v in self.gizmo.position[:2])
                self._on_moved(x, y)

    def inputs(self, result: FrameResult) -> tuple:
        return tuple(np.round(result.goal_xy, 6))

    def draw(self, result: FrameResult, previous) -> None:
        z = float(result.frame.pose[2, 3])
        self.gizmo.position = (float(result.goal_xy[0]), float(result.goal_xy[1]), z)

    def legend(self, result: FrameResult) -> str:
        x, y = result.goal_xy
        src = "from the frame" if (result.config.planner.use_frame_goal and result.frame.goal is not None) \
            else "planner.goal_x/y"
        return legend_html(self.title, note=f"goal ({x:.2f}, {y:.2f}) m, {src}")
