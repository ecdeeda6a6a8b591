"""From an SDF world to the simulator's parts: the terrain grid, classed solids, and what was left out (and why).

A model is left out, with one warning line, when a geometry of it cannot be resolved (an <include> or a mesh
found nowhere, a mesh that will not load) and no stand-in matches its URI, or when it lies far below the
terrain (it fell through in the saved state: its highest point FELL_THROUGH_M or more under the ground).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ..files import FileRefused, FileRule, admitted, any_file
from .heightmap import HeightGrid, heightmap_grid, plane_grid
from .sdf import Geometry, Model, ModelFinder, pose_matrix, pose_of, read_sdf
from .shapes import GROUND_CLASSES, StandIns, geometry_size, load_mesh, primitive_mesh, read_stand_ins, world_mesh

FELL_THROUGH_M = 1.0


@dataclass(frozen=True)
class Solid:
    """One collision geometry of a model in the world frame: vertices (V, 3) m, triangles (T, 3)."""

    name: str                      # the model's name
    part: str                      # link/collision, or "stand-in k"
    cls: str
    shape: str
    model_pose: tuple[float, ...]  # the model's world pose (x, y, z, roll, pitch, yaw)
    pose: tuple[float, ...]        # the geometry's world pose
    size: list[float]
    vertices: np.ndarray
    triangles: np.ndarray

    @property
    def ground(self) -> bool:
        """True for ground classes (grass, mud) and planes: the robot drives on the solid's top."""
        return self.cls in GROUND_CLASSES or self.shape == "plane"


@dataclass
class ImportedWorld:
    """What an SDF world gives the simulator."""

    path: Path
    terrain: HeightGrid
    terrain_class: str
    solids: list[Solid] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)

    def describe(self) -> dict:
        """The `--describe --json` object: terrain, objects (one per collision geometry), skipped models."""
        grid = self.terrain
        x0, x1, y0, y1 = grid.bounds
        terrain = {**grid.source, "class": self.terrain_class, "bounds_m": [x0, x1, y0, y1],
                   "grid": list(grid.z.shape[::-1]), "height_range_m": [float(grid.z.min()), float(grid.z.max())]}
        objects = [{"name": s.name, "part": s.part, "class": s.cls, "shape": s.shape,
                    "pose": [round(v, 6) for v in s.model_pose], "geometry_pose": [round(v, 6) for v in s.pose],
                    "size": s.size} for s in self.solids]
        return {"world": str(self.path), "terrain": terrain, "objects": objects, "skipped": self.skipped}


class _Unresolved(Exception):
    """A geometry of a model that cannot be built (carries why and the URI a stand-in may match)."""

    def __init__(self, why: str, uri: str) -> None:
        super().__init__(why)
        self.why, self.uri = why, uri


def _terrain(models: list[Model], where: str, finder: ModelFinder) -> tuple[HeightGrid, str]:
    """The first heightmap of the world, else its first plane; ConfigError when it has neither."""
    geometries = [(m, g) for m in models for g in m.geometries]
    for model, g in geometries:
        if g.kind == "heightmap":
            try:
                path = finder.find(g.params["uri"], g.base)
            except FileRefused as exc:
                raise ConfigError(f"{where}: model {model.name!r} <heightmap><uri> {g.params['uri']}: {exc}") from None
            if path is None or not path.is_file():
                raise ConfigError(f"{where}: model {model.name!r} <heightmap><uri> {g.params['uri']} is not found "
                                  f"(relative to {g.base})")
            return heightmap_grid(path, g.params["size"], g.params["pos"], g.pose, where), model.name
    for model, g in geometries:
        if g.kind == "plane":
            return plane_grid(g.params["size"], g.pose), model.name
    raise ConfigError(f"{where}: the world has no <heightmap> or <plane> ground")


