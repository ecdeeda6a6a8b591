"""Read an SDF world (1.4-1.7, as Gazebo Classic saves it) into models, links and collision geometry.

Poses are composed as Gazebo does on load: world <- model (the <state> block's pose where it names the
model, else the model's or the <include>'s own) <- link <- collision. An <include> of `model://NAME` is
looked up in the model path (folders holding NAME/model.config), then as a folder relative to the world
file; its model.config names the SDF file (default model.sdf). Units: metres, radians.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ...transforms import make_transform, rpy_matrix
from ..files import FileRefused, FileRule, any_file

GEOMETRIES = ("box", "cylinder", "sphere", "plane", "mesh", "heightmap")


@dataclass(frozen=True)
class Geometry:
    """One collision geometry: its kind, parameters (m) and pose in the world frame (4 x 4)."""

    kind: str                      # one of GEOMETRIES
    params: dict                   # size (box, plane), radius, length, uri + scale (mesh), uri + size + pos
    pose: np.ndarray               # world <- geometry
    part: str                      # "link/collision"
    base: Path                     # folder that relative URIs in params are resolved against


@dataclass
class Model:
    """A model of the world: name, world pose (x, y, z, roll, pitch, yaw), collisions, material names."""

    name: str
    pose: tuple[float, ...]
    uri: str = ""                  # the <include>'s URI, "" for an inline model
    geometries: list[Geometry] = field(default_factory=list)
    materials: list[str] = field(default_factory=list)
    unresolved: str = ""           # why an <include> gave no model ("" when it did)


def parse_pose(text: str | None, where: str) -> tuple[float, ...]:
    """Six floats x y z roll pitch yaw (m, rad) of an SDF <pose> text; zeros when absent."""
    if text is None or not text.strip():
        return (0.0,) * 6
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != 6 or not all(np.isfinite(values)):
        raise ConfigError(f"{where}: <pose> {text.strip()!r} is not six numbers x y z roll pitch yaw")
    return values


def element_pose(element: ET.Element, where: str, parent: str = "") -> tuple[float, ...]:
    """The <pose> child of an element (zeros when absent), relative to its parent: a `relative_to` (SDF 1.7)
    or `frame` (1.5-1.6) naming any other frame is refused with a ConfigError."""
    node = element.find("pose")
    if node is None:
        return (0.0,) * 6
    frame = node.get("relative_to") or node.get("frame") or ""
    if frame not in (("", parent) if parent else ("", "world")):
        raise ConfigError(f"{where}: <{element.tag} name={element.get('name', '')!r}> <pose> relative to "
                          f"{frame!r} is not supported (only to its parent)")
    return parse_pose(node.text, where)


def pose_matrix(pose: tuple[float, ...]) -> np.ndarray:
    """World <- frame (4 x 4) of a pose (x, y, z, roll, pitch, yaw); Gazebo's R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return make_transform(rpy_matrix(*pose[3:]), pose[:3])


