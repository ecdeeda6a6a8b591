"""The simulated world: plateau-hill terrain, a mud class layer and oak trunks, read from our world file
(its schema: world_spec.py).

Terrain height (world.json's formula; units m, rad):

    h(x, y) = clip(sum_k H_k sigma(-R_k (q_k - 1) / w_k), 0, h_max)

where:
    sigma(z) = 1 / (1 + exp(-z)), the logistic function
    R_k = sqrt(a_k b_k), the hill's mean radius; (a_k, b_k) its semi-axes
    q_k = sqrt(u^2 + v^2), the normalised elliptic radius, with
    u = ( cos(yaw_k)(x - cx_k) + sin(yaw_k)(y - cy_k)) / a_k
    v = (-sin(yaw_k)(x - cx_k) + cos(yaw_k)(y - cy_k)) / b_k
    H_k the hill height, w_k the width of its edge, h_max the plateau height (2 m).

The slope is atan(|grad h|), from the analytic gradient (zero where the clip is active). Mud patches are
rectangles each with the plane of its top (a Gazebo mud box's: height and tilt), a class layer only:
geometrically the ground is unchanged; where the ground rises above a patch's top, its grass shows. Trunks
are upright cylinders, each with its radius and height.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import ConfigError
from .files import FileRule, any_file
from .world_spec import MudPatchSpec, ScenarioSpec, WorldSpec, parse_world_spec

DEFAULT_WORLD = Path(__file__).resolve().parents[2] / "samples" / "worlds" / "grass_mud.yaml"
# The shipped world and scenario that pose the paper's question (G-Nav's straight path crosses mud the camera sees,
# and a way round exists without high slope): the default of tuning (vgnav tune, POST /api/tune, the Tune tab), of
# `vgnav serve --sim` and of the shipped sample. `vgnav sim` keeps the grass-mud world of the paper's Table I.
STUDY_WORLD = DEFAULT_WORLD.parent / "mud_detour.yaml"
STUDY_SCENARIO = "mud_behind"

_MUD_CELL_M = 0.25          # cell of the mud lookup raster (exact test on patch edges and overlaps only)


def _rotations(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.cos(yaw), np.sin(yaw)


def _top_slopes(patches: list[MudPatchSpec]) -> np.ndarray:
    """(P, 2) (dz/dx, dz/dy) of each patch's top plane: -(n_x, n_y) / n_z for n = Rz(yaw) Ry(pitch) Rx(roll) e_z."""
    slopes = np.zeros((len(patches), 2))
    for i, p in enumerate(patches):
        cr, sr, cp, sp = math.cos(p.roll_rad), math.sin(p.roll_rad), math.cos(p.pitch_rad), math.sin(p.pitch_rad)
        bx, by = cr * sp, -sr                                   # Ry(pitch) Rx(roll) e_z, before the yaw
        cy, sy = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
        slopes[i] = -(cy * bx - sy * by) / (cr * cp), -(sy * bx + cy * by) / (cr * cp)
    return slopes


