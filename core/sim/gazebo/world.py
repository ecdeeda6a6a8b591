"""A World over an imported Gazebo world: heightmap terrain, ground solids (mud boxes) and blocking solids.

The ground is the highest of the terrain grid and the tops of the ground-class solids (grass, mud) over a
point: a mud box whose top lies above the terrain is what the robot drives on and the sensors see, and that
ground is mud where it is the box's top (not the terrain rising through it). Other solids block the robot
(by their footprint, the convex hull of their vertices seen from above) and are drawn in the tree class.
Robot, scenarios and the paper's table come from a base world of ours (default: the shipped grass-mud world);
a world with its own scenarios file (NAME.scenarios.yaml beside NAME.world) has those instead, and no table.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import open3d as o3d
import yaml
from scipy.spatial import ConvexHull

from ...errors import ConfigError
from ..files import FileRule, admitted, any_file
from ..mesh import Mesh, obstacle_mesh, scene_meshes
from ..world import DEFAULT_WORLD, World, WorldFormat, load_world, register_format
from ..world_spec import GazeboSourceSpec, WorldSpec, parse_world_spec
from .importer import ImportedWorld, Solid, import_world
from .sdf import pose_matrix

_ABOVE_M = 1.0             # the downward rays for ground tops start this far above the highest solid (float32)
_TOP_TOL_M = 1e-3          # a hit this close to a ground solid's top is on it


def _footprint(solid: Solid) -> np.ndarray:
    """(E, 2) counter-clockwise corners of the convex hull of a solid's vertices seen from above (m): a box's
    oriented rectangle, a cylinder's polygon."""
    xy = solid.vertices[:, :2]
    return xy[ConvexHull(xy).vertices]                          # scipy orders 2-D hull vertices counter-clockwise


