"""The live stepping API: a Jackal in the grass-mud world, driven by commands, observed as `Frame`s.

    sim = Simulator(scenario="paper_hsg")
    frame = sim.reset(seed=0)                 # robot at the scenario's start, sensors rendered
    frame = sim.step((0.5, 0.1))              # one control period (1 / control_rate_hz) of simulated time
    sim.pose                                  # (4, 4) world <- base

Time is simulated, never tied to wall time. `advance` moves the robot without rendering and `observe`
renders without moving, for callers that plan at a lower rate than they control.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from ..config import Config
from ..errors import ConfigError
from ..frame import Frame
from ..lnp import Command
from ..transforms import R_LINK_OPTICAL, make_transform
from .mesh import WorldScene, build_scene
from .robot import Jackal, RobotState
from .sensors import Camera, Lidar
from .world import World, load_world


def scene_for(world: World, config: Config) -> WorldScene:
    """The ray-casting scene of a world with the config's mesh parameters."""
    sim = config.sim
    return build_scene(world, max_cell_m=sim.terrain_max_cell_m, min_cell_m=sim.terrain_min_cell_m,
                       slope_tol_deg=sim.terrain_slope_tol_deg, nthreads=sim.raycast_threads)


def check_pose(world: World, x: float, y: float, what: str) -> None:
    """ConfigError when the robot at (x, y) would be off the map or inside a trunk (what names the pose)."""
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ConfigError(f"{what} ({x}, {y}) is not a finite position")
    x0, x1, y0, y1 = world.bounds
    r = world.robot_radius_m
    if not world.inside(x, y, r):
        raise ConfigError(f"{what} ({x:.2f}, {y:.2f}) is off the map: the robot needs x in "
                          f"[{x0 + r:.2f}, {x1 - r:.2f}] and y in [{y0 + r:.2f}, {y1 - r:.2f}] m")
    if world.trunk_clearance(x, y) < r:
        i = int(np.argmin(world.obstacle_clearances(x, y)))
        cx, cy = world.trunk_centers[i]
        raise ConfigError(f"{what} ({x:.2f}, {y:.2f}) is inside {world.obstacle_names()[i]} at ({cx:.2f}, {cy:.2f}): "
                          f"keep the robot's centre at least {r:.2f} m from its footprint")


def check_goal(world: World, x: float, y: float) -> None:
    """ConfigError when a goal is not a finite point on the map."""
    if not (math.isfinite(x) and math.isfinite(y)) or not world.inside(x, y):
        x0, x1, y0, y1 = world.bounds
        raise ConfigError(f"goal ({x:.2f}, {y:.2f}) is off the map (x in [{x0}, {x1}], y in [{y0}, {y1}] m)")


