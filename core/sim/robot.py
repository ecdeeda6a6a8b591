"""A differential-drive Jackal on the terrain: kinematics, limits, its pose on the ground, what blocks it."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..config import SimParams
from ..transforms import make_transform, rpy_matrix
from .contact import CONTACTS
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
    """Unicycle kinematics with speed and acceleration limits; cannot climb past the climb limit or a step, nor
    enter an obstacle's clearance; slides along what blocks it or stops (sim.contact, core/sim/contact.py)."""

    def __init__(self, world: World, params: SimParams) -> None:
        self.world = world
        self.params = params
        length, width = world.spec.robot.footprint_m
        self.half = (length / 2, width / 2)
        self.radius_m = world.robot_radius_m              # clearance kept to trunks and the map edge
        self.base_height_m = world.spec.robot.base_height_m
        self._climb_tan = math.tan(math.radians(params.climb_limit_deg))
        self._contact = CONTACTS[params.contact]

    def clip(self, v: float, w: float) -> tuple[float, float]:
        """A command (m/s, rad/s) clipped to the simulated robot's speed limits."""
        p = self.params
        return (min(max(v, -p.max_speed_mps), p.max_speed_mps),
                min(max(w, -p.max_angular_speed_radps), p.max_angular_speed_radps))

    def free(self, x: float, y: float) -> bool:
        """True when the robot's footprint circle at (x, y) is on the map and clear of every trunk."""
        return bool(self.world.inside(x, y, self.radius_m)) and bool(self.world.trunk_clearance(x, y) >= self.radius_m)

    def clearance(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | float:
        """Distance (m) the robot's footprint circle at (x, y) (m) keeps to the nearest obstacle footprint and to
        the map edge: negative where `free` is False."""
        x0, x1, y0, y1 = self.world.bounds
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        edge = np.minimum(np.minimum(x - x0, x1 - x), np.minimum(y - y0, y1 - y))
        return np.minimum(edge, self.world.trunk_clearance(x, y)) - self.radius_m

    def too_steep(self, x0: float, y0: float, x1: float, y1: float) -> str:
        """What stops a move from (x0, y0) to (x1, y1) (m) climbing (see `step`): "slope", "edge" or "" (none)."""
        run = math.hypot(x1 - x0, y1 - y0)
        rise = float(self.world.height(x1, y1)) - float(self.world.height(x0, y0))
        allowed = self._climb_tan * run
        if rise <= allowed:
            return ""
        # Steeper than the climb limit: an edge the wheels climb when it is no higher than max_step_m and the
        # ground on both sides of it is within the climb limit along the move; otherwise a slope too steep.
        gx, gy = self.world.gradient(np.array([x0, x1]), np.array([y0, y1]))
        grades = (gx * (x1 - x0) + gy * (y1 - y0)) / run
        if grades.max() > self._climb_tan:
            return "slope"
        return "edge" if rise > max(allowed, self.params.max_step_m) else ""

    def blocker(self, x0: float, y0: float, x1: float, y1: float) -> str:
        """What blocks the substep (x0, y0) -> (x1, y1) (m): "obstacle" (an obstacle's clearance or the map
        edge at its end), "slope", "edge" (a step higher than max_step_m) or "" (nothing)."""
        return "obstacle" if not self.free(x1, y1) else self.too_steep(x0, y0, x1, y1)

    def step(self, state: RobotState, v_cmd: float, w_cmd: float, dt: float) -> tuple[RobotState, bool]:
        """Advance dt seconds under a command (clipped, acceleration-limited); also return whether it was blocked.

        A 2 cm substep is blocked when its end is off the map, inside an obstacle's clearance or when it climbs
        steeper than the climb limit (its grade along the direction of travel: a robot may cross a steep slope
        along its contour, not up it). sim.contact decides what a blocked substep does (core/sim/contact.py):
        "slide" keeps its part along the face, "stop" cancels it (the wheels turn, the robot does not move);
        either way the robot can still turn in place. An edge between two surfaces within the climb limit (a mud
        box's side) is climbed up to max_step_m. `blocked` is True when any substep was blocked.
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
            what = self.blocker(x, y, nx, ny) if ds != 0.0 else ""
            if what:
                blocked, moved = True, self._contact(self, x, y, nx, ny, what)
                if moved is None:
                    v = 0.0
                else:
                    x, y = moved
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
