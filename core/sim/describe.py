"""What a world holds, as `vgnav sim --describe` shows it: terrain, classed objects with poses, models left out."""

from __future__ import annotations

from typing import Any

from .gazebo import GazeboWorld
from .world import World


def describe_world(world: World) -> dict[str, Any]:
    """{"terrain": {...}, "objects": [{"name", "class", "shape", "pose", "size"}...], "skipped": [...]} of a
    world; poses (x, y, z, roll, pitch, yaw) in m and rad, sizes in m."""
    if isinstance(world, GazeboWorld):
        return world.imported.describe()
    spec = world.spec
    mud = [{"name": f"mud patch {i}", "class": spec.mud.class_name, "shape": "patch",
            "pose": [*p.center_m, top, p.roll_rad, p.pitch_rad, p.yaw_rad], "size": list(p.size_m)}
           for i, (p, top) in enumerate(zip(spec.mud.patches, spec.mud.tops_m(), strict=True))]
    trunks = [{"name": f"trunk {i}", "class": spec.trees.class_name, "shape": "cylinder",
               "pose": [*t.center_m, t.base_z_m, 0.0, 0.0, 0.0], "size": [radius, height]}
              for i, (t, radius, height) in enumerate(zip(spec.trees.trunks, spec.trees.radii_m(),
                                                          spec.trees.heights_m(), strict=True))]
    terrain = {"kind": "hills", "class": spec.terrain.class_name, "bounds_m": list(world.bounds),
               "hills": len(spec.terrain.hills), "max_height_m": spec.terrain.max_height_m}
    return {"world": world.path, "terrain": terrain, "objects": mud + trunks, "skipped": []}