def polygon_clearances(x: np.ndarray, y: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(..., K) exact horizontal distance (m) from points (x, y) (m, matching shapes) to K convex polygons given
    as (K, E, 2) counter-clockwise corners (a shorter polygon padded by repeating its last corner); negative
    inside (minus the distance to the nearest edge).

    Outside, the distance to the nearest edge segment: the set within r of a polygon is the polygon inflated
    by r with rounded corners (what a robot of clearance radius r cannot enter)."""
    a = corners                                                                 # [K, E, 2]
    b = np.roll(corners, -1, axis=1)                                            # each edge's far end
    edge = b - a
    length2 = np.maximum((edge * edge).sum(-1), 1e-18)                          # [K, E] (padding: 0)
    px = x[..., None, None] - a[..., 0]                                         # [..., K, E]
    py = y[..., None, None] - a[..., 1]
    t = np.clip((px * edge[..., 0] + py * edge[..., 1]) / length2, 0.0, 1.0)
    to_edge = np.hypot(px - t * edge[..., 0], py - t * edge[..., 1]).min(-1)    # [..., K]
    # Counter-clockwise: inside when the point lies left of (or on) every edge (padding edges give 0).
    inside = (edge[..., 0] * py - edge[..., 1] * px >= 0).all(-1)
    return np.where(inside, -to_edge, to_edge)


def _up_axis(solid: Solid) -> tuple[int, np.ndarray]:
    """(k, n) of a box solid: its axis k whose face looks up, and that face's upward unit normal n."""
    axes = pose_matrix(solid.pose)[:3, :3]
    k = int(np.argmax(np.abs(axes[2])))
    return k, axes[:, k] * np.sign(axes[2, k])


def _patch(solid: Solid) -> dict:
    """A mud patch of our world format for a ground solid: the oriented rectangle around its top face seen from
    above (within 2 mm of the face for the reference's tilts) and that face's plane; for another shape, the
    rectangle around its footprint and its highest point, untilted."""
    x, y, z, _, _, yaw = solid.pose
    c, s = np.cos(yaw), np.sin(yaw)
    rotate = np.array([[c, -s], [s, c]])
    corners, top, tilt = solid.vertices, float(solid.vertices[:, 2].max()), {}
    if solid.shape == "box":
        _, normal = _up_axis(solid)
        corners = solid.vertices[(solid.vertices - (x, y, z)) @ normal > 0]     # the top face's four
    local = (corners[:, :2] - (x, y)) @ rotate
    lo, hi = local.min(0), local.max(0)
    centre = np.array((x, y)) + rotate @ ((lo + hi) / 2)
    if solid.shape == "box":
        face = corners.mean(0)                                                  # the top face's centre
        top = float(face[2] - normal[:2] @ (centre - face[:2]) / normal[2])
        (bx, by), bz = rotate.T @ normal[:2], normal[2]                         # in the yawed frame
        tilt = {"roll_rad": float(-np.arcsin(by)), "pitch_rad": float(np.arctan2(bx, bz))}
    return {"center_m": [float(v) for v in centre], "yaw_rad": float(yaw), "size_m": [float(v) for v in hi - lo],
            "top_m": top, **tilt}


def scenarios_file(path: str | os.PathLike[str]) -> Path:
    """Where an SDF world's own scenarios are: NAME.scenarios.yaml beside NAME.world."""
    path = Path(path)
    return path.with_name(f"{path.stem}.scenarios.yaml")


def _own_scenarios(path: str | os.PathLike[str]) -> dict | None:
    """The `scenarios:` mapping of the world's scenarios file, None without one; ConfigError naming the file."""
    file = scenarios_file(path)
    if not file.is_file():
        return None
    try:
        data = yaml.safe_load(file.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{file}: cannot read the scenarios file ({exc})") from None
    if not isinstance(data, dict) or set(data) != {"scenarios"} or not isinstance(data["scenarios"], dict):
        raise ConfigError(f"{file}: expected one key, scenarios: a mapping of name -> start, goal, ...")
    return data["scenarios"]


def _spec(imported: ImportedWorld, base: World, source: GazeboSourceSpec) -> WorldSpec:
    """Our world spec for an imported world: extent, mud footprints and obstacle centres for maps and messages;
    the base world's robot, and its scenarios and paper table unless the world has a scenarios file (then its
    own scenarios and no paper table)."""
    x0, x1, y0, y1 = (float(np.float32(v)) for v in imported.terrain.bounds)   # as the mesh's float32 vertices
    mud = [s for s in imported.solids if s.cls == "mud"]
    data = base.spec.model_dump(mode="json")
    data.update(name=imported.path.stem, source=f"Gazebo SDF world {imported.path}", gazebo=source.model_dump(),
                terrain={"x_range_m": [x0, x1], "y_range_m": [y0, y1], "class_name": imported.terrain_class,
                         "max_height_m": max(float(imported.terrain.z.max()), 1e-3), "hills": []})
    data["mud"] = {"class_name": "mud", "patches": [_patch(s) for s in mud],
                   "surface_height_m": max((float(s.vertices[:, 2].max()) for s in mud), default=0.0)}
    data["trees"] = {**data["trees"], "trunks": []}
    own = _own_scenarios(imported.path)
    if own is None:
        return WorldSpec.model_validate(data)
    data.update(scenarios=own, paper_table_1=None)
    return parse_world_spec(data, source=str(scenarios_file(imported.path)))


class GazeboWorld(World):
    """The simulator's World over an imported SDF world (see the module docstring)."""

    def __init__(self, spec: WorldSpec, imported: ImportedWorld, *, path: str = "") -> None:
        super().__init__(spec, path=path)
        self.imported = imported
        self.grid = imported.terrain
        self._ground = [s for s in imported.solids if s.ground]
        self._blocking = [s for s in imported.solids if not s.ground]
        self._scene = o3d.t.geometry.RaycastingScene()
        for solid in self._ground:
            self._scene.add_triangles(o3d.core.Tensor(solid.vertices.astype(np.float32)),
                                      o3d.core.Tensor(solid.triangles.astype(np.uint32)))
        self._ground_mud = np.array([s.cls == "mud" for s in self._ground] + [False])   # last: no hit
        # Every mud solid an upright box (its own z face on top): the spec's patches are their tops exactly.
        self._mud_boxes = all(s.shape == "box" and _up_axis(s)[0] == 2 for s in self._ground if s.cls == "mud")
        boxes = [np.concatenate([s.vertices[:, :2].min(0), s.vertices[:, :2].max(0)]) for s in self._ground]
        self._ground_boxes = np.array(boxes).reshape(-1, 4)                            # [G, 4] x0 y0 x1 y1
        self._top = float(max([self.grid.z.max()] + [s.vertices[:, 2].max() for s in imported.solids])) + _ABOVE_M
        self._outlines = [_footprint(s) for s in self._blocking]
        edges = max((len(c) for c in self._outlines), default=1)
        # [K, E, 2] corners, each footprint padded by repeating its last corner (zero-length edges).
        self._corners = np.array([np.pad(c, ((0, edges - len(c)), (0, 0)), mode="edge")
                                  for c in self._outlines]).reshape(-1, edges, 2)
        self.trunk_centers = np.array([s.vertices[:, :2].mean(0) for s in self._blocking]).reshape(-1, 2)
        self.trunk_base_z = np.array([s.vertices[:, 2].min() for s in self._blocking], dtype=float)
        self.trunk_radii = np.array([np.linalg.norm(s.vertices[:, :2] - c, axis=1).max()    # the circle round it
                                     for s, c in zip(self._blocking, self.trunk_centers, strict=True)], dtype=float)
        self.trunk_heights = np.array([np.ptp(s.vertices[:, 2]) for s in self._blocking], dtype=float)

    # -- ground --------------------------------------------------------------------------------------------
    def _tops(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Over each point: the highest ground-solid top (m, -inf where none), whether that solid is mud, and
        its surface's upward unit normal there (..., 3)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        top = np.full(x.shape, -np.inf)
        mud = np.zeros(x.shape, dtype=bool)
        normal = np.zeros((*x.shape, 3))
        normal[..., 2] = 1.0
        if not self._ground:
            return top, mud, normal
        b = self._ground_boxes
        near = ((x[..., None] >= b[:, 0]) & (x[..., None] <= b[:, 2]) & (y[..., None] >= b[:, 1])
                & (y[..., None] <= b[:, 3])).any(-1)
        if near.any():
            rays = np.zeros((int(near.sum()), 6), dtype=np.float32)
            rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = x[near], y[near], self._top, -1.0
            hit = self._scene.cast_rays(o3d.core.Tensor(rays))
            t = hit["t_hit"].numpy().astype(float)
            ids = hit["geometry_ids"].numpy().astype(np.int64)
            ids[~np.isfinite(t)] = len(self._ground)
            top[near] = np.where(np.isfinite(t), self._top - t, -np.inf)
            mud[near] = self._ground_mud[ids]
            normal[near] = np.where(np.isfinite(t)[:, None], hit["primitive_normals"].numpy(), normal[near])
        return top, mud, normal

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Ground height (m): the terrain grid or a ground solid's top above it, at world points (m)."""
        top, _, _ = self._tops(x, y)
        return np.maximum(self.grid.height(x, y), top)

    def gradient(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(dh/dx, dh/dy) (m/m) of the ground: the grid triangle's, or that of the solid's face on top."""
        top, _, normal = self._tops(x, y)
        on_top = top > self.grid.height(x, y)
        nz = np.maximum(normal[..., 2], 1e-6)
        gx, gy = self.grid.gradient(x, y)
        return np.where(on_top, -normal[..., 0] / nz, gx), np.where(on_top, -normal[..., 1] / nz, gy)

    def in_mud(self, x: np.ndarray | float, y: np.ndarray | float, z: np.ndarray | None = None) -> np.ndarray:
        """True where the ground at world (x, y) (m) is a mud solid's top (not the terrain rising through it);
        `z`, the ground's height where the caller knows it (a ray's hit), saves evaluating the terrain, and
        where every mud solid is an upright box, casting rays: the patches' top planes decide."""
        if z is not None and self._mud_boxes:
            return super().in_mud(x, y, np.asarray(z, dtype=float) - _TOP_TOL_M)
        top, mud, _ = self._tops(x, y)
        ground = self.grid.height(x, y) if z is None else np.asarray(z, dtype=float)
        return mud & (ground <= top + _TOP_TOL_M)

    # -- obstacles -----------------------------------------------------------------------------------------
    def obstacle_clearances(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """(..., K) exact horizontal distance (m) from world points to each blocking solid's footprint, the
        convex hull of its vertices seen from above (negative inside)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return polygon_clearances(x, y, self._corners)

    def obstacle_outlines(self, segments: int = 48) -> list[np.ndarray]:
        """Each blocking solid's footprint as (V, 2) counter-clockwise corners (m): a box's oriented rectangle."""
        return [c.copy() for c in self._outlines]

    def obstacle_names(self) -> list[str]:
        """The model (and, where it has several, the collision) of each blocking solid."""
        counts: dict[str, int] = {}
        for s in self._blocking:
            counts[s.name] = counts.get(s.name, 0) + 1
        return [s.name if counts[s.name] == 1 else f"{s.name}/{s.part}" for s in self._blocking]


@scene_meshes.register
def _gazebo_meshes(world: GazeboWorld, **terrain: float) -> tuple[Mesh, Mesh]:
    """(ground: the terrain grid's triangles and the ground solids, blocking solids) as meshes (m)."""
    vertices, triangles = world.grid.mesh()
    return _merge([(vertices, triangles), *((s.vertices, s.triangles) for s in world._ground)]), \
        _merge([(s.vertices, s.triangles) for s in world._blocking])


@obstacle_mesh.register
def _gazebo_obstacles(world: GazeboWorld) -> Mesh:
    """The blocking solids as imported (a wall's box, not a cylinder round it)."""
    return _merge([(s.vertices, s.triangles) for s in world._blocking])


def _merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> Mesh:
    """One mesh (float32 vertices, uint32 triangles) of several (vertices, triangles) parts."""
    if not parts:
        return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32))
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    vertices = np.concatenate([v for v, _ in parts])
    triangles = np.concatenate([t + o for (_, t), o in zip(parts, offsets, strict=True)])
    return Mesh(vertices.astype(np.float32), triangles.astype(np.uint32))

def load_gazebo_world(path: str | os.PathLike[str], *, model_path: tuple[str, ...] = (),
                      stand_ins: str | os.PathLike[str] | None = None, base: str | os.PathLike[str] | None = None,
                      warn: Callable[[str], None] | None = None, files: FileRule = any_file) -> GazeboWorld:
    """Import an SDF world as a GazeboWorld; `warn(line)` gets one line per model left out; the files it names
    pass `files` (core/sim/files.py)."""
    source = GazeboSourceSpec(world_file=str(Path(path)), model_path=list(model_path),
                              stand_ins=None if stand_ins is None else str(stand_ins))
    imported = import_world(path, model_path=model_path, stand_ins=stand_ins, warn=warn, files=files)
    base_world = load_world(DEFAULT_WORLD if base is None else base)
    return GazeboWorld(_spec(imported, base_world, source), imported, path=str(path))


def rebuild(spec: WorldSpec, *, path: str = "", files: FileRule = any_file) -> GazeboWorld:
    """The GazeboWorld a spec with a `gazebo` source describes (re-imported from its SDF file, e.g. in a worker);
    that file and the ones it names pass `files`."""
    source = spec.gazebo
    world_file = admitted(files, source.world_file, f"{path}: gazebo.world_file")
    imported = import_world(world_file, model_path=tuple(source.model_path), stand_ins=source.stand_ins,
                            files=files)
    return GazeboWorld(spec, imported, path=path)


register_format((".world", ".sdf"), WorldFormat(load=load_gazebo_world, rebuild=rebuild))