def _build(model: Model, g: Geometry, finder: ModelFinder, where: str) -> tuple[str, list[float], np.ndarray,
                                                                                np.ndarray]:
    """(shape, size, vertices, triangles) of one geometry; _Unresolved when its mesh cannot be had."""
    if g.kind != "mesh":
        mesh = primitive_mesh(g.kind, g.params)
        return (g.kind, geometry_size(g.kind, g.params), *world_mesh(mesh, g.pose))
    uri = g.params["uri"]
    try:
        path = finder.find(uri, g.base)
    except FileRefused as exc:
        raise _Unresolved(f"<mesh> {uri}: {exc}", uri) from None
    if path is None or not path.is_file():
        raise _Unresolved(f"<mesh> {uri} found nowhere (model path and {g.base})", uri)
    try:
        mesh = load_mesh(path, g.params["scale"], f"{where}: model {model.name!r} collision {g.part!r}")
    except ConfigError as exc:
        raise _Unresolved(str(exc), uri) from None
    return ("mesh", geometry_size("mesh", g.params, mesh), *world_mesh(mesh, g.pose))


def _stand_in_solids(model: Model, uri: str, stand_ins: StandIns, cls: str) -> list[Solid] | None:
    spec = stand_ins.stand_in(uri)
    if spec is None:
        return None
    world_model = pose_matrix(model.pose)
    solids = []
    for k, shape in enumerate(spec.shapes):
        pose = world_model @ pose_matrix(shape.pose)
        params = shape.params()
        vertices, triangles = world_mesh(primitive_mesh(shape.shape, params), pose)
        solids.append(Solid(model.name, f"stand-in {k} ({spec.match})", cls, shape.shape, model.pose, pose_of(pose),
                            geometry_size(shape.shape, params), vertices, triangles))
    return solids


def _model_solids(model: Model, stand_ins: StandIns, finder: ModelFinder, where: str) -> list[Solid]:
    """The solids of one model (its stand-in's where a geometry is unresolved); _Unresolved if none covers it."""
    cls = stand_ins.class_of(model.name, model.materials)
    if model.unresolved:
        solids = _stand_in_solids(model, model.uri, stand_ins, cls)
        if solids is None:
            raise _Unresolved(model.unresolved, model.uri)
        return solids
    solids = []
    try:
        for g in model.geometries:
            if g.kind != "heightmap":
                shape, size, vertices, triangles = _build(model, g, finder, where)
                kind = stand_ins.classes.terrain if g.kind == "plane" else cls      # a plane is more ground
                solids.append(Solid(model.name, g.part, kind, shape, model.pose, pose_of(g.pose), size, vertices,
                                    triangles))
    except _Unresolved as exc:
        fallback = _stand_in_solids(model, exc.uri, stand_ins, cls)
        if fallback is None and model.uri:
            fallback = _stand_in_solids(model, model.uri, stand_ins, cls)
        if fallback is None:
            raise
        return fallback
    return solids


def import_world(path: str | os.PathLike[str], *, model_path: tuple[str, ...] = (),
                 stand_ins: str | os.PathLike[str] | None = None,
                 warn: Callable[[str], None] | None = None, files: FileRule = any_file) -> ImportedWorld:
    """Read an SDF world into terrain and solids; `warn(line)` gets one line per model left out. Every file the
    world names passes `files` first (core/sim/files.py), the model path and stand-ins file given with it too."""
    for folder in (p for entry in model_path for p in entry.split(":") if p):
        admitted(files, folder, "model path")
    finder = ModelFinder(model_path, files)
    world = read_sdf(path, finder)
    where = str(world.path)
    rules = read_stand_ins(None if stand_ins is None else admitted(files, stand_ins, "stand-ins file"))
    terrain, terrain_model = _terrain(world.models, where, finder)
    result = ImportedWorld(world.path, terrain, rules.classes.terrain)
    for model in world.models:
        if model.name == terrain_model:
            continue
        try:
            solids = _model_solids(model, rules, finder, where)
        except _Unresolved as exc:
            result.skipped.append({"name": model.name, "why": exc.why})
            continue
        if solids:
            top = max(float(s.vertices[:, 2].max()) for s in solids)
            ground = float(terrain.height(model.pose[0], model.pose[1]))
            if top < ground - FELL_THROUGH_M:
                result.skipped.append({"name": model.name, "why": f"lies {ground - top:.3g} m below the terrain at "
                                       f"({model.pose[0]:.2f}, {model.pose[1]:.2f}) (fell through in the saved state)"})
                continue
        result.solids.extend(solids)
    if warn is not None:
        for item in result.skipped:
            warn(f"{where}: model {item['name']!r} left out: {item['why']}")
    return result

