# A world of our own that poses the paper's question for tuning: does the robot avoid mud that its camera sees
# and its LiDAR cannot? Flat grass with one mud patch (a class layer: geometrically flat, so G-Nav cannot tell it
# from grass), a plateau hill ahead of the start (high slope) and a few trees. In scenario `mud_behind` the robot
# starts facing the hill, the goal behind it to the left: G-Nav turns to the goal and drives straight through the
# patch, which the camera sees as soon as the robot has turned; grass round the patch's west side leads to the
# goal without mud or high slope. VG-Nav's k_nav decides how it turns: the higher k_nav, the more it prefers LNPs
# inside the camera's view over the goal's direction behind it (paper II-D), the wider its turn. Used by default
# by the Tune tab, `vgnav tune`, `vgnav serve --sim` and the shipped sample (samples/make_samples.py). Units: m, rad.
# Read and validated by core/sim/world_spec.py (unknown keys are errors).
name: mud_detour
source: "ours: flat grass, one mud patch on the straight path from start to goal, a plateau hill ahead of the start"
terrain:
  x_range_m: [-20.0, 20.0]
  y_range_m: [-28.0, 18.0]
  max_height_m: 2.0
  class_name: grass
  hills:
    - {center_m: [1.0, 12.5], semi_axes_m: [6.0, 4.0], yaw_rad: 0.0, height_m: 2.0, edge_width_m: 1.2}
mud:
  # One patch, its top 2 cm above the flat ground: mud where the ground is not above it (all of it here).
  class_name: mud
  patches:
    - {center_m: [-2.45, -5.5], yaw_rad: 0.0, size_m: [4.5, 6.0], top_m: 0.02}
trees:
  class_name: tree
  radius_m: 0.35
  height_m: 5.0
  trunks:
    - {center_m: [8.0, -6.0]}
    - {center_m: [10.0, 5.0]}
    - {center_m: [-13.0, 8.0]}
    - {center_m: [-15.0, -11.0]}
    - {center_m: [7.0, -17.0]}
    - {center_m: [-13.0, -20.0]}
    - {center_m: [2.0, -24.0]}
robot:
  model: "Clearpath Jackal (differential drive)"
  footprint_m: [0.51, 0.43]
  base_to_lidar_m: [0.0, 0.0, 0.322]
  base_to_camera_m: [0.22, 0.0, 0.184]
  base_height_m: 0.07
  lidar: "Velodyne VLP-16: 16 beams at elevations -15..+15 deg every 2 deg, 360 deg azimuth, ~0.2 deg azimuth step at 10 Hz, 100 m range"
  camera: "Intel RealSense D435 front RGB-D: colour stream about 69 x 42 deg field of view; aligned depth"
  sim_max_speed_mps: 1.0
  real_max_speed_mps: 0.5
scenarios:
  mud_behind:
    start: {x_m: 0.0, y_m: 0.0, yaw_rad: 1.5707963}
    goal: {x_m: -8.0, y_m: -22.0, yaw_rad: -1.9}
    note: "the robot faces the hill; the goal lies 23.4 m behind it to the left (far enough that neither goal-mode reading heads straight to it from the start), and the straight path to it crosses 6.4 m of mud (2.7-9.0 m from the start); grass west of the patch leads round it"
