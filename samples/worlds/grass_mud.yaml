# The grass-mud world of the paper's simulation (IROS 2024, Table I), in the workbench's world format.
# Facts carried over from the reconstruction of the paper's Gazebo world (shared worlds/grass_mud/world.json):
# six plateau hills, seven 8 x 10 m mud patches (a class layer), oak trunks, the Jackal's mounts, the paper's
# start and goal; and, per scenario, the settings the paper documents for its simulation (applied over the
# config's reference defaults, shown in every report). The patches' tops and tilts are the boxes' of
# postoffice_with_mud12.world, written by samples/make_worlds.py. Units: metres, radians. Read and validated
# by core/sim/world_spec.py (unknown keys are errors).
name: grass_mud
source: "reconstructed from the Gazebo world of the paper's grass-mud simulation (heightmap terrain, 7 mud patches of 8 x 10 m, oak trees)"
terrain:
  # h(x, y) = clip(sum_k H_k / (1 + exp(R_k (q_k - 1) / w_k)), 0, max_height), R_k = sqrt(a_k b_k),
  # q_k = |((x, y) - c_k) rotated by -yaw_k, divided by (a_k, b_k)|; flat at 0 elsewhere.
  x_range_m: [-32.5, 32.5]
  y_range_m: [-32.5, 32.5]
  max_height_m: 2.0
  class_name: grass
  # The six hills are a least-squares fit to the original world's 65 x 65 heightmap (a data file kept outside
  # the project): mean height error 0.047 m, slope > 15 deg mask agreement 95.6 %.
  hills:
    - {center_m: [-18.51, 25.13], semi_axes_m: [15.12, 7.4], yaw_rad: 0.391, height_m: 2.02, edge_width_m: 1.199}
    - {center_m: [6.84, 28.07], semi_axes_m: [5.27, 4.82], yaw_rad: 0.181, height_m: 2.021, edge_width_m: 1.242}
    - {center_m: [-1.01, 9.29], semi_axes_m: [8.15, 7.63], yaw_rad: -0.239, height_m: 1.939, edge_width_m: 1.213}
    - {center_m: [-21.4, -0.89], semi_axes_m: [8.14, 7.59], yaw_rad: -0.193, height_m: 1.966, edge_width_m: 1.313}
    - {center_m: [27.44, -10.09], semi_axes_m: [7.58, 8.21], yaw_rad: -5.528, height_m: 2.341, edge_width_m: 1.142}
    - {center_m: [10.89, -19.39], semi_axes_m: [7.36, 8.08], yaw_rad: 0.081, height_m: 1.992, edge_width_m: 0.648}
mud:
  # Written by samples/make_worlds.py from reference_worlds.json (layouts.mud12): one patch per
  # mud_box (8 x 10 x 0.2 m) at its saved pose; top_m is its top plane's height at center_m above the
  # heightmap's zero (our 0 m), tilted by roll_rad and pitch_rad where the box is. A class layer only:
  # mud shows where the ground is not above the top (the terrain itself is the hills' formula).
  class_name: mud
  patches:
    - {center_m: [-7.39, -8.264], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0052}   # mud_box
    - {center_m: [-0.691, -7.088], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0064}   # mud_box_clone
    - {center_m: [-3.804, 1.077], yaw_rad: 2.5461, size_m: [8.0, 10.0], top_m: 0.0235, roll_rad: -0.003744, pitch_rad: -0.023004}   # mud_box_clone_0
    - {center_m: [-4.841, -0.507], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0014}   # mud_box_clone_0_clone
    - {center_m: [-13.076, 10.38], yaw_rad: 2.0376, size_m: [8.0, 10.0], top_m: 0.0355, roll_rad: -0.010035, pitch_rad: -0.002014}   # mud_box_clone_0_clone_0
    - {center_m: [-2.554, -1.138], yaw_rad: 0.1341, size_m: [8.0, 10.0], top_m: 0.2655, roll_rad: 0.029581, pitch_rad: -0.066563}   # mud_box_clone_0_clone_clone
    - {center_m: [12.916, -8.317], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0064}   # mud_box_clone_2