class Simulator:
    """A simulated Jackal with a VLP-16 and a front RGB-D camera in a world."""

    def __init__(self, world: World | None = None, config: Config | None = None, *, scenario: str = "paper_hsg",
                 start: Sequence[float] | None = None, goal: Sequence[float] | None = None,
                 scene: WorldScene | None = None) -> None:
        self.world = load_world() if world is None else world
        self.config = Config() if config is None else config
        params = self.config.sim
        self.robot = Jackal(self.world, params)
        spec = self.world.scenario(scenario)
        self.scenario = scenario
        self.start = tuple(float(v) for v in (start if start is not None else
                                              (spec.start.x_m, spec.start.y_m, spec.start.yaw_rad)))
        self.goal = np.array(goal if goal is not None else (spec.goal.x_m, spec.goal.y_m), dtype=float)
        if len(self.start) != 3 or self.goal.shape != (2,):
            raise ConfigError("start must be (x, y, yaw) and goal (x, y)")
        check_pose(self.world, self.start[0], self.start[1], "start")
        check_goal(self.world, *self.goal)
        self.class_ids = self.world.class_ids(self.config.sensors.class_names)
        self.scene = scene_for(self.world, self.config) if scene is None else scene
        self.lidar = Lidar(params)
        self.camera = Camera(params)
        mounts = self.world.spec.robot
        self.T_base_lidar = make_transform(None, mounts.base_to_lidar_m)
        self.T_base_camera = make_transform(R_LINK_OPTICAL, mounts.base_to_camera_m)
        self.dt = 1.0 / params.control_rate_hz
        self.render_rgb = True          # whether observe() colours the camera image (False: labels only)
        self.lidar_stride = 1           # observe() casts every lidar_stride-th LiDAR column (the others NaN)
        self.camera_step = 1            # observe() casts every camera_step-th camera row and column (the others empty)
        self.reset(observe=False)

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        """World <- base (4 x 4) of the robot now."""
        return self.robot.pose(self.state)

    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return self._tick * self.dt

    def reset(self, seed: int | Sequence[int] = 0, *, start: Sequence[float] | None = None,
              observe: bool = True) -> Frame | None:
        """Put the robot at rest at `start` (default: the scenario's), seed the sensor noise, render a frame
        (unless observe=False: then None)."""
        x, y, yaw = (float(v) for v in (self.start if start is None else start))
        check_pose(self.world, x, y, "start")
        self.state = RobotState(x, y, math.remainder(yaw, 2 * math.pi))
        self.rng = np.random.default_rng(seed)
        self._tick = 0
        self._frames = 0
        self.blocked = False
        return self.observe() if observe else None

    def advance(self, command: Command | Sequence[float]) -> None:
        """Drive one control period under (v m/s, w rad/s), clipped to the robot's limits."""
        v, w = (command.v, command.w) if isinstance(command, Command) else command
        self.state, self.blocked = self.robot.step(self.state, float(v), float(w), self.dt)
        self._tick += 1

    def step(self, command: Command | Sequence[float]) -> Frame:
        """Drive one control period, then render the sensors."""
        self.advance(command)
        return self.observe()

    # -- sensors -------------------------------------------------------------------------------------------
    def observe(self, *, camera: bool = True) -> Frame:
        """Render the LiDAR and (unless camera=False) the camera at the current pose into a Frame.

        The Frame's stamp is the simulated time; its lidar_points are the organized 16 x C scan, flattened.
        `render_s` then holds the wall times (s) of the LiDAR and the camera render. With `render_rgb` False the
        frame has labels but no RGB image (for a planner whose segmenter reads the labels); with `lidar_stride` k
        only every k-th LiDAR column is cast (for a planner that keeps only those); with `camera_step` k only every
        k-th camera row and column (the others: no return, unlabelled), the full render's values there.
        """
        pose = self.pose
        t0 = time.perf_counter()
        points = self.lidar.scan(self.scene, pose @ self.T_base_lidar, self.rng, stride=self.lidar_stride)
        t1 = time.perf_counter()
        image = self.camera.render(self.scene, self.world, pose @ self.T_base_camera, self.class_ids, self.rng,
                                   rgb=self.render_rgb, step=self.camera_step) if camera else None
        self.render_s = (t1 - t0, time.perf_counter() - t1)
        frame = Frame(lidar_points=points, stamp=self.time, pose=pose,
                      rgb=None if image is None else image.rgb, depth=None if image is None else image.depth,
                      labels=None if image is None else image.labels,
                      class_names=tuple(self.config.sensors.class_names),
                      camera_points=None if image is None else image.points,
                      intrinsics=None if image is None else self.camera.intrinsics,
                      T_base_lidar=self.T_base_lidar, T_base_camera=self.T_base_camera, goal=self.goal,
                      source=f"sim:{self.world.spec.name}/{self.scenario}", index=self._frames,
                      meta={"lidar_shape": self.lidar.shape, "speed_mps": self.state.v,
                            "turn_rate_radps": self.state.w, "blocked": self.blocked})
        self._frames += 1
        return frame
