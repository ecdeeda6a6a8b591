# The world the reference's launch file loads (postoffice_mud.launch -> postoffice_with_mud_view.world), in the
# workbench's world format: the same terrain as grass_mud.yaml (the same heightmap), its 10 mud boxes at their
# saved poses (tops and tilts), its 21 oak trees and 16 construction barrels as upright trunks. In this layout
# the paper's goal (-4, -16) lies inside a mud box. Written by samples/make_worlds.py from the reference's facts
# (shared worlds/grass_mud/gazebo/reference_worlds.json); edit that script, not this file. Units: m, rad.
name: grass_mud_launch
source: "the reference's launch world postoffice_with_mud_view.world (10 mud boxes, 21 oak trees, 16 construction barrels) on the grass-mud terrain"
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
  # Written by samples/make_worlds.py from reference_worlds.json (layouts.launch_world): one patch per
  # mud_box (8 x 10 x 0.2 m) at its saved pose; top_m is its top plane's height at center_m above the
  # heightmap's zero (our 0 m), tilted by roll_rad and pitch_rad where the box is. A class layer only:
  # mud shows where the ground is not above the top (the terrain itself is the hills' formula).
  class_name: mud
  patches:
    - {center_m: [-7.042, -9.643], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0, roll_rad: 0.003053, pitch_rad: -0.000788}   # mud_box
    - {center_m: [-1.518, -4.499], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0108}   # mud_box_clone
    - {center_m: [-10.278, 4.256], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.2036, roll_rad: 0.004023, pitch_rad: 0.0}   # mud_box_clone_0_clone
    - {center_m: [-4.674, -4.146], yaw_rad: 0.811, size_m: [8.0, 10.0], top_m: -0.1198, roll_rad: 0.058676, pitch_rad: 0.002538}   # mud_box_clone_0_clone_clone
    - {center_m: [-17.929, 10.671], yaw_rad: 0.8109, size_m: [8.0, 10.0], top_m: -0.0717, roll_rad: -0.057129, pitch_rad: -0.00095}   # mud_box_clone_0_clone_clone_0
    - {center_m: [2.598, -4.239], yaw_rad: 1.3294, size_m: [8.0, 10.0], top_m: 0.0194, roll_rad: -0.000527, pitch_rad: -0.0031}   # mud_box_clone_2
    - {center_m: [-4.356, -12.185], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0047}   # mud_box_clone_clone
    - {center_m: [4.575, -11.134], yaw_rad: 0.8108, size_m: [8.0, 10.0], top_m: 0.0108}   # mud_box_clone_clone_0
    - {center_m: [-0.981, -21.046], yaw_rad: -0.2039, size_m: [8.0, 10.0], top_m: 0.0044}   # mud_box_clone_clone_clone
    - {center_m: [-8.507, -16.74], yaw_rad: 0.9692, size_m: [8.0, 10.0], top_m: 0.0047}   # mud_box_clone_clone_clone_0
trees:
  # Written by samples/make_worlds.py: the oak trees and the construction barrels as upright
  # cylinders sized as samples/worlds/gazebo_stand_ins.yaml gives them; base_z_m is the saved pose's
  # z above the heightmap's zero. The barrels' tilts are dropped; the barrel that fell through the
  # terrain is left out.
  class_name: tree
  radius_m: 0.35
  height_m: 5.0
  trunks:
    - {center_m: [-0.134, -24.01], base_z_m: 0.1}   # oak_tree_10_clone
    - {center_m: [-3.291, -28.704], base_z_m: 0.1}   # oak_tree_10_clone_0
    - {center_m: [1.626, -29.245], base_z_m: 0.1}   # oak_tree_10_clone_1
    - {center_m: [-29.798, 0.559], base_z_m: 0.1}   # oak_tree_5
    - {center_m: [-31.006, 8.305], base_z_m: 0.1}   # oak_tree_5_clone
    - {center_m: [29.788, -30.922], base_z_m: 0.1}   # oak_tree_5_clone_0
    - {center_m: [27.779, -26.973], base_z_m: 0.1}   # oak_tree_5_clone_1
    - {center_m: [21.673, -31.516], base_z_m: 0.1}   # oak_tree_5_clone_2
    - {center_m: [29.836, 10.434], base_z_m: 0.1}   # oak_tree_5_clone_3
    - {center_m: [19.058, 29.593], base_z_m: 0.1}   # oak_tree_5_clone_4
    - {center_m: [-30.75, -31.763], base_z_m: 0.1}   # oak_tree_5_clone_5
    - {center_m: [-25.705, -31.089], base_z_m: 0.1}   # oak_tree_5_clone_6
    - {center_m: [-30.121, -23.934], base_z_m: 0.1}   # oak_tree_5_clone_7
    - {center_m: [-30.049, 29.861], base_z_m: -0.2511}   # oak_tree_6_clone_0
    - {center_m: [31.133, 2.977], base_z_m: 0.1}   # oak_tree_6_clone_1_clone_0
    - {center_m: [-1.895, 31.112], base_z_m: 0.1}   # oak_tree_6_clone_2
    - {center_m: [-24.577, 28.655], base_z_m: 1.9358}   # oak_tree_6_clone_2_clone
    - {center_m: [-20.722, 30.957], base_z_m: 0.9821}   # oak_tree_6_clone_2_clone_clone
    - {center_m: [31.245, 28.844], base_z_m: 0.1}   # oak_tree_clone
    - {center_m: [30.01, 23.495], base_z_m: 0.1}   # oak_tree_clone_0
    - {center_m: [25.507, 27.35], base_z_m: 0.1}   # oak_tree_clone_1
    - {center_m: [-7.652, 1.591], base_z_m: 0.2496, radius_m: 0.3, height_m: 1.19}   # Construction Barrel
    - {center_m: [-12.943, 9.814], base_z_m: 0.1714, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone
    - {center_m: [3.48, -5.272], base_z_m: 0.0221, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone
    - {center_m: [-2.535, -3.302], base_z_m: 0.0145, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_0
    - {center_m: [-3.747, -12.384], base_z_m: 0.0047, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_0_clone
    - {center_m: [3.4, -12.592], base_z_m: 0.026, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_clone
    - {center_m: [-9.415, 19.037], base_z_m: 0.2321, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_clone_0
    - {center_m: [-2.75, 23.767], base_z_m: 0.0746, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_clone_0_clone
    - {center_m: [-10.001, -16.991], base_z_m: 0.0047, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_0_clone_clone_clone
    - {center_m: [-1.624, 12.692], base_z_m: 1.9118, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1
    - {center_m: [-20.228, 2.321], base_z_m: 1.8813, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone
    - {center_m: [0.631, 4.481], base_z_m: 1.8124, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone_1
    - {center_m: [-23.586, 11.825], base_z_m: 0.072, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone_clone
    - {center_m: [-25.814, -3.948], base_z_m: 1.6309, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone_clone_0
    - {center_m: [-23.729, 22.359], base_z_m: 2.0, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone_clone_0_clone
    - {center_m: [13.081, -3.508], base_z_m: 0.0247, radius_m: 0.3, height_m: 1.19}   # Construction Barrel_clone_1_clone_clone_clone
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
