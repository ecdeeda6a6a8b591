"""The closed loop of the simulated robot, one planning period at a time: shared by the trials and the live sim.

Each `ClosedLoop.step` renders the sensors at the robot's pose, hands the frame to the planner (a Pipeline in
the trials, the session in the live simulation) and then drives one planning period, round(control_rate_hz /
plan_rate_hz) control periods of 1 / control_rate_hz s simulated time each, under the motion law
v = k_a rho - k_b |a|, w = k_c a applied to the held target (the latest selected LNP, or the goal in goal
mode), seen from the robot's pose at every control period and clipped to the simulated robot's limits. When
the planner selects no LNP the last target is kept (the reference's controller keeps its last sub-goal).

After the start and after every control period the loop checks, in this order:

- reached: the robot's base (x, y) is within planner.goal_tolerance_m (m, horizontal) of the goal;
- stuck: over the last stuck_timeout_s of simulated time (W = round(sim.stuck_timeout_s x control_rate_hz)
  control periods, at least one) every base position stayed closer than sim.stuck_radius_m (m) to the
  current one; a robot that does not move at all is stuck after exactly W periods;
- time limit: round(sim.time_limit_s x control_rate_hz) control periods have passed.

The first rule that holds ends the loop with that outcome. The base point also counts the events: it entered
mud when it was once on a mud patch, high slope when it was once on ground steeper than sim.high_slope_deg.
The rules' sim.* parameters (rates, stuck window, time limit, high slope) are read from the config the loop was
built with; the motion law and the goal tolerance from the config of each step (the live simulation's GUI
changes apply at its next planning step).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..config import Config
from ..errors import VGNavError
from ..frame import Frame
from ..lnp import Command, Selection
from ..planner import motion_command
from .profile import Profile
from .simulator import Simulator

Outcome = Literal["goal", "stuck", "time limit"]
Planner = Callable[[Frame], Selection | None]   # the planner's selection for a frame, None when it has none


class LoopEnded(VGNavError):
    """A closed loop that has ended (goal, stuck or time limit) was asked for another step."""


@dataclass(frozen=True)
class Step:
    """What one planning period did: its frame and selection, control periods driven, wall times (ms)."""

    frame: Frame
    selection: Selection | None
    ticks: int                      # control periods driven (fewer than a period's when the loop ended)
    render_ms: float                # wall time of the sensor render
    plan_ms: float                  # wall time of the planner
    outcome: Outcome | None         # how the loop ended in this period, None while it goes on


def track(sim: Simulator, target: Selection | None, config: Config) -> Command:
    """The motion law (m/s, rad/s) applied to a held target (world point) from the robot's current pose."""
    if target is None:
        return Command(0.0, 0.0)
    T_lidar_world = np.linalg.inv(sim.pose @ sim.T_base_lidar)
    local = T_lidar_world[:3, :3] @ target.xyz_world + T_lidar_world[:3, 3]
    azimuth = math.atan2(local[1], local[0])
    rho = math.hypot(local[0], local[1]) if target.kind == "goal" else float(np.linalg.norm(local))
    return motion_command(rho, azimuth, config.motion, max_linear_speed=config.sim.max_speed_mps)


class ClosedLoop:
    """Plans on the simulator's frames and tracks the selection until the goal, stuck or the time limit."""

    def __init__(self, sim: Simulator, plan: Planner, config: Config, *, camera: bool = True) -> None:
        self.sim, self.plan, self.config, self.camera = sim, plan, config, camera
        p = config.sim
        self.plan_every = max(1, round(p.control_rate_hz / p.plan_rate_hz))      # control periods per plan
        self.stuck_window = max(1, round(p.stuck_timeout_s * p.control_rate_hz))  # control periods
        self.tick_limit = int(round(p.time_limit_s * p.control_rate_hz))          # control periods
        self.target: Selection | None = None
        self.plans = 0
        self.no_lnp_plans = 0
        self._rows: list[tuple[float, float, float, float]] = []
        self.mud = self.high_slope = False
        self.profile = Profile()        # render, engine and physics seconds of the steps so far
        self._record()
        self.outcome: Outcome | None = self._end(config)

    # -- one planning period -----------------------------------------------------------------------------------
    def step(self, config: Config | None = None) -> Step:
        """Render, plan and drive one planning period under `config` (default: the loop's); LoopEnded after the end."""
        if self.outcome is not None:
            raise LoopEnded(f"the closed loop has ended ({self.outcome} at t = {self.sim.time:.1f} s); reset it")
        cfg = self.config if config is None else config
        t0 = time.perf_counter()
        frame = self.sim.observe(camera=self.camera)
        t1 = time.perf_counter()
        selection = self.plan(frame)
        t2 = time.perf_counter()
        self.plans += 1
        if selection is not None and selection.moves:
            self.target = selection
        elif selection is None or selection.kind == "none":
            self.no_lnp_plans += 1
        ticks = 0
        while ticks < self.plan_every and self.outcome is None:
            self.sim.advance(track(self.sim, self.target, cfg))
            ticks += 1
            self._record()
            self.outcome = self._end(cfg)
        lidar_s, camera_s = self.sim.render_s
        for part, seconds in (("render_lidar", lidar_s), ("render_camera", camera_s), ("engine", t2 - t1),
                              ("physics", time.perf_counter() - t2)):
            self.profile.add(part, seconds)
        return Step(frame, selection, ticks, (t1 - t0) * 1e3, (t2 - t1) * 1e3, self.outcome)

    def run(self, on_step: Callable[[Step], None] | None = None) -> Outcome:
        """Step until the loop ends; on_step(step) sees every planning period. Returns the outcome."""
        while self.outcome is None:
            step = self.step()
            if on_step is not None:
                on_step(step)
        return self.outcome

    # -- the rules ---------------------------------------------------------------------------------------------
    def _record(self) -> None:
        state, world = self.sim.state, self.sim.world
        self._rows.append((self.sim.time, state.x, state.y, state.yaw))
        self.mud = self.mud or bool(world.in_mud(state.x, state.y))
        self.high_slope = self.high_slope or bool(world.slope_deg(state.x, state.y) > self.config.sim.high_slope_deg)

    def _end(self, config: Config) -> Outcome | None:
        here = self._rows[-1][1:3]
        if self.goal_distance_m <= config.planner.goal_tolerance_m:
            return "goal"
        window = self.stuck_window
        if len(self._rows) > window and \
                max(math.dist(row[1:3], here) for row in self._rows[-window - 1:]) < self.config.sim.stuck_radius_m:
            return "stuck"
        if self.ticks >= self.tick_limit:
            return "time limit"
        return None

    # -- what the loop did -------------------------------------------------------------------------------------
    @property
    def ticks(self) -> int:
        """Control periods driven so far."""
        return len(self._rows) - 1

    @property
    def trajectory(self) -> np.ndarray:
        """(N, 4) rows t (s), x (m), y (m), yaw (rad) of the base: the start, then every control period."""
        return np.asarray(self._rows, dtype=float)

    @property
    def step_lengths_m(self) -> np.ndarray:
        """(N - 1,) horizontal distance (m) the base moved in each control period."""
        xy = self.trajectory[:, 1:3]
        return np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)

    @property
    def path_m(self) -> float:
        """Horizontal path length of the base so far (m)."""
        return float(self.step_lengths_m.sum())

    @property
    def goal_distance_m(self) -> float:
        """Horizontal distance (m) from the base to the goal now."""
        return math.dist(self._rows[-1][1:3], self.sim.goal)
