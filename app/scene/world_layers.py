"""The simulated world in the scene (live simulation): terrain coloured by slope, mud patches, trunks, the
start and goal, and the robot's trajectory so far (world frame, under /world)."""

from __future__ import annotations

import numpy as np
import trimesh
import viser

from core.sim.mesh import obstacle_mesh

from .colors import Scale, legend_html

TERRAIN_CELL_M = 0.5
MUD_RGB = (120, 80, 45)
TRAJECTORY_RGB = (20, 120, 255)
TRUNK_RGB = (90, 60, 40)
START_RGB = (40, 40, 220)


def terrain_mesh(world, *, cell_m: float = TERRAIN_CELL_M, high_slope_deg: float = 15.0) -> trimesh.Trimesh:
    """The world's height field on a regular grid (m), vertex-coloured by slope: green flat, red above the
    high-slope limit."""
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1 + cell_m / 2, cell_m), np.arange(y0, y1 + cell_m / 2, cell_m)
    xx, yy = np.meshgrid(xs, ys)
    zz = world.height(xx, yy)
    slope = world.slope_deg(xx, yy)
    colors = Scale("cost", 0.0, 2.0 * high_slope_deg).colors(slope.ravel())
    rows, cols = xx.shape
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (r * cols + c).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + cols + 1], 1), np.stack([a, a + cols + 1, a + cols], 1)])
    rgba = np.concatenate([colors, np.full((colors.shape[0], 1), 255, np.uint8)], axis=1)
    vertices = np.stack([xx.ravel(), yy.ravel(), zz.ravel()], axis=1)
    return trimesh.Trimesh(vertices=vertices, faces=faces, vertex_colors=rgba, process=False)


def world_legend(high_slope_deg: float) -> str:
    """The legend of a simulated world's layer: the terrain's slope colours (red past the high-slope limit), mud,
    trunks, the start and the path driven."""
    scale = Scale("cost", 0.0, 2.0 * high_slope_deg, "deg", "flat", "steep")
    return legend_html("Simulated terrain: slope", scale, marks={"high slope (sim.high_slope_deg)": high_slope_deg},
                       swatches={"mud": MUD_RGB, "trunks": TRUNK_RGB, "start": START_RGB,
                                 "path driven": TRAJECTORY_RGB},
                       note="the goal and the robot are drawn as in every frame")


class WorldLayer:
    """Terrain, mud, trunks, start, goal and trajectory of a simulated world."""

    def __init__(self, scene: viser.SceneApi, world, *, high_slope_deg: float, root: str = "/world/sim") -> None:
        self.scene, self.world, self.root = scene, world, root
        self.node = scene.add_frame(root, show_axes=False)
        scene.add_mesh_trimesh(f"{root}/terrain", terrain_mesh(world, high_slope_deg=high_slope_deg),
                               cast_shadow=False, receive_shadow=False)
        corners, tops = world.mud_corners(), world.mud_corner_heights() + 0.02
        if len(corners):                                                # a world may have no mud, or no trunks
            self._add_mud(corners, tops)
        if len(world.trunk_centers):
            self._add_trunks(world)
        self.trajectory = None
        self.start = scene.add_icosphere(f"{root}/start", radius=0.3, color=START_RGB, cast_shadow=False)

    def _add_mud(self, corners: np.ndarray, tops: np.ndarray) -> None:
        vertices = np.concatenate([np.column_stack([quad, z]) for quad, z in zip(corners, tops, strict=True)])
        faces = np.concatenate([np.array([[0, 1, 2], [0, 2, 3]]) + 4 * i for i in range(len(corners))])
        self.scene.add_mesh_simple(f"{self.root}/mud", vertices.astype(np.float32), faces.astype(np.uint32),
                                   color=MUD_RGB, side="double", cast_shadow=False, receive_shadow=False)

    def _add_trunks(self, world) -> None:
        mesh = obstacle_mesh(world)                     # trunks as cylinders, an SDF world's solids as imported
        self.scene.add_mesh_simple(f"{self.root}/trunks", mesh.vertices, mesh.triangles, color=TRUNK_RGB,
                                   cast_shadow=False, receive_shadow=False)

    def show_start(self, x: float, y: float) -> None:
        """Mark the start (world x, y m)."""
        self.start.position = (x, y, float(self.world.height(x, y)) + 0.3)

    def show_trajectory(self, xy: np.ndarray) -> None:
        """Draw the path driven so far ((n, 2) world m)."""
        if len(xy) < 2:
            if self.trajectory is not None:
                self.trajectory.visible = False
            return
        z = self.world.height(xy[:, 0], xy[:, 1]) + 0.08
        points = np.column_stack([xy, z]).astype(np.float32)
        segments = np.stack([points[:-1], points[1:]], axis=1)
        if self.trajectory is None:
            self.trajectory = self.scene.add_line_segments(f"{self.root}/trajectory", segments, TRAJECTORY_RGB,
                                                           thickness=0.08)
        else:
            self.trajectory.points = segments
            self.trajectory.visible = True
