"""Gazebo Classic SDF worlds in the simulator: `load_gazebo_world(path)` gives a World like our YAML worlds.

    from core.sim.gazebo import import_world, load_gazebo_world
    imported = import_world("postoffice_with_mud12.world", model_path=("~/models",))
    imported.describe()           # {"terrain": {...}, "objects": [...], "skipped": [...]}
    world = load_gazebo_world("postoffice_with_mud12.world")
"""

from .importer import ImportedWorld, Solid, import_world
from .shapes import DEFAULT_STAND_INS, StandIns, read_stand_ins
from .world import GazeboWorld, load_gazebo_world

__all__ = ["DEFAULT_STAND_INS", "GazeboWorld", "ImportedWorld", "Solid", "StandIns", "import_world",
           "load_gazebo_world", "read_stand_ins"]