def pose_of(matrix: np.ndarray) -> tuple[float, ...]:
    """(x, y, z, roll, pitch, yaw) of a 4 x 4 transform (rad, the inverse of `pose_matrix`)."""
    r = matrix[:3, :3]
    pitch = float(np.arcsin(np.clip(-r[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(r[2, 1], r[2, 2]))
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    return (*(float(v) for v in matrix[:3, 3]), roll, pitch, yaw)


def _floats(element: ET.Element, tag: str, count: int, where: str, default: tuple[float, ...] | None = None
            ) -> tuple[float, ...]:
    node = element.find(tag)
    if node is None or not (node.text or "").strip():
        if default is None:
            raise ConfigError(f"{where}: <{element.tag}> lacks <{tag}>")
        return default
    try:
        values = tuple(float(v) for v in node.text.split())
    except ValueError:
        values = ()
    if len(values) != count or not all(np.isfinite(values)):
        raise ConfigError(f"{where}: <{element.tag}><{tag}> {node.text.strip()!r} is not {count} number(s)")
    return values


def _geometry_params(node: ET.Element, where: str) -> tuple[str, dict]:
    """(kind, parameters) of the one child of a <geometry>; ConfigError for an unknown or empty one."""
    children = [c for c in node if isinstance(c.tag, str)]
    if not children:
        raise ConfigError(f"{where}: empty <geometry>")
    shape = children[0]
    kind = shape.tag
    if kind == "box":
        return kind, {"size": _floats(shape, "size", 3, where)}
    if kind == "cylinder":
        return kind, {"radius": _floats(shape, "radius", 1, where)[0], "length": _floats(shape, "length", 1, where)[0]}
    if kind == "sphere":
        return kind, {"radius": _floats(shape, "radius", 1, where)[0]}
    if kind == "plane":
        return kind, {"normal": _floats(shape, "normal", 3, where, (0.0, 0.0, 1.0)),
                      "size": _floats(shape, "size", 2, where, (100.0, 100.0))}
    if kind in ("mesh", "heightmap"):
        uri = (shape.findtext("uri") or "").strip()
        if not uri:
            raise ConfigError(f"{where}: <{kind}> lacks <uri>")
        if kind == "mesh":
            return kind, {"uri": uri, "scale": _floats(shape, "scale", 3, where, (1.0, 1.0, 1.0))}
        return kind, {"uri": uri, "size": _floats(shape, "size", 3, where, (1.0, 1.0, 1.0)),
                      "pos": _floats(shape, "pos", 3, where, (0.0, 0.0, 0.0))}
    raise ConfigError(f"{where}: unknown geometry <{kind}> (known: {', '.join(GEOMETRIES)})")


def _read_model(element: ET.Element, model: Model, base: Path, where: str,
                world_model: np.ndarray | None = None) -> None:
    """Fill `model`'s geometries and materials from a <model> element at world pose `world_model` (default:
    model.pose); nested <model>s are read at their pose in it."""
    world_model = pose_matrix(model.pose) if world_model is None else world_model
    name = element.get("name", "")
    for link in element.findall("link"):
        world_link = world_model @ pose_matrix(element_pose(link, where, name))
        for collision in link.findall("collision"):
            part = f"{link.get('name', '')}/{collision.get('name', '')}"
            node = collision.find("geometry")
            if node is None:
                raise ConfigError(f"{where}: model {model.name!r} collision {part!r} lacks <geometry>")
            kind, params = _geometry_params(node, f"{where}: model {model.name!r} collision {part!r}")
            pose = world_link @ pose_matrix(element_pose(collision, where, link.get("name", "")))
            model.geometries.append(Geometry(kind, params, pose, part, base))
        for script in link.iter("script"):
            material = (script.findtext("name") or "").strip()
            if material and material not in model.materials:
                model.materials.append(material)
    for nested in element.findall("model"):
        _read_model(nested, model, base, where, world_model @ pose_matrix(element_pose(nested, where, name)))


def model_dirs(model_path: tuple[str, ...] = ()) -> tuple[Path, ...]:
    """Folders searched for model://NAME: the given ones, then GAZEBO_MODEL_PATH (colon-separated)."""
    env = tuple(p for p in os.environ.get("GAZEBO_MODEL_PATH", "").split(":") if p)
    parts = [p for entry in model_path for p in entry.split(":") if p]
    return tuple(Path(p).expanduser() for p in (*parts, *env))


class ModelFinder:
    """Where a world's URIs lead: model://NAME in the model path (then GAZEBO_MODEL_PATH), file:// and plain
    paths; each candidate passes `files` (core/sim/files.py) before the file system is asked about it."""

    def __init__(self, model_path: tuple[str, ...] = (), files: FileRule = any_file) -> None:
        self.dirs, self.files = model_dirs(model_path), files

    def find(self, uri: str, base: Path) -> Path | None:
        """The file or folder a model://, file:// or relative URI names, or None where it is found nowhere;
        FileRefused when the rule admits none of the places it could be."""
        if uri.startswith("model://"):
            rest = uri[len("model://"):]
            candidates = [*(d / rest for d in self.dirs), base / rest]
        elif uri.startswith("file://"):
            rest = uri[len("file://"):]
            candidates = [Path(rest)] if Path(rest).is_absolute() else [base / rest, *(d / rest for d in self.dirs)]
        else:
            candidates = [Path(uri)] if Path(uri).is_absolute() else [base / uri]
        refusal: FileRefused | None = None
        admitted = []
        for candidate in candidates:
            try:
                admitted.append(self.files(candidate.absolute()))
            except FileRefused as exc:
                refusal = refusal or exc
        if not admitted and refusal is not None:
            raise refusal
        return next((c for c in admitted if c.exists()), None)


def _model_file(folder: Path) -> Path:
    """The SDF file of a model folder: the last <sdf> its model.config lists, else model.sdf."""
    config = folder / "model.config"
    if config.is_file():
        try:
            root = ET.parse(config).getroot()
        except ET.ParseError as exc:
            raise ConfigError(f"{config}: not valid XML ({exc})") from None
        names = [(s.text or "").strip() for s in root.findall("sdf") if (s.text or "").strip()]
        if names:
            return folder / names[-1]
    return folder / "model.sdf"


def _include(element: ET.Element, base: Path, finder: ModelFinder, where: str) -> tuple[Model, ET.Element | None,
                                                                                         Path]:
    """The model an <include> names (its <name> and <pose> override the included model's)."""
    uri = (element.findtext("uri") or "").strip()
    if not uri:
        raise ConfigError(f"{where}: <include> lacks <uri>")
    name = (element.findtext("name") or "").strip()
    try:
        folder, why = finder.find(uri, base), ""
    except FileRefused as exc:
        folder, why = None, f"<include> {uri}: {exc}"
    if folder is None:
        searched = ", ".join(str(d) for d in finder.dirs) or "no model path"
        model = Model(name or uri.rsplit("/", 1)[-1], (0.0,) * 6, uri=uri,
                      unresolved=why or f"<include> {uri} found nowhere (searched {searched} and {base})")
        return model, None, base
    path = _model_file(folder) if folder.is_dir() else folder
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ConfigError(f"{path}: cannot read the model of <include> {uri} ({exc})") from None
    inner = root if root.tag == "model" else root.find("model")
    if inner is None:
        raise ConfigError(f"{path}: <include> {uri} holds no <model>")
    pose = element_pose(element if element.find("pose") is not None else inner, where)
    return Model(name or inner.get("name", uri), pose, uri=uri), inner, path.parent


@dataclass
class SdfWorld:
    """The models of one SDF world file, at their load-time poses."""

    path: Path
    models: list[Model]


def read_sdf(path: str | os.PathLike[str], finder: ModelFinder | None = None) -> SdfWorld:
    """Parse an SDF world file, its includes found by `finder` (default: anywhere, GAZEBO_MODEL_PATH); ConfigError
    naming the file and element for malformed input."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ConfigError(f"{path}: not valid XML ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read world file ({exc.strerror})") from None
    world = root.find("world") if root.tag == "sdf" else None
    if world is None:
        raise ConfigError(f"{path}: no <sdf><world> element")
    where, base, finder = str(path), path.parent, finder or ModelFinder()
    states = {m.get("name", ""): m.findtext("pose") for state in world.findall("state")
              for m in state.findall("model")}
    models: list[Model] = []
    for element in world:
        if element.tag == "model":
            model, inner, model_base = Model(element.get("name", ""), (0.0,) * 6), element, base
            model.pose = element_pose(element, where)
        elif element.tag == "include":
            model, inner, model_base = _include(element, base, finder, where)
        else:
            continue
        if states.get(model.name) is not None:
            model.pose = parse_pose(states[model.name], f"{where}: <state> model {model.name!r}")
        if inner is not None:
            _read_model(inner, model, model_base, where)
        models.append(model)
    return SdfWorld(path, models)
