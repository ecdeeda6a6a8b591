"""The grass-mud simulator: terrain mesh, sensors, robot and trials (used by `core.sim`, not by the engine)."""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import model_validator

from ._fields import Section, param


class SimParams(Section):
    """Simulated world mesh, sensors, robot and closed-loop trials."""

    groups: ClassVar[dict[str, bool]] = {"terrain": False, "lidar": False, "camera": False, "robot": False,
                                         "trials": False}

    # --- terrain mesh
    terrain_max_cell_m: float = param(1.0, ge=0.01, le=10.0, step=0.05, unit="m", group="terrain",
                                      help="Coarsest cell of the adaptive terrain mesh (flat ground).")
    terrain_min_cell_m: float = param(0.03, ge=0.01, le=10.0, step=0.01, unit="m", group="terrain",
                                      help="Finest cell of the adaptive terrain mesh (the steepest hill edges); "
                                           "set equal to the coarsest for a regular grid.")
    terrain_slope_tol_deg: float = param(0.5, gt=0.0, le=45.0, step=0.1, unit="deg", group="terrain",
                                         help="Cells are split until every triangle's slope is this close to "
                                              "the terrain formula's.")
    raycast_threads: int = param(0, ge=0, le=256, step=1, group="terrain",
                                 help="open3d ray-casting threads; 0 lets open3d choose (one per core).")
    # --- LiDAR
    lidar_azimuth_step_deg: float = param(0.2, ge=0.05, le=5.0, step=0.05, unit="deg", group="lidar",
                                          help="Azimuth step of the simulated VLP-16 (1,800 columns at 0.2).")
    lidar_range_noise_m: float = param(0.01, ge=0.0, le=1.0, step=0.005, unit="m", group="lidar",
                                       help="Standard deviation of the simulated LiDAR range noise.")
    lidar_max_range_m: float = param(100.0, gt=0.0, le=1000.0, step=1.0, unit="m", group="lidar",
                                     help="Returns farther than this are dropped (the VLP-16's 100 m).")
    # --- camera
    camera_width_px: int = param(320, ge=8, le=4096, step=8, unit="px", group="camera",
                                 help="Width of the simulated RGB-D images.")
    camera_height_px: int = param(240, ge=8, le=4096, step=8, unit="px", group="camera",
                                  help="Height of the simulated RGB-D images.")
    camera_hfov_deg: float = param(69.0, gt=1.0, lt=179.0, step=1.0, unit="deg", group="camera",
                                   help="Horizontal field of view (the D435 colour stream: 69).")
    camera_vfov_deg: float = param(42.0, gt=1.0, lt=179.0, step=1.0, unit="deg", group="camera",
                                   help="Vertical field of view (the D435 colour stream: 42).")
    camera_depth_min_m: float = param(0.3, ge=0.0, le=100.0, step=0.05, unit="m", group="camera",
                                      help="Depth nearer than this is no return (0 in the depth image).")
    camera_depth_max_m: float = param(10.0, gt=0.0, le=1000.0, step=0.5, unit="m", group="camera",
                                      help="Depth farther than this is no return (0 in the depth image).")
    camera_depth_noise_m: float = param(0.002, ge=0.0, le=1.0, step=0.001, unit="m", group="camera",
                                        help="Depth noise standard deviation at 1 m; grows with depth squared "
                                             "as a stereo camera's does.")
    camera_rgb_noise: float = param(4.0, ge=0.0, le=100.0, step=0.5, group="camera",
                                    help="Per-pixel colour noise standard deviation (grey levels of 255).")
    camera_texture: float = param(12.0, ge=0.0, le=100.0, step=0.5, group="camera",
                                  help="Standard deviation of the world-fixed surface texture (grey levels).")
    camera_shading: float = param(0.25, ge=0.0, le=1.0, step=0.05, group="camera",
                                  help="Strength of the sun shading of slopes (0 = flat colours).")
    # --- robot
    max_speed_mps: float = param(1.0, gt=0.0, le=5.0, step=0.1, unit="m/s", group="robot",
                                 help="Speed limit of the simulated Jackal (the paper's simulation: 1.0); the "
                                      "motion law's commands are clipped to it instead of motion.max_linear_speed.")
    max_angular_speed_radps: float = param(1.0, gt=0.0, le=10.0, step=0.1, unit="rad/s", group="robot",
                                           help="Turn-rate limit of the simulated Jackal.")
    max_linear_accel_mps2: float = param(1.0, gt=0.0, le=50.0, step=0.1, unit="m/s^2", group="robot",
                                         help="Linear acceleration limit of the simulated Jackal.")
    max_angular_accel_radps2: float = param(2.0, gt=0.0, le=100.0, step=0.1, unit="rad/s^2", group="robot",
                                            help="Angular acceleration limit of the simulated Jackal.")
    climb_limit_deg: float = param(20.0, gt=0.0, le=90.0, step=1.0, unit="deg", group="robot",
                                   help="The simulated robot cannot climb ground steeper than this along its direction "
                                        "of travel (it can still turn, back off or cross the slope).")
    max_step_m: float = param(0.076, ge=0.0, le=1.0, step=0.005, unit="m", group="robot",
                              help="Highest step edge (a box's edge, a kerb) the simulated robot drives up between "
                                   "ground it may drive on: 0.78 x the Jackal's 0.098 m wheel radius, the quasi-"
                                   "static limit of its four driven wheels at friction 0.5 (docs/gazebo.md).")
    contact: Literal["slide", "stop"] = param(
        "slide", group="robot",
        help="What a step into an obstacle, the map edge or too steep ground does: slide keeps its part along the "
             "face (as Gazebo's contact lets the robot scrape along a wall), stop cancels it (the robot only turns "
             "on the spot until it heads away).")
    control_rate_hz: float = param(10.0, ge=1.0, le=200.0, step=1.0, unit="Hz", group="robot",
                                   help="Control rate in simulated time: the robot's command is updated, from "
                                        "the latest selected LNP, this often.")
    plan_rate_hz: float = param(5.0, ge=0.1, le=200.0, step=0.5, unit="Hz", group="robot",
                                help="Planning rate in simulated time: sensors are rendered and the engine runs "
                                     "this often (the reference's motion controller: 5 Hz); at most the "
                                     "control rate.")
    # --- trials
    trials: int = param(15, ge=1, le=10000, step=1, group="trials",
                        help="Trials per method (the paper's Table I: 15).")
    seed: int = param(0, ge=0, le=2**31 - 1, step=1, group="trials",
                      help="Base seed; trial i of a run uses the seeds (seed, i).")
    workers: int = param(1, ge=1, le=64, step=1, group="trials",
                         help="Trials run in this many parallel processes.")
    time_limit_s: float = param(150.0, gt=0.0, le=3600.0, step=10.0, unit="s", group="trials",
                                help="A trial that has not reached the goal after this simulated time fails.")
    stuck_timeout_s: float = param(10.0, gt=0.0, le=600.0, step=1.0, unit="s", group="trials",
                                   help="A trial ends as stuck when the robot stayed within stuck_radius_m of "
                                        "one place for this long.")
    stuck_radius_m: float = param(0.5, gt=0.0, le=10.0, step=0.1, unit="m", group="trials",
                                  help="See stuck_timeout_s.")
    high_slope_deg: float = param(15.0, gt=0.0, le=90.0, step=1.0, unit="deg", group="trials",
                                  help="Ground steeper than this is high-slope grass (the 'avoid slope' metric).")
    start_jitter_m: float = param(0.3, ge=0.0, le=5.0, step=0.05, unit="m", group="trials",
                                  help="Each trial's start x and y are offset by up to this (uniform).")
    start_jitter_deg: float = param(3.0, ge=0.0, le=180.0, step=0.5, unit="deg", group="trials",
                                    help="Each trial's start heading is offset by up to this (uniform).")

    @model_validator(mode="after")
    def _consistent(self) -> SimParams:
        if self.terrain_min_cell_m > self.terrain_max_cell_m:
            raise ValueError(f"terrain_min_cell_m ({self.terrain_min_cell_m}) must be <= terrain_max_cell_m "
                             f"({self.terrain_max_cell_m})")
        if self.camera_depth_max_m <= self.camera_depth_min_m:
            raise ValueError(f"camera_depth_max_m ({self.camera_depth_max_m}) must be > camera_depth_min_m "
                             f"({self.camera_depth_min_m})")
        if self.plan_rate_hz > self.control_rate_hz:
            raise ValueError(f"plan_rate_hz ({self.plan_rate_hz}) must be <= control_rate_hz "
                             f"({self.control_rate_hz})")
        return self
