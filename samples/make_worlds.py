"""Write the shipped worlds' Gazebo layouts from the reference's facts, so their numbers are reproducible.

    python samples/make_worlds.py [--reference ../shared/worlds/grass_mud/gazebo/reference_worlds.json]

Reads the facts of the reference's two Gazebo worlds (reference_worlds.json, kept outside the project: the
<state> poses of postoffice_with_mud12.world and postoffice_with_mud_view.world) and writes:
  samples/worlds/grass_mud.yaml         its `mud:` block (the rest of the file is kept): mud12's 7 boxes
  samples/worlds/grass_mud_launch.yaml  the launch file's world: its 10 boxes, 21 oak trees and 16 barrels,
                                        with grass_mud.yaml's terrain, robot, scenarios and paper table
Heights are in our frame, whose 0 m is the heightmap's zero (Gazebo z = pos z = -0.1). A mud box (8 x 10 x
0.2 m, centred on its pose) becomes a patch whose top_m is its top plane's height at the pose's (x, y):
z + 0.1 / (cos roll cos pitch) - pos z. Oak trees and barrels become upright trunks sized as the shipped
Gazebo stand-ins give them (samples/worlds/gazebo_stand_ins.yaml), standing at z - pos z; a barrel's tilt is
dropped, and the barrel that fell through the terrain in the saved state is left out, as are the mailbox,
stop sign and post office (no shape without their meshes, as in the SDF import). Positions are rounded to
1 mm and yaws to 0.1 mrad (as world.json gives them), heights to 0.1 mm.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from core.sim.gazebo import read_stand_ins  # noqa: E402

REFERENCE = ROOT.parent.parent / "shared" / "worlds" / "grass_mud" / "gazebo" / "reference_worlds.json"
MUD12 = ROOT / "worlds" / "grass_mud.yaml"
LAUNCH = ROOT / "worlds" / "grass_mud_launch.yaml"
MUD_BOX_M = (8.0, 10.0, 0.2)          # reference_worlds.json mud_box.collision: a box centred on its pose
LAUNCH_HEADER = """\
# The world the reference's launch file loads (postoffice_mud.launch -> postoffice_with_mud_view.world), in the
# workbench's world format: the same terrain as grass_mud.yaml (the same heightmap), its 10 mud boxes at their
# saved poses (tops and tilts), its 21 oak trees and 16 construction barrels as upright trunks. In this layout
# the paper's goal (-4, -16) lies inside a mud box. Written by samples/make_worlds.py from the reference's facts
# (shared worlds/grass_mud/gazebo/reference_worlds.json); edit that script, not this file. Units: m, rad.
"""


def _num(value: float, digits: int) -> str:
    text = f"{round(value, digits) + 0.0:.{digits}f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def mud_block(boxes: list[dict], pos_z: float, layout: str) -> str:
    """The `mud:` block of our world format for a layout's mud boxes (state poses, Gazebo frame)."""
    lines = ["mud:",
             f"  # Written by samples/make_worlds.py from reference_worlds.json (layouts.{layout}): one patch per",
             "  # mud_box (8 x 10 x 0.2 m) at its saved pose; top_m is its top plane's height at center_m above the",
             "  # heightmap's zero (our 0 m), tilted by roll_rad and pitch_rad where the box is. A class layer only:",
             "  # mud shows where the ground is not above the top (the terrain itself is the hills' formula).",
             "  class_name: mud", "  patches:"]
    for box in boxes:
        x, y, z, roll, pitch, yaw = box["pose"]
        top = z + MUD_BOX_M[2] / 2 / (math.cos(roll) * math.cos(pitch)) - pos_z
        fields = [f"center_m: [{_num(x, 3)}, {_num(y, 3)}]", f"yaw_rad: {_num(yaw, 4)}",
                  f"size_m: [{_num(MUD_BOX_M[0], 1)}, {_num(MUD_BOX_M[1], 1)}]", f"top_m: {_num(top, 4)}"]
        if roll or pitch:
            fields += [f"roll_rad: {_num(roll, 6)}", f"pitch_rad: {_num(pitch, 6)}"]
        lines.append(f"    - {{{', '.join(fields)}}}   # {box['name']}")
    return "\n".join(lines) + "\n"


def trees_block(layout: dict, pos_z: float) -> str:
    """The `trees:` block for a layout's oak trees (the trees' size) and barrels (their own), Gazebo frame."""
    rules = read_stand_ins()
    (oak,) = rules.stand_in("model://oak_tree").shapes
    (barrel,) = rules.stand_in("model://construction_barrel").shapes
    lines = ["trees:",
             "  # Written by samples/make_worlds.py: the oak trees and the construction barrels as upright",
             "  # cylinders sized as samples/worlds/gazebo_stand_ins.yaml gives them; base_z_m is the saved pose's",
             "  # z above the heightmap's zero. The barrels' tilts are dropped; the barrel that fell through the",
             "  # terrain is left out.",
             "  class_name: tree", f"  radius_m: {_num(oak.radius_m, 2)}", f"  height_m: {_num(oak.length_m, 2)}",
             "  trunks:"]
    for kind, shape in (("oak_tree", oak), ("construction_barrel", barrel)):
        for item in layout[kind]:
            if item.get("fell_through"):
                continue
            x, y, z = item["pose"][:3]
            base = z - pos_z + shape.pose[2] - shape.length_m / 2
            fields = [f"center_m: [{_num(x, 3)}, {_num(y, 3)}]", f"base_z_m: {_num(base, 4)}"]
            if shape is not oak:
                fields += [f"radius_m: {_num(shape.radius_m, 2)}", f"height_m: {_num(shape.length_m, 2)}"]
            lines.append(f"    - {{{', '.join(fields)}}}   # {item['name']}")
    return "\n".join(lines) + "\n"


def _blocks(text: str) -> tuple[str, dict[str, str]]:
    """(the header comment, {top-level key: its block's text}) of one of our YAML world files."""
    starts = [m.start() for m in re.finditer(r"^[a-z_0-9]+:", text, flags=re.M)]
    blocks = {text[s:text.index(":", s)]: text[s:e] for s, e in zip(starts, [*starts[1:], len(text)], strict=True)}
    return text[:starts[0]], blocks


def render(reference: dict, mud12_text: str) -> dict[Path, str]:
    """The two world files' texts: grass_mud.yaml (`mud12_text` with its mud block rewritten) and the launch one."""
    pos_z = float(reference["terrain"]["pos_m"][2])
    layouts = reference["layouts"]
    header, blocks = _blocks(mud12_text)
    blocks["mud"] = mud_block(layouts["mud12"]["mud_box"], pos_z, "mud12")
    launch = dict(blocks, name="name: grass_mud_launch\n",
                  source='source: "the reference\'s launch world postoffice_with_mud_view.world (10 mud boxes, '
                         '21 oak trees, 16 construction barrels) on the grass-mud terrain"\n',
                  mud=mud_block(layouts["launch_world"]["mud_box"], pos_z, "launch_world"),
                  trees=trees_block(layouts["launch_world"], pos_z))
    return {MUD12: header + "".join(blocks.values()), LAUNCH: LAUNCH_HEADER + "".join(launch.values())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, default=REFERENCE, help="reference_worlds.json to read")
    args = parser.parse_args()
    reference = json.loads(args.reference.read_text())
    for path, text in render(reference, MUD12.read_text()).items():
        path.write_text(text)
        print(f"wrote {path.relative_to(ROOT.parent)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
