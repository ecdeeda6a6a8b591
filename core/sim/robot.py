"""A differential-drive Jackal on the terrain: kinematics, limits, its pose on the ground, what blocks it."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..config import SimParams
from ..transforms import make_transform, rpy_matrix
from .world import World


@dataclass(frozen=True)
class RobotState:
    """Planar state: position x, y (m), heading yaw (rad), speeds v (m/s along the heading), w (rad/s)."""

    x: float
    y: float
    yaw: float
    v: float = 0.0
    w: float = 0.0


class Jackal:
    """Unicycle kinematics with speed and acceleration limits; cannot climb past the climb limit or a step."""

    def __init__(self, world: World, params: SimParams) -> None:
        self.world = world
        self.params = params
        length, width = world.spec.robot.footprint_m
        self.half = (length / 2, width / 2)
        self.radius_m = world.robot_radius_m              # clearance kept to trunks and the map edge
        self.base_height_m = world.spec.robot.base_height_m
        self._climb_tan = math.tan(math.radians(params.climb_limit_deg))

    def clip(self, v: float, w: float) -> tuple[float, float]:
        """A command (m/s, rad/s) clipped to the simulated robot's speed limits."""
        p = self.params
        return (min(max(v, -p.max_speed_mps), p.max_speed_mps),
                min(max(w, -p.max_angular_speed_radps), p.max_angular_speed_radps))

    def free(self, x: float, y: float) -> bool:
        """True when the robot's footprint circle at (x, y) is on the map and clear of every trunk."""
        return bool(self.world.inside(x, y, self.radius_m)) and bool(self.world.trunk_clearance(x, y) >= self.radius_m)

    def _too_steep(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """True when moving from (x0, y0) to (x1, y1) (m) climbs more than the robot can (see `step`)."""
        run = math.hypot(x1 - x0, y1 - y0)
        rise = float(self.world.height(x1, y1)) - float(self.world.height(x0, y0))
        allowed = self._climb_tan * run
        if rise <= allowed:
            return False
        # Steeper than the climb limit: an edge the wheels climb when it is no higher than max_step_m and the
        # ground on both sides of it is within the climb limit along the move; otherwise a slope too steep.
        gx, gy = self.world.gradient(np.array([x0, x1]), np.array([y0, y1]))
        grades = (gx * (x1 - x0) + gy * (y1 - y0)) / run
        return bool(grades.max() > self._climb_tan) or rise > max(allowed, self.params.max_step_m)

    def step(self, state: RobotState, v_cmd: float, w_cmd: float, dt: float) -> tuple[RobotState, bool]:
        """Advance dt seconds under a command (clipped, acceleration-limited); also return whether it was blocked.

        Blocked (the wheels turn, the robot does not move) when the next position is off the map, inside a
        trunk's clearance or when the step climbs steeper than the climb limit (its grade along the direction
        of travel: a robot may cross a steep slope along its contour, not up it); it can still turn in place.
        An edge between two surfaces within the climb limit (a mud box's side) is climbed up to max_step_m.
        """
        p = self.params
        v_cmd, w_cmd = self.clip(v_cmd, w_cmd)
        substeps = max(1, math.ceil(dt / 0.02))
        h = dt / substeps
        x, y, yaw, v, w = state.x, state.y, state.yaw, state.v, state.w
        blocked = False
        for _ in range(substeps):
            v0, w0 = v, w
            v += min(max(v_cmd - v, -p.max_linear_accel_mps2 * h), p.max_linear_accel_mps2 * h)
            w += min(max(w_cmd - w, -p.max_angular_accel_radps2 * h), p.max_angular_accel_radps2 * h)
            turn = 0.5 * (w0 + w) * h                                        # exact for the linear ramps
            gx, gy = self.world.gradient(x, y)
            grade = float(gx) * math.cos(yaw) + float(gy) * math.sin(yaw)    # dh/ds along the heading
            ds = 0.5 * (v0 + v) * h / math.sqrt(1.0 + grade * grade)         # horizontal distance
            mid = yaw + 0.5 * turn
            nx, ny = x + ds * math.cos(mid), y + ds * math.sin(mid)
            if ds != 0.0 and (not self.free(nx, ny) or self._too_steep(x, y, nx, ny)):
                blocked, v = True, 0.0
            else:
                x, y = nx, ny
            yaw = math.remainder(yaw + turn, 2 * math.pi)
        return replace(state, x=x, y=y, yaw=yaw, v=v, w=w), blocked

    def pose(self, state: RobotState) -> np.ndarray:
        """World <- base (4 x 4): resting on the terrain under the footprint corners, base_height_m above it."""
        (hl, hw), c, s = self.half, math.cos(state.yaw), math.sin(state.yaw)
        fx, fy = np.array([hl, hl, -hl, -hl]), np.array([hw, -hw, hw, -hw])      # FL, FR, BL, BR (body)
        z = self.world.height(state.x + c * fx - s * fy, state.y + s * fx + c * fy)
        pitch = math.atan2((z[2] + z[3]) - (z[0] + z[1]), 4 * hl)                 # nose down is positive
        roll = math.atan2((z[0] + z[2]) - (z[1] + z[3]), 4 * hw)                  # left side up is positive
        rotation = rpy_matrix(roll, pitch, state.yaw)
        contact = np.array([state.x, state.y, float(z.mean())])
        return make_transform(rotation, contact + rotation @ np.array([0.0, 0.0, self.base_height_m]))