class World:
    """A validated world with vectorised height, slope, class and obstacle queries (all in metres)."""

    def __init__(self, spec: WorldSpec, *, path: str = "") -> None:
        self.spec = spec
        self.path = path
        hills = spec.terrain.hills
        self._hc = np.array([h.center_m for h in hills], dtype=float).reshape(-1, 2)
        self._hab = np.array([h.semi_axes_m for h in hills], dtype=float).reshape(-1, 2)
        self._hcos, self._hsin = _rotations(np.array([h.yaw_rad for h in hills], dtype=float))
        self._hH = np.array([h.height_m for h in hills], dtype=float)
        self._hw = np.array([h.edge_width_m for h in hills], dtype=float)
        self._hR = np.sqrt(self._hab[:, 0] * self._hab[:, 1])
        patches = spec.mud.patches
        self._mc = np.array([p.center_m for p in patches], dtype=float).reshape(-1, 2)
        self._mcos, self._msin = _rotations(np.array([p.yaw_rad for p in patches], dtype=float))
        self._mhalf = np.array([p.size_m for p in patches], dtype=float).reshape(-1, 2) / 2.0
        self._mtop = np.array(spec.mud.tops_m(), dtype=float)
        self._mslope = _top_slopes(patches)
        self._mud_raster: np.ndarray | None = None
        trunks = spec.trees.trunks
        self.trunk_centers = np.array([t.center_m for t in trunks], dtype=float).reshape(-1, 2)
        self.trunk_base_z = np.array([t.base_z_m for t in trunks], dtype=float)
        self.trunk_radii = np.array(spec.trees.radii_m(), dtype=float)
        self.trunk_heights = np.array(spec.trees.heights_m(), dtype=float)

    # -- terrain -----------------------------------------------------------------------------------------
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the terrain, m."""
        (x0, x1), (y0, y1) = self.spec.terrain.x_range_m, self.spec.terrain.y_range_m
        return x0, x1, y0, y1

    def _hill_terms(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        dx = x[..., None] - self._hc[:, 0]
        dy = y[..., None] - self._hc[:, 1]
        u = (self._hcos * dx + self._hsin * dy) / self._hab[:, 0]
        v = (-self._hsin * dx + self._hcos * dy) / self._hab[:, 1]
        q = np.sqrt(u * u + v * v)
        s = 0.5 * (1.0 + np.tanh(-0.5 * self._hR * (q - 1.0) / self._hw))   # sigma(-R (q - 1) / w), no overflow
        return dx, dy, u, v, q, s

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Terrain height h(x, y) (m) at world points (m), any matching shapes."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        *_, s = self._hill_terms(x, y)
        return np.clip((self._hH * s).sum(-1), 0.0, self.spec.terrain.max_height_m)

    def gradient(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Analytic (dh/dx, dh/dy) (m/m) of the terrain; zero where the plateau clip is active."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        _, _, u, v, q, s = self._hill_terms(x, y)
        # d/dq of H sigma(-R (q - 1) / w) = -H s (1 - s) R / w; dq/du = u / q, dq/dv = v / q.
        dh_dq = -self._hH * s * (1.0 - s) * self._hR / self._hw
        q_safe = np.maximum(q, 1e-9)
        dq_dx = (u / q_safe) * self._hcos / self._hab[:, 0] - (v / q_safe) * self._hsin / self._hab[:, 1]
        dq_dy = (u / q_safe) * self._hsin / self._hab[:, 0] + (v / q_safe) * self._hcos / self._hab[:, 1]
        total = (self._hH * s).sum(-1)
        active = (total > 0.0) & (total < self.spec.terrain.max_height_m)
        return np.where(active, (dh_dq * dq_dx).sum(-1), 0.0), np.where(active, (dh_dq * dq_dy).sum(-1), 0.0)

    def slope_deg(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Terrain slope atan(|grad h|) in degrees at world points (m)."""
        gx, gy = self.gradient(x, y)
        return np.degrees(np.arctan(np.hypot(gx, gy)))

    def normal(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Unit upward surface normals (..., 3) of the terrain."""
        gx, gy = self.gradient(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    # -- class layers and obstacles ------------------------------------------------------------------------
    def _plane(self, k: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height (m) of patch k's top plane at world (x, y) (m), matching shapes."""
        return self._mtop[k] + self._mslope[k, 0] * (x - self._mc[k, 0]) + self._mslope[k, 1] * (y - self._mc[k, 1])

    def _top_over(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The highest top (m) of the mud patches holding each world (x, y) (m; boundary included), -inf where
        none does; flat arrays."""
        dx = x - self._mc[:, 0, None]                                    # [P, N], patch-major: long inner loops
        dy = y - self._mc[:, 1, None]
        along = self._mcos[:, None] * dx + self._msin[:, None] * dy
        across = -self._msin[:, None] * dx + self._mcos[:, None] * dy
        inside = (np.abs(along) <= self._mhalf[:, 0, None]) & (np.abs(across) <= self._mhalf[:, 1, None])
        top = self._mtop[:, None] + self._mslope[:, 0, None] * dx + self._mslope[:, 1, None] * dy
        return np.where(inside, top, -np.inf).max(0)

    def in_patch(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """True where world (x, y) (m) lies inside a mud rectangle (boundary included), whatever the ground."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.isfinite(self._top_over(x.ravel(), y.ravel())).reshape(x.shape)

    def _mud_cells(self) -> np.ndarray:
        """Per _MUD_CELL_M cell of the map: k >= 0 wholly inside patch k and clear of the others, -1 clear of
        every patch, -2 otherwise (an edge or an overlap: the exact test); in a border of -2 one cell wide."""
        if self._mud_raster is None:
            x0, x1, y0, y1 = self.bounds
            cx = x0 + (np.arange(int(np.ceil((x1 - x0) / _MUD_CELL_M))) + 0.5) * _MUD_CELL_M
            cy = y0 + (np.arange(int(np.ceil((y1 - y0) / _MUD_CELL_M))) + 0.5) * _MUD_CELL_M
            gx, gy = np.meshgrid(cx, cy)                                   # [rows, cols]
            dx, dy = gx[..., None] - self._mc[:, 0], gy[..., None] - self._mc[:, 1]
            along = np.abs(self._mcos * dx + self._msin * dy) - self._mhalf[:, 0]
            across = np.abs(-self._msin * dx + self._mcos * dy) - self._mhalf[:, 1]
            # Signed distance from each cell centre to each rectangle (negative inside).
            outside = np.hypot(np.maximum(along, 0), np.maximum(across, 0))
            distance = np.where(outside > 0, outside, np.maximum(along, across))
            half_diagonal = _MUD_CELL_M / np.sqrt(2)
            inside, clear = distance < -half_diagonal, distance > half_diagonal       # [rows, cols, P]
            cells = np.full(gx.shape, -2, dtype=np.int16)
            cells[clear.all(-1)] = -1
            single = (inside.sum(-1) == 1) & (inside | clear).all(-1)
            cells[single] = np.argmax(inside, -1)[single]
            self._mud_raster = np.pad(cells, 1, constant_values=-2)
        return self._mud_raster

    def _mud_states(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The `_mud_cells` state of the cell holding each world (x, y) (m); -2 off the map (the exact test)."""
        raster = self._mud_cells()
        rows, cols = raster.shape
        x0, _, y0, _ = self.bounds
        # floor, then clamped onto the border (fmax/fmin also send NaN there): off the map reads -2.
        col = np.fmin(np.fmax(np.floor((x - x0) / _MUD_CELL_M), -1.0), cols - 2.0).astype(np.intp)
        row = np.fmin(np.fmax(np.floor((y - y0) / _MUD_CELL_M), -1.0), rows - 2.0).astype(np.intp)
        return np.take(raster, (row + 1) * cols + (col + 1))

    def in_mud(self, x: np.ndarray | float, y: np.ndarray | float, z: np.ndarray | None = None) -> np.ndarray:
        """True where the ground at world (x, y) (m) is mud: inside a patch (boundary included) and not higher
        than that patch's top there (where a hill rises inside a patch, its grass shows). `z`, the ground's
        height at the points when the caller knows it (a ray's hit), saves evaluating the formula."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        result = np.zeros(x.shape, dtype=bool)
        if len(self._mc) == 0:
            return result
        state = np.asarray(self._mud_states(x, y))
        top = np.full(x.shape, -np.inf)
        one = state >= 0
        top[one] = self._plane(state[one], x[one], y[one])
        exact = state == -2
        top[exact] = self._top_over(x[exact], y[exact])
        candidate = np.isfinite(top)
        ground = self.height(x[candidate], y[candidate]) if z is None else np.broadcast_to(z, x.shape)[candidate]
        result[candidate] = ground <= top[candidate]
        return result

    def mud_corner_heights(self) -> np.ndarray:
        """(P, 4) height (m) of each patch's top at its `mud_corners`."""
        corners = self.mud_corners()
        return self._plane(np.arange(len(corners))[:, None], corners[..., 0], corners[..., 1])

    def mud_corners(self) -> np.ndarray:
        """(P, 4, 2) corners of every mud patch in world x, y (m), counter-clockwise."""
        signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
        local = signs[None] * self._mhalf[:, None, :]
        x = self._mc[:, None, 0] + self._mcos[:, None] * local[..., 0] - self._msin[:, None] * local[..., 1]
        y = self._mc[:, None, 1] + self._msin[:, None] * local[..., 0] + self._mcos[:, None] * local[..., 1]
        return np.stack([x, y], axis=-1)

    def obstacle_clearances(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """(..., K) horizontal distance (m) from world points to each obstacle's footprint (negative inside)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        d = np.hypot(x[..., None] - self.trunk_centers[:, 0], y[..., None] - self.trunk_centers[:, 1])
        return d - self.trunk_radii

    def trunk_clearance(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Horizontal distance (m) from world points to the nearest obstacle footprint (negative inside; inf
        without obstacles)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if len(self.trunk_centers) == 0:
            return np.full(x.shape, np.inf)
        return self.obstacle_clearances(x, y).min(-1)

    def obstacle_outlines(self, segments: int = 48) -> list[np.ndarray]:
        """Each obstacle's footprint seen from above as a (V, 2) counter-clockwise polygon (m): a trunk's circle."""
        angle = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
        unit = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        return [c + r * unit for c, r in zip(self.trunk_centers, self.trunk_radii, strict=True)]

    def obstacle_names(self) -> list[str]:
        """A name for each obstacle, in the order of `obstacle_clearances` (tree i)."""
        return [f"tree {i}" for i in range(len(self.trunk_centers))]

    def inside(self, x: np.ndarray | float, y: np.ndarray | float, margin_m: float = 0.0) -> np.ndarray:
        """True where world points lie on the map, at least margin_m from its edge."""
        x0, x1, y0, y1 = self.bounds
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return (x >= x0 + margin_m) & (x <= x1 - margin_m) & (y >= y0 + margin_m) & (y <= y1 - margin_m)

    @property
    def robot_radius_m(self) -> float:
        """Half the diagonal of the robot's footprint: the clearance it keeps to trunks and the map edge (m)."""
        return float(np.hypot(*self.spec.robot.footprint_m) / 2)

    def class_ids(self, class_names: tuple[str, ...] | list[str]) -> dict[str, int]:
        """Label ids of the world's ground, mud and tree classes in `class_names` order."""
        ids = {}
        for layer in ("terrain", "mud", "trees"):
            name = getattr(self.spec, layer).class_name
            if name not in class_names:
                raise ConfigError(f"sensors.class_names {list(class_names)} lacks the world's class {name!r}")
            ids[layer] = list(class_names).index(name)
        return ids

    def scenario(self, name: str) -> ScenarioSpec:
        """The named start/goal scenario; ConfigError naming the known ones otherwise."""
        if name not in self.spec.scenarios:
            known = ", ".join(sorted(self.spec.scenarios)) or "none"
            raise ConfigError(f"unknown scenario {name!r} in world {self.spec.name!r} (known: {known})")
        return self.spec.scenarios[name]


def shipped_world_for(scenario: str) -> Path:
    """The shipped world that holds `scenario`: the study world, else the grass-mud world (paper_hsg, ...), which
    then names the scenarios it knows when it lacks this one too."""
    for path in (STUDY_WORLD, DEFAULT_WORLD):
        data = yaml.safe_load(path.read_text())
        if scenario in data.get("scenarios", {}):
            return path
    return DEFAULT_WORLD


def world_record(path: str | os.PathLike[str]) -> str:
    """How a study records its world file: '' for the grass-mud world (as studies always did), else its absolute
    path."""
    resolved = Path(path).expanduser().resolve()
    return "" if resolved == DEFAULT_WORLD else str(resolved)


@dataclass(frozen=True)
class WorldFormat:
    """A world file format besides ours, registered by its package (core/sim/gazebo: SDF): `load(path,
    model_path=, stand_ins=, warn=, files=)` reads a file, `rebuild(spec, path=, files=)` makes the World of a spec
    it wrote; the files either reads pass the rule `files` (core/sim/files.py)."""

    load: Callable[..., World]
    rebuild: Callable[..., World]


_FORMATS: dict[str, WorldFormat] = {}          # file suffix -> its format


def register_format(suffixes: tuple[str, ...], world_format: WorldFormat) -> None:
    """Let `load_world` read files with these suffixes (".world") and `world_from_dict` rebuild their specs."""
    for suffix in suffixes:
        _FORMATS[suffix.lower()] = world_format


def _format(path: str | os.PathLike[str]) -> WorldFormat | None:
    return _FORMATS.get(Path(path).suffix.lower())


def world_from_dict(data: Any, *, source: str = "world", files: FileRule = any_file) -> World:
    """Validate a world mapping into a World; ConfigError naming every wrong field otherwise. The files it names
    (a Gazebo source's) pass `files` (core/sim/files.py)."""
    spec = parse_world_spec(data, source=source)
    if spec.gazebo is not None:
        world_format = _format(spec.gazebo.world_file)
        if world_format is None:
            raise ConfigError(f"{source}: gazebo.world_file {spec.gazebo.world_file!r} is no known world format")
        return world_format.rebuild(spec, path=source, files=files)
    return World(spec, path=source)


def load_world(path: str | os.PathLike[str] | None = None, *, model_path: tuple[str, ...] = (),
               stand_ins: str | os.PathLike[str] | None = None, warn: Any = None,
               files: FileRule = any_file) -> World:
    """Read a world file: YAML or JSON in our format (default: the shipped grass-mud world), or one of a
    registered format (core/sim/gazebo: .world, .sdf; model_path, stand_ins, warn(line) per model left out).
    Every file the world names passes `files` first: a world from the network names files in the data folder
    only (core/sim/files.py; the file itself is the caller's to check)."""
    path = Path(DEFAULT_WORLD if path is None else path)
    world_format = _format(path)
    if world_format is not None:
        return world_format.load(path, model_path=model_path, stand_ins=stand_ins, warn=warn, files=files)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read world file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML/JSON ({exc})") from None
    return world_from_dict(data, source=str(path), files=files)
