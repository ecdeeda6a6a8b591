"""The world file's schema: terrain, mud, trees, robot, scenarios and the paper's table, validated by pydantic.

`parse_world_spec(data)` turns a mapping read from YAML or JSON into a `WorldSpec`, with one ConfigError naming
every wrong key (`trees.radius_m = -1: ...`, `terrain.hills: missing field`). Units: metres, radians.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config import Config, with_changes
from ..errors import ConfigError

Pair = tuple[float, float]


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
    """A flat mud rectangle lying on the terrain."""

    center_m: Pair
    yaw_rad: float
    size_m: tuple[float, float] = Field(description="(along the yawed x axis, along the yawed y axis).")


class MudSpec(_Spec):
    """The mud class layer: flat patches at surface_height_m; a hill rising above that inside a patch shows grass."""

    class_name: str
    surface_height_m: float = Field(0.10, description="Height of the flat patches above the 0 m ground "
                                                         "(the top of a Gazebo mud_box at z = 0).")
    patches: list[MudPatchSpec]


class TrunkSpec(_Spec):
    """One tree trunk standing at base_z_m."""

    center_m: Pair
    base_z_m: float = 0.0


class TreesSpec(_Spec):
    """Oak trees as upright trunk cylinders."""

    class_name: str
    radius_m: float = Field(gt=0.0)
    height_m: float = Field(gt=0.0)
    trunks: list[TrunkSpec]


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
        for setting in scenario.settings:
            try:
                with_changes(Config(), {setting.path: setting.value})
            except ConfigError as exc:
                raise ConfigError(f"{source}: scenarios.{name}.settings {setting.path}: {exc}") from None
    return spec
