"""The workbench's 3D scene: every intermediate of a FrameResult as a viser layer, updated incrementally.

    scene = WorkbenchScene(server, on_goal_moved=..., on_pick=...)
    sent = scene.draw(result)        # the layers that were re-sent (the others were unchanged)

Scene paths mirror the data: /robot, /lidar/raw, /geometry/{occupancy,inducing,mean,variance}, /lnp/{g,vg,v,
selected,line}, /camera/{rgb,nav,n_sgp,strips,d_sgp,view}, /evidence/{memory,judged,route} (world frame),
/world/goal. The groups /lidar, /geometry, /lnp and /camera sit at the frame's world <- LiDAR pose, so their data
is sent in the LiDAR frame and only the group pose changes when the robot moves. Each layer has one parent node: a
visibility toggle is one assignment. A click on an LNP sets `View.picked`; the layers that follow it
(`FOLLOW_PICK`) redraw at once. `set_world` hands a simulated world to the layers that show its truth
(`Layer.uses_world`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
import viser
import viser.transforms as vtf

from core.config import Config
from core.lnp import LNPSet
from core.result import FrameResult

from .evidence_layers import JudgedPaths, MemoryCells, Route
from .geometry_layers import GLnps, Inducing, MeanSurface, Occupancy, RawCloud, VarianceSurface
from .layer import Layer, View
from .line_layers import LineLabels, line_evidence
from .picking import describe_lnp, evidence_rows, nearest_on_ray
from .robot_layers import Goal, Robot, Selection
from .strip_layers import PICKED_RGB, LnpStrips, strip_counts
from .visual_layers import CameraNav, CameraRgb, CameraView, DSgpCloud, NSgpGrid, VgLnps, VLnps

__all__ = ["FOLLOW_PICK", "LAYER_ORDER", "Layer", "View", "WorkbenchScene"]

GROUPS = ("/lidar", "/geometry", "/lnp", "/camera")
GROUND_HALF_M = 30.0
LAYER_ORDER = (RawCloud, Occupancy, Inducing, MeanSurface, VarianceSurface, GLnps, CameraRgb, CameraNav, NSgpGrid,
               LnpStrips, DSgpCloud, VgLnps, VLnps, MemoryCells, JudgedPaths, Route, Selection, LineLabels, Robot,
               CameraView)
FOLLOW_PICK = ("lnp_strips", "line_labels")   # layers whose drawing follows the clicked LNP
LNP_LAYERS = {"g_lnps": "g_lnps", "vg_lnps": "vg_lnps", "v_lnps": "v_lnps"}
RADIUS_KEYS = {"occupancy": "raw_surface_radius_m", "mean": "mean_surface_radius_m",
               "variance": "variance_surface_radius_m", "n_sgp": "nav_surface_radius_m"}


def ground_lines(half: float, cell: float) -> np.ndarray:
    """(n, 2, 3) segments of a square ground grid of half-width `half` m with `cell` m spacing at z = 0."""
    ticks = np.arange(-half, half + cell / 2, cell)
    along_x = [((-half, t, 0.0), (half, t, 0.0)) for t in ticks]
    along_y = [((t, -half, 0.0), (t, half, 0.0)) for t in ticks]
    return np.asarray(along_x + along_y, np.float32)


def view_from_config(config: Config, projection: str = "sphere") -> View:
    """The drawing settings the config's display section asks for."""
    display = config.display
    return View(projection=projection, point_size=display.point_size, surface_style=display.surface_style,
                radii={key: getattr(display, name) for key, name in RADIUS_KEYS.items()})


