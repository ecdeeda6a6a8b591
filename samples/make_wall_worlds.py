"""Write the wall worlds: flat ground and one 1 m thick, 1.2 m high wall across the straight line to the goal.

    python samples/make_wall_worlds.py

Writes samples/worlds/wall/wall_{2,4,6,10}m.world (Gazebo Classic SDF 1.6, loadable by Gazebo itself: only
static models with inline geometry) and beside each its scenarios, wall_Wm.scenarios.yaml (core/sim/gazebo
reads NAME.scenarios.yaml beside NAME.world). The ground is a 40 x 30 m plane from x = -22 to 18 m, the wall
is centred at the origin, 1 m along x and W m along y. Scenarios: the start 12 m before the wall's centre line
(11.5 m before its face), facing the goal, which lies 8 m behind it at (8, 0); `straight` starts on the line,
`offset_1m` .. `offset_3m` that far to its left (+y). Edit this script, not the files (a test checks they are
what it writes).
"""

from __future__ import annotations

import math
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FOLDER = ROOT / "worlds" / "wall"
WIDTHS_M = (2, 4, 6, 10)
OFFSETS_M = (0, 1, 2, 3)
START_X_M, GOAL_X_M = -12.0, 8.0
THICKNESS_M, HEIGHT_M = 1.0, 1.2

WORLD = """\
<?xml version="1.0"?>
<!-- Flat ground and a {thickness:g} x {width:g} x {height:g} m wall across the straight line from the start
     (x = {start:g}) to the goal (x = {goal:g}). Written by samples/make_wall_worlds.py; scenarios in
     {stem}.scenarios.yaml. Units: m, rad. -->
<sdf version="1.6">
  <world name="{stem}">
    <model name="ground_plane">
      <static>true</static>
      <pose>-2 0 0 0 0 0</pose>
      <link name="link">
        <collision name="collision">
          <geometry><plane><normal>0 0 1</normal><size>40 30</size></plane></geometry>
        </collision>
        <visual name="visual">
          <geometry><plane><normal>0 0 1</normal><size>40 30</size></plane></geometry>
          <material><script><uri>file://media/materials/scripts/gazebo.material</uri><name>Gazebo/Grass</name></script></material>
        </visual>
      </link>
    </model>
    <model name="wall">
      <static>true</static>
      <pose>0 0 {half_height:g} 0 0 0</pose>
      <link name="link">
        <collision name="collision">
          <geometry><box><size>{thickness:g} {width:g} {height:g}</size></box></geometry>
        </collision>
        <visual name="visual">
          <geometry><box><size>{thickness:g} {width:g} {height:g}</size></box></geometry>
          <material><script><uri>file://media/materials/scripts/gazebo.material</uri><name>Gazebo/Grey</name></script></material>
        </visual>
      </link>
    </model>
  </world>
</sdf>
"""


def _scenario(offset_m: float) -> list[str]:
    name = "straight" if offset_m == 0 else f"offset_{offset_m:g}m"
    place = "on the straight line" if offset_m == 0 else f"{offset_m:g} m to the line's left"
    yaw = math.atan2(0.0 - offset_m, GOAL_X_M - START_X_M)
    return [f"  {name}:",
            f"    start: {{x_m: {START_X_M:g}, y_m: {offset_m:g}, yaw_rad: {yaw:.7f}}}",
            f"    goal: {{x_m: {GOAL_X_M:g}, y_m: 0}}",
            f"    note: \"start {place}, facing the goal 8 m behind the wall\""]


def render() -> dict[Path, str]:
    """{path: text} of every wall world and its scenarios file."""
    scenarios = ["# The wall worlds' scenarios (core/sim/gazebo reads NAME.scenarios.yaml beside NAME.world; they",
                 "# replace the base world's). Written by samples/make_wall_worlds.py. Units: m, rad.",
                 "scenarios:"]
    for offset in OFFSETS_M:
        scenarios += _scenario(offset)
    texts = {}
    for width in WIDTHS_M:
        stem = f"wall_{width}m"
        texts[FOLDER / f"{stem}.world"] = WORLD.format(stem=stem, width=width, thickness=THICKNESS_M,
                                                       height=HEIGHT_M, half_height=HEIGHT_M / 2, start=START_X_M,
                                                       goal=GOAL_X_M)
        texts[FOLDER / f"{stem}.scenarios.yaml"] = "\n".join(scenarios) + "\n"
    return texts


def main() -> int:
    """Write the files; print each path."""
    FOLDER.mkdir(parents=True, exist_ok=True)
    for path, text in render().items():
        path.write_text(text)
        print(f"wrote {path.relative_to(ROOT.parent)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
