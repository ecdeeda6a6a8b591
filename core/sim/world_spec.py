"""The world file's schema: terrain, mud, trees, robot, scenarios and the paper's table, validated by pydantic.

`parse_world_spec(data)` turns a mapping read from YAML or JSON into a `WorldSpec`, with one ConfigError naming
every wrong key (`trees.radius_m = -1: ...`, `terrain.hills: missing field`). Units: metres, radians.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config import Config, with_changes
from ..errors import ConfigError
from .profiles import SENSOR_PROFILES

Pair = tuple[float, float]
Positive = Annotated[float, Field(gt=0.0)]
_RIGHT_ANGLE = math.pi / 2      # a patch's top tilts less than this (its height over x, y divides by cos)


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HillSpec(_Spec):
    """One plateau hill of the height formula."""

    center_m: Pair
    semi_axes_m: tuple[float, float] = Field(description="(a, b) semi-axes along the hill's yawed x and y.")
    yaw_rad: float
    height_m: float = Field(gt=0.0)
    edge_width_m: float = Field(gt=0.0)


class TerrainSpec(_Spec):
    """Extent, plateau height and hills of the terrain."""

    x_range_m: Pair
    y_range_m: Pair
    max_height_m: float = Field(gt=0.0)
    class_name: str
    hills: list[HillSpec]


class MudPatchSpec(_Spec):
    """A mud rectangle (a Gazebo mud box seen from above) and the plane of its top.

    The top is the plane through (center_m, top_m) whose upward normal is R e_z, R = Rz(yaw) Ry(pitch) Rx(roll)
    (Gazebo's order): its height at (x, y) is top_m - (n_x (x - cx) + n_y (y - cy)) / n_z. The patch covers the
    rectangle size_m seen from above (a box tilted by angle t covers cos(t) of it: 2 cm less at 0.07 rad).
    """

    center_m: Pair
    yaw_rad: float
    size_m: tuple[Positive, Positive] = Field(description="(along the yawed x axis, along the yawed y axis).")
    top_m: float | None = Field(None, description="Height of the top above the 0 m ground at center_m; "
                                                  "default the mud layer's surface_height_m.")
    roll_rad: float = Field(0.0, gt=-_RIGHT_ANGLE, lt=_RIGHT_ANGLE, description="The top's roll (about x).")
    pitch_rad: float = Field(0.0, gt=-_RIGHT_ANGLE, lt=_RIGHT_ANGLE, description="The top's pitch (about y).")


class MudSpec(_Spec):
    """The mud class layer: patches whose tops lie at their top_m; where the ground rises above a patch's top
    (a hill inside the rectangle) its grass shows."""

    class_name: str
    surface_height_m: float = Field(0.10, description="Top height of the patches that give no top_m, above the "
                                                         "0 m ground (the top of a Gazebo mud_box at z = 0).")
    patches: list[MudPatchSpec]

    def tops_m(self) -> list[float]:
        """Each patch's top height at its centre (m): its own top_m, else surface_height_m."""
        return [self.surface_height_m if p.top_m is None else p.top_m for p in self.patches]


class TrunkSpec(_Spec):
    """One upright cylinder standing at base_z_m: a tree trunk, or another post (a barrel) with its own size."""

    center_m: Pair
    base_z_m: float = 0.0
    radius_m: Positive | None = Field(None, description="Its radius; default the trees' radius_m.")
    height_m: Positive | None = Field(None, description="Its height; default the trees' height_m.")


class TreesSpec(_Spec):
    """Oak trees (and other posts) as upright trunk cylinders."""

    class_name: str
    radius_m: float = Field(gt=0.0)
    height_m: float = Field(gt=0.0)
    trunks: list[TrunkSpec]

    def radii_m(self) -> list[float]:
        """Each trunk's radius (m): its own radius_m, else the trees'."""
        return [self.radius_m if t.radius_m is None else t.radius_m for t in self.trunks]

    def heights_m(self) -> list[float]:
        """Each trunk's height (m): its own height_m, else the trees'."""
        return [self.height_m if t.height_m is None else t.height_m for t in self.trunks]


class RobotSpec(_Spec):
    """The Jackal's footprint and sensor mounts."""

    model: str = ""
    footprint_m: tuple[float, float] = Field(description="(length along x, width along y).")
    base_to_lidar_m: tuple[float, float, float]
    base_to_camera_m: tuple[float, float, float]
    base_height_m: float = Field(ge=0.0, description="Height of the base frame above the ground.")
    lidar: str = ""
    camera: str = ""
    sim_max_speed_mps: float = Field(gt=0.0)
    real_max_speed_mps: float = Field(gt=0.0)


class PoseSpec(_Spec):
    """A planar pose; yaw is optional for goals."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0


class SettingSpec(_Spec):
    """One engine or simulator parameter a paper documents for its simulation, with where it says so."""

    path: str = Field(description="Dotted config path, e.g. planner.k_nav.")
    value: Any
    source: str = Field(min_length=1, description="The citation: where the paper or the reference documents it.")


class ScenarioSpec(_Spec):
    """A start pose and a goal, and the settings documented for the simulation it reproduces."""

    start: PoseSpec
    goal: PoseSpec
    note: str = ""
    settings: list[SettingSpec] = Field(
        default_factory=list, description="Applied over the user's config in this scenario's trials (not over "
                                          "parameters the user set), and shown in the report.")
    sensors: str = Field("ours", description="The sensor profile its trials run with (core/sim/profiles.py), "
                                             "beneath its settings; `vgnav sim --sensors` overrides it.")


class PaperTableSpec(_Spec):
    """The paper's Table I, as printed."""

    trials_per_method: int
    columns: list[str]
    rows: dict[str, list[str]]


class GazeboSourceSpec(_Spec):
    """Where a world imported from a Gazebo SDF file was read from (core/sim/gazebo rebuilds it from there)."""

    world_file: str
    model_path: list[str] = Field(default_factory=list)
    stand_ins: str | None = None


class WorldSpec(_Spec):
    """A world file: terrain, mud, trees, robot, scenarios and the paper's results."""

    name: str
    source: str = ""
    terrain: TerrainSpec
    mud: MudSpec
    trees: TreesSpec
    robot: RobotSpec
    scenarios: dict[str, ScenarioSpec]
    paper_table_1: PaperTableSpec | None = None
    gazebo: GazeboSourceSpec | None = None


def _describe(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err.get("loc", ()))
        if err.get("type") == "extra_forbidden":
            parts.append(f"{where}: unknown field")
        elif err.get("type") == "missing":
            parts.append(f"{where}: missing field")
        else:
            parts.append(f"{where} = {err.get('input')!r}: {err.get('msg', 'invalid')}")
    return "; ".join(parts)


def parse_world_spec(data: Any, *, source: str = "world") -> WorldSpec:
    """Validate a world mapping into a WorldSpec (and each scenario setting against the config); ConfigError
    naming every wrong field otherwise."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping, got {type(data).__name__}")
    try:
        spec = WorldSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_describe(exc)}") from None
    for name, scenario in spec.scenarios.items():
        if scenario.sensors not in SENSOR_PROFILES:
            raise ConfigError(f"{source}: scenarios.{name}.sensors = {scenario.sensors!r}: unknown sensor profile "
                              f"(known: {', '.join(SENSOR_PROFILES)})")
        for setting in scenario.settings:
            try:
                with_changes(Config(), {setting.path: setting.value})
            except ConfigError as exc:
                raise ConfigError(f"{source}: scenarios.{name}.settings {setting.path}: {exc}") from None
    return spec