class WorkbenchScene:
    """All layers of the scene, drawn from FrameResults; clicks on LNPs report their numbers."""

    def __init__(self, server: viser.ViserServer, *, on_goal_moved: Callable[[float, float], None] | None = None,
                 on_pick: Callable[[str, viser.ClientHandle | None], None] | None = None) -> None:
        self.server = server
        scene = server.scene
        self.view = view_from_config(Config())
        self.groups = {name: scene.add_frame(name, show_axes=False) for name in GROUPS}
        scene.add_frame("/world", show_axes=False)
        # Plain line segments: viser's shader grid costs several times a whole frame in software WebGL.
        self.grid = scene.add_line_segments("/world/ground", ground_lines(GROUND_HALF_M, 1.0), (205, 205, 205),
                                            thickness=1.0, thickness_units="screen")
        self.layers: dict[str, Layer] = {cls.key: cls(scene, self.view) for cls in LAYER_ORDER}
        self.layers["goal"] = Goal(scene, self.view, on_moved=on_goal_moved)
        self.result: FrameResult | None = None
        self._frame = None
        self._main_visible = self._robot_visible = True
        self._on_pick = on_pick
        self._lock = threading.RLock()      # draws (session worker), clicks (viser's thread) and set_world
        self.picked = scene.add_icosphere("/lnp/picked", radius=0.5, color=PICKED_RGB, wireframe=True,
                                          subdivisions=1, cast_shadow=False, visible=False)
        for key, attr in LNP_LAYERS.items():
            layer = self.layers[key]
            batches = getattr(layer, "batches", None) or {"all": layer.markers}
            for batch in batches.values():
                batch.on_click(lambda event, attr=attr: self._clicked(attr, event))

    # ---------------------------------------------------------------- drawing
    def draw(self, result: FrameResult) -> list[str]:
        """Bring the scene to `result`, sending only what changed; returns the keys of the layers re-sent."""
        with self._lock:
            return self._draw(result)

    def _draw(self, result: FrameResult) -> list[str]:
        if result.frame is not self._frame:
            T = result.frame.T_world_lidar
            wxyz, position = vtf.SO3.from_matrix(T[:3, :3]).wxyz, T[:3, 3]
            for group in self.groups.values():
                group.wxyz, group.position = wxyz, position
            x, y, ground = (float(round(v)) for v in result.frame.pose[:3, 3])
            if tuple(self.grid.position) != (x, y, ground):
                self.grid.position = (x, y, ground)
            if self._frame is None:
                self._aim_camera(result)
            self._frame = result.frame
            self.picked.visible = False
            self.view.picked = None
        view = view_from_config(result.config, self.view.projection)
        if view.key() != self.view.key():
            self.set_view(view)
        sent = [key for key, layer in self.layers.items() if layer.update(result)]
        self.result = result
        return sent

    def set_view(self, view: View) -> None:
        """Change how surfaces are drawn (projection, style, radii, point size); the layers that depend on it redraw
        on the next draw (their inputs include the view)."""
        for name in ("projection", "point_size", "surface_style", "radii"):
            setattr(self.view, name, getattr(view, name))

    def redraw(self) -> list[str]:
        """Draw the last result again (after a view change)."""
        return [] if self.result is None else self.draw(self.result)

    def aim_clients(self, *, back_m: float, up_m: float, side_m: float = 0.0) -> None:
        """Move every connected client's camera to look at the robot from `back_m` behind and `up_m` above."""
        if self.result is None:
            return
        T = self.result.frame.pose
        eye = T[:3, :3] @ np.array([-back_m, side_m, up_m]) + T[:3, 3]
        target = T[:3, :3] @ np.array([3.0, side_m, 0.0]) + T[:3, 3]
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position = tuple(eye)
                client.camera.look_at = tuple(target)

    def _aim_camera(self, result: FrameResult) -> None:
        T = result.frame.pose
        behind = T[:3, :3] @ np.array([-11.0, -5.0, 12.0]) + T[:3, 3]
        ahead = T[:3, :3] @ np.array([3.0, 0.0, 0.0]) + T[:3, 3]
        self.server.initial_camera.position = tuple(behind)
        self.server.initial_camera.look_at = tuple(ahead)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)

    # ----------------------------------------------------------------- layers
    def set_main_visible(self, visible: bool) -> None:
        """Show or hide the whole single-result scene (the groups and the robot), keeping each layer's toggle."""
        for group in self.groups.values():
            group.visible = visible
        self.layers["robot"].node.visible = visible and self._robot_visible
        self._main_visible = visible

    def set_visible(self, key: str, visible: bool) -> None:
        """Show or hide one layer."""
        if key == "robot":
            self._robot_visible = visible
            visible = visible and self._main_visible
        layer = self.layers[key]
        layer.visible = visible
        if visible and self.result is not None:
            with self.server.atomic():
                layer.update(self.result)       # hidden layers are not drawn: catch up now

    def set_world(self, world, *, high_slope_deg: float) -> None:
        """Show the truth of a simulated world (core.sim World; None: none) in the layers that use it, from the
        next draw on."""
        with self._lock:
            for layer in self.layers.values():
                if getattr(layer, "uses_world", False):
                    layer.world, layer.high_slope_deg = world, high_slope_deg
                    layer.invalidate()            # drawn again by the next draw (or redraw)

    def legends(self, result: FrameResult) -> dict[str, str]:
        """Legend HTML of every available layer, by key."""
        return {key: layer.legend(result) for key, layer in self.layers.items() if layer.unavailable(result) is None}

    # ---------------------------------------------------------------- picking
    def _clicked(self, attr: str, event) -> None:
        result = self.result
        lnps: LNPSet | None = None if result is None else getattr(result, attr)
        if lnps is None:
            return
        index = nearest_on_ray(lnps.xyz_world, np.asarray(event.ray_origin), np.asarray(event.ray_direction))
        if index is None:
            return
        with self._lock:
            if result is not self.result:        # a newer frame was drawn meanwhile: the click meant the old one
                return
            self.view.picked = (attr, index)
            T = np.linalg.inv(result.frame.T_world_lidar)
            with self.server.atomic():
                self.picked.position = (T[:3, :3] @ lnps.xyz_world[index] + T[:3, 3])
                self.picked.visible = True
                for key in FOLLOW_PICK:
                    self.layers[key].update(result)
            text = self.describe(attr, index)
        if self._on_pick is not None:
            self._on_pick(text, event.client)

    def describe(self, attr: str, index: int) -> str:
        """Markdown with the numbers of LNP `index` of the last result's set `attr` (g_lnps, vg_lnps, v_lnps)."""
        result = self.result
        lnps = getattr(result, attr)
        sel = result.selected
        selected = sel is not None and sel.kind == "lnp" and result.lnps is not None and \
            result.lnps.kind == lnps.kind and sel.index == index
        line = self.layers["line_labels"]
        evidence = line_evidence(result, (attr, index), line.world, high_slope_deg=line.high_slope_deg)
        strip = strip_counts(result, index) if attr == "vg_lnps" else None
        return describe_lnp(lnps, index, selected=selected, mode=result.mode_used,
                            extra=evidence_rows(strip, evidence, result))
