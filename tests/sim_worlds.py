"""Small hand-built worlds for closed-loop tests: flat ground, mud patches and trunks placed where a test needs them."""

from __future__ import annotations

import math
from collections.abc import Sequence

from core.config import Config, with_changes
from core.sim.world import World, load_world, world_from_dict

FLAT_START = (-6.0, 0.0, 0.0)     # x m, y m, yaw rad: facing east, the goal straight ahead
FLAT_GOAL = (4.0, 0.0)


def quick_config(**changes) -> Config:
    """A coarse mesh, one engine thread, no start jitter, G mode; `changes` as dotted paths with '__' for '.'."""
    base = {"sim.terrain_min_cell_m": 0.25, "sim.terrain_max_cell_m": 1.0, "sim.terrain_slope_tol_deg": 3.0,
            "sim.start_jitter_m": 0.0, "sim.start_jitter_deg": 0.0, "engine.threads": 1, "planner.mode": "G"}
    return with_changes(Config(), base | {k.replace("__", "."): v for k, v in changes.items()})


def flat_world(*, mud: Sequence[tuple[float, float, float, float]] = (),
               trunks: Sequence[tuple[float, float]] = (), start: Sequence[float] = FLAT_START,
               goal: Sequence[float] = FLAT_GOAL) -> World:
    """A flat 24 x 24 m world with mud rectangles (cx, cy, along x, along y; m), trunks (cx, cy; m) and one
    scenario 'ahead' from `start` (x, y, yaw) to `goal` (x, y); the robot and sensors of the shipped world."""
    data = load_world().spec.model_dump(mode="json")
    data.update(name="flat", source="test", paper_table_1=None)
    data["terrain"].update(x_range_m=[-12.0, 12.0], y_range_m=[-12.0, 12.0], hills=[])
    data["mud"]["patches"] = [{"center_m": [cx, cy], "yaw_rad": 0.0, "size_m": [sx, sy]} for cx, cy, sx, sy in mud]
    data["trees"]["trunks"] = [{"center_m": [cx, cy], "base_z_m": 0.0} for cx, cy in trunks]
    data["scenarios"] = {"ahead": {"start": {"x_m": start[0], "y_m": start[1], "yaw_rad": start[2]},
                                   "goal": {"x_m": goal[0], "y_m": goal[1]}}}
    return world_from_dict(data, source="test:flat")


def ring(center: Sequence[float], radius_m: float, count: int) -> list[tuple[float, float]]:
    """`count` trunk centres evenly on a circle (m): a pen the robot cannot leave when they stand close enough."""
    return [(center[0] + radius_m * math.cos(2 * math.pi * k / count),
             center[1] + radius_m * math.sin(2 * math.pi * k / count)) for k in range(count)]


def with_mud_tops(world: World, top_m: float) -> World:
    """The world with every mud patch's top at top_m (m above 0), untilted: the mud reaching up the ground's
    slopes to that height, where the shipped world's millimetre tops lie within the mesh's error of flat ground."""
    data = world.spec.model_dump(mode="json")
    for patch in data["mud"]["patches"]:
        patch.update(top_m=top_m, roll_rad=0.0, pitch_rad=0.0)
    return world_from_dict(data, source=f"{world.path}, mud tops at {top_m} m")
