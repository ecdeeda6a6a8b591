"""Collision geometry as world-frame triangle meshes, and the stand-ins and classes a user gives for a world.

Primitives are centred on their pose, as in Gazebo: a box of size (x, y, z), a cylinder of radius r and
length l along its z axis, a sphere of radius r. Meshes are read with trimesh (COLLADA .dae through pycollada,
an optional extra) and scaled by the <mesh> element's scale before the pose.
"""

from __future__ import annotations

import fnmatch
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ...errors import ConfigError

DEFAULT_STAND_INS = Path(__file__).resolve().parents[3] / "samples" / "worlds" / "gazebo_stand_ins.yaml"
GROUND_CLASSES = ("grass", "mud")          # objects of these classes are ground: the robot drives on their top
Pose6 = tuple[float, float, float, float, float, float]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ShapeSpec(_Spec):
    """One primitive of a stand-in, in the model's frame."""

    shape: Literal["box", "cylinder", "sphere"]
    size_m: tuple[float, float, float] | None = Field(None, description="Box size x, y, z.")
    radius_m: float | None = Field(None, gt=0.0)
    length_m: float | None = Field(None, gt=0.0)
    pose: Pose6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def params(self) -> dict:
        """The primitive's parameters as an SDF geometry's (size; radius, length; radius)."""
        need = {"box": ("size_m",), "cylinder": ("radius_m", "length_m"), "sphere": ("radius_m",)}[self.shape]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ConfigError(f"stand-in {self.shape} lacks {', '.join(missing)}")
        if self.shape == "box":
            return {"size": self.size_m}
        if self.shape == "cylinder":
            return {"radius": self.radius_m, "length": self.length_m}
        return {"radius": self.radius_m}


class StandInSpec(_Spec):
    """Primitives replacing a model or mesh whose URI matches `match` (a glob) and cannot be found."""

    match: str = Field(min_length=1)
    shapes: list[ShapeSpec] = Field(min_length=1)


class ClassesSpec(_Spec):
    """How an object's class is chosen: by material script name, then model-name glob, then the default."""

    terrain: str = "grass"
    materials: dict[str, str] = Field(default_factory=dict)
    names: dict[str, str] = Field(default_factory=dict)
    default: str = "obstacle"


class StandIns(_Spec):
    """A stand-ins file: stand-ins first to last, and the classes."""

    stand_ins: list[StandInSpec] = Field(default_factory=list)
    classes: ClassesSpec = ClassesSpec()

    def stand_in(self, uri: str) -> StandInSpec | None:
        """The first stand-in whose glob matches `uri`, or None."""
        return next((s for s in self.stand_ins if fnmatch.fnmatchcase(uri, s.match)), None)

    def class_of(self, name: str, materials: list[str]) -> str:
        """The class of a model by its material script names, then its name, then the default."""
        for material in materials:
            if material in self.classes.materials:
                return self.classes.materials[material]
        return next((c for glob, c in self.classes.names.items() if fnmatch.fnmatchcase(name, glob)),
                    self.classes.default)


def read_stand_ins(path: str | Path | None = None) -> StandIns:
    """The user's stand-ins file merged over the shipped defaults (its stand-ins and class rules tried first, its
    terrain and default class where it gives them); ConfigError naming the file and field."""
    files = [DEFAULT_STAND_INS] if path is None else [Path(path), DEFAULT_STAND_INS]
    parsed = []
    for file in files:
        try:
            data = yaml.safe_load(Path(file).read_text()) or {}
            parsed.append(StandIns.model_validate(data))
        except OSError as exc:
            raise ConfigError(f"{file}: cannot read stand-ins file ({exc.strerror})") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{file}: not valid YAML ({exc})") from None
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first.get("loc", ()))
            raise ConfigError(f"{file}: {where}: {first.get('msg', 'invalid')}") from None
    if len(parsed) == 1:
        return parsed[0]
    user, default = parsed
    mine, shipped = user.classes, default.classes
    given = mine.model_fields_set
    classes = ClassesSpec(terrain=mine.terrain if "terrain" in given else shipped.terrain,
                          materials={**mine.materials, **{k: v for k, v in shipped.materials.items()
                                                          if k not in mine.materials}},
                          names={**mine.names, **{k: v for k, v in shipped.names.items() if k not in mine.names}},
                          default=mine.default if "default" in given else shipped.default)
    return StandIns(stand_ins=[*user.stand_ins, *default.stand_ins], classes=classes)


def primitive_mesh(kind: str, params: dict) -> trimesh.Trimesh:
    """A primitive's triangle mesh in its own frame (m), centred on the origin."""
    if kind == "box":
        return trimesh.creation.box(extents=params["size"])
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=params["radius"], height=params["length"], sections=24)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=params["radius"])
    if kind == "plane":
        (sx, sy), t = params["size"], 1e-3
        return trimesh.creation.box(extents=(sx, sy, t)).apply_translation((0.0, 0.0, -t / 2))
    raise ConfigError(f"no primitive mesh for geometry <{kind}>")


def load_mesh(path: Path, scale: tuple[float, float, float], where: str) -> trimesh.Trimesh:
    """A mesh file as one scaled triangle mesh; ConfigError naming the file when it will not load."""
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except ImportError:
        what = "COLLADA needs pycollada, which is not installed" if path.suffix.lower() == ".dae" else \
            "its reader is not installed"
        raise ConfigError(f"{where}: mesh {path}: {what} (pip install 'vgnav-workbench[collada]' for .dae)") from None
    except Exception as exc:   # trimesh raises many types for a bad file: report it as the user's file
        why = " ".join(str(exc).split())                            # one line, whatever the reader said
        raise ConfigError(f"{where}: mesh {path} will not load ({type(exc).__name__}: {why})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ConfigError(f"{where}: mesh {path} holds no triangles")
    return mesh.apply_scale(np.asarray(scale, dtype=float))


def world_mesh(mesh: trimesh.Trimesh, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 world vertices (m) and (T, 3) int64 triangles of a mesh at pose (4 x 4)."""
    vertices = np.asarray(mesh.vertices, dtype=float) @ pose[:3, :3].T + pose[:3, 3]
    return vertices, np.asarray(mesh.faces, dtype=np.int64)


def geometry_size(kind: str, params: dict, mesh: trimesh.Trimesh | None = None) -> list[float]:
    """What `--describe` reports as a geometry's size (m): box x y z; cylinder r l; sphere r; plane x y; mesh
    extents."""
    if kind in ("box", "plane"):
        return [float(v) for v in params["size"]]
    if kind == "cylinder":
        return [float(params["radius"]), float(params["length"])]
    if kind == "sphere":
        return [float(params["radius"])]
    return [float(v) for v in mesh.extents] if mesh is not None else []