trees:
  # Oak trees approximated by upright trunk cylinders standing on base_z_m.
  class_name: tree
  radius_m: 0.35
  height_m: 5.0
  trunks:
    - {center_m: [15.186, -30.199], base_z_m: 0.0}
    - {center_m: [4.631, -31.251], base_z_m: 0.0}
    - {center_m: [-26.225, -7.463], base_z_m: 0.732}
    - {center_m: [-29.312, -0.751], base_z_m: 0.0}
    - {center_m: [-18.698, 20.894], base_z_m: 0.0}
    - {center_m: [-29.357, -12.106], base_z_m: 0.0}
    - {center_m: [14.521, -19.594], base_z_m: 0.0}
    - {center_m: [-27.719, 23.107], base_z_m: 0.0}
    - {center_m: [-23.728, 27.887], base_z_m: 0.0}
    - {center_m: [-26.325, 17.339], base_z_m: 0.0}
    - {center_m: [-28.536, 13.342], base_z_m: 0.0}
    - {center_m: [31.133, 2.977], base_z_m: 0.0}
    - {center_m: [2.393, -5.187], base_z_m: 0.0}
    - {center_m: [-1.895, 31.112], base_z_m: 0.0}
    - {center_m: [11.432, -24.113], base_z_m: 0.0}
    - {center_m: [10.141, -27.855], base_z_m: 0.0}
    - {center_m: [17.739, -24.559], base_z_m: 0.0}
    - {center_m: [31.245, 28.844], base_z_m: 0.0}
    - {center_m: [30.01, 23.495], base_z_m: 0.0}
    - {center_m: [25.507, 27.35], base_z_m: 0.0}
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
  paper_hsg:
    start: {x_m: 15.0, y_m: -4.0, yaw_rad: -1.5707963}
    goal: {x_m: -4.0, y_m: -16.0, yaw_rad: 3.1415927}
    note: "the paper's start and goal poses (x, y, yaw); the robot initially faces the high-slope grass (HSG) and a mud area lies on the straight path to the goal"
    settings:
      # k_nav > 0.5 in the simulation: the paper's Fig. 5 caption; its real-robot Fig. 6 caption says K_nav = 0.5, and
      # the reference's vg_nav.yaml carries "k_nav: 0.5 #0.7" (0.5 the real-robot value, 0.7 the other one).
      - {path: planner.k_nav, value: 0.7, source: "paper Fig. 5 caption (k_nav > 0.5 in simulation); reference vg_nav.yaml 'k_nav: 0.5 #0.7'"}
  paper_flat:
    start: {x_m: 15.0, y_m: -4.0, yaw_rad: 3.1415927}
    goal: {x_m: -4.0, y_m: -16.0, yaw_rad: 3.1415927}
    note: "same start position re-oriented to face flat terrain (the paper's V-Nav:Flat case; the paper gives no heading, this one faces west over flat grass)"
    settings:
      # k_nav > 0.5 in the simulation: the paper's Fig. 5 caption; its real-robot Fig. 6 caption says K_nav = 0.5, and
      # the reference's vg_nav.yaml carries "k_nav: 0.5 #0.7" (0.5 the real-robot value, 0.7 the other one).
      - {path: planner.k_nav, value: 0.7, source: "paper Fig. 5 caption (k_nav > 0.5 in simulation); reference vg_nav.yaml 'k_nav: 0.5 #0.7'"}
  mud_lobe:
    start: {x_m: -11.0, y_m: -7.0, yaw_rad: -0.5880026}
    goal: {x_m: 1.0, y_m: -15.0, yaw_rad: -0.5880026}
    note: "a 14.4 m drive of our own, facing the goal, with mud on its straight line: 4.6 m of it in this world (the south-west lobe of the central mud, grass round its tip), 7.4 m in postoffice_with_mud12.world, 9.4 m in the launch layout; no documented settings (reference defaults)"
  launch_detour:
    start: {x_m: -13.0, y_m: -7.0, yaw_rad: -1.1777383}
    goal: {x_m: -4.5, y_m: -27.5, yaw_rad: -1.1777383}
    note: "the launch world's test of mud avoidance (its paper goal lies inside a mud box): 22.2 m from the central mud's west side to past its south-west lobe, facing the goal; 14.6 m of the straight line is mud in postoffice_with_mud_view.world (from 2.6 m on, in the camera's view from the start), 11.6 m in grass_mud_launch.yaml, none in the mud12 layouts; a mud-free route round the lobe's west side keeps 0.5 m from mud and under 10 deg of slope, 25.5 m (scripts/scenario_route.py); no documented settings (reference defaults)"
  lobe_reverse:
    start: {x_m: 1.0, y_m: -15.0, yaw_rad: 2.5535901}
    goal: {x_m: -11.0, y_m: -7.0, yaw_rad: 2.5535901}
    note: "mud_lobe driven the other way, facing the goal: for tuning the evidence-aware planner on a drive that is not one of Table I's (docs/evidence_nav.md); no documented settings (reference defaults)"
paper_table_1:
  trials_per_method: 15
  columns: [path_m, avg_vmax_mps, avoid_mud, avoid_slope]
  rows:
    G-Nav: ["22.54 +/- 0.15", "1.06 +/- 0.10", "0%", "100%"]
    V-Nav:HSG: ["-", "-", "-", "0%"]
    V-Nav:Flat: ["33.01 +/- 0.30", "0.30 +/- 0.01", "80%", "-"]
    VG-Nav: ["29.21 +/- 0.46", "1.03 +/- 0.06", "100%", "100%"]
