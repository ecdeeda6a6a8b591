# Stand-ins and classes for Gazebo worlds read by `vgnav sim --world FILE.world` (core/sim/gazebo).
# Pass your own with --stand-ins FILE; its entries are tried before these (first match wins).
# Units: metres, radians.
#
# stand_ins: a model's <include> URI or a mesh URI (shell-style glob) -> primitives in the model's frame,
#   used where that model or mesh cannot be found in the model path. Shapes: box (size_m: [x, y, z]),
#   cylinder (radius_m, length_m), sphere (radius_m); pose: [x, y, z, roll, pitch, yaw] in the model frame
#   (Gazebo centres a primitive on its pose, so a cylinder standing on the model's origin sits at length / 2).
# classes: a model's class by its visual material script name, else by model-name glob, else `default`.
#   The terrain is `terrain`. mud and grass objects are ground (the robot drives on their top); the rest block.
stand_ins:
  # osrf gazebo_models construction_barrel.dae (inches): body radius 11.7 in, 47 in tall (shared
  # worlds/grass_mud/gazebo/reference_worlds.json); the base flange and handle are left out.
  - match: "model://construction_barrel*"
    shapes:
      - {shape: cylinder, radius_m: 0.30, length_m: 1.19, pose: [0, 0, 0.595, 0, 0, 0]}
  # model://oak_tree: the trunk only, as world.json approximates it (0.35 m radius, 5 m).
  - match: "model://oak_tree*"
    shapes:
      - {shape: cylinder, radius_m: 0.35, length_m: 5.0, pose: [0, 0, 2.5, 0, 0, 0]}
classes:
  terrain: grass
  materials:
    "vrc/mud": mud
  names:
    "mud_box*": mud
    "oak_tree*": tree
  default: obstacle
