"""What a blocked substep of the simulated robot does (`sim.contact`): slide along what blocks it, or stop.

A substep from p to p + d (m, horizontal) is blocked (core/sim/robot.py) by an obstacle when p + d lies inside
an obstacle's clearance or off the map, by an edge when it climbs a step higher than sim.max_step_m (a box's
side), by a slope when its grade along its direction exceeds sim.climb_limit_deg. Under "stop" it is
cancelled: the wheels turn, the robot does not move, and its speed drops to 0. Under "slide" (the default:
Gazebo's contact lets a robot pressed against a wall scrape along it) a step blocked by an obstacle or an edge
keeps its tangential part,

    d_t = d - min(d . n, 0) n

where:
    n   the unit outward normal of the face: for an obstacle or the map edge, the gradient of the clearance
        c(q) = min(distance to the nearest footprint, distance to the map edge) - r at p + d (r the robot's
        clearance radius); for an edge, its downhill normal, from the first harmonic of the ground's height on
        a circle of radius max(|d|, 1 cm) round the step's middle.

A slid step that ends inside the clearance through the footprint's curvature (a trunk's round side, a box's
rounded corner) is pushed back out along the normal there (under a millimetre for a 2 cm step). It is taken when
the result is blocked by nothing; otherwise (a corner, two contacts at once) it is cancelled as under "stop".
A slope is no face that pushes back: the climb limit is the wheels' traction, so a step up a slope too steep
is cancelled under both (the robot turns, and may then cross the slope along its contour). The heading is
kept (the contact's torque is not modelled); the speed v stays the wheels' while the body slides along.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


class Body(Protocol):
    """What the contact rules ask of the robot (core/sim/robot.py `Jackal`): its world and its tests."""

    world: Any

    def free(self, x: float, y: float) -> bool:
        """True when the robot at (x, y) (m) keeps its clearance to obstacles and the map edge."""

    def clearance(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | float:
        """Its clearance (m) at (x, y) (m): negative where `free` is False."""

    def blocker(self, x0: float, y0: float, x1: float, y1: float) -> str:
        """What blocks the substep (x0, y0) -> (x1, y1) (m): "obstacle", "slope", "edge" or ""."""


Contact = Callable[[Body, float, float, float, float, str], "tuple[float, float] | None"]

_GRADIENT_STEP_M = 1e-5        # central differences of the clearance
_PUSH_OUT_M = 1e-9             # a pushed-out point lands this far outside the clearance
_CIRCLE = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)


def stop(robot: Body, x: float, y: float, nx: float, ny: float, what: str) -> tuple[float, float] | None:
    """The blocked substep is cancelled (None: the robot stays at (x, y) and its speed drops to 0)."""
    return None


def slide(robot: Body, x: float, y: float, nx: float, ny: float, what: str) -> tuple[float, float] | None:
    """Where the substep (x, y) -> (nx, ny) (m), blocked by `what` ("obstacle", "edge" or "slope"), ends when it
    keeps its tangential part; None when that is blocked too or it met a slope (see the module docstring)."""
    if what == "slope":
        return None
    normal = clearance_normal(robot, nx, ny) if what == "obstacle" else ground_normal(robot, x, y, nx, ny)
    if normal is None:
        return None
    into = min((nx - x) * normal[0] + (ny - y) * normal[1], 0.0)    # the step's part into what blocks it (m)
    qx, qy = nx - into * normal[0], ny - into * normal[1]
    if what == "obstacle":
        depth = robot.clearance(qx, qy)
        if depth < 0.0:                               # the face curves away under the tangent: back onto it
            out = clearance_normal(robot, qx, qy)
            if out is None:
                return None
            qx, qy = qx + (_PUSH_OUT_M - depth) * out[0], qy + (_PUSH_OUT_M - depth) * out[1]
    if robot.blocker(x, y, qx, qy):
        return None
    return float(qx), float(qy)


def clearance_normal(robot: Body, x: float, y: float) -> tuple[float, float] | None:
    """Unit gradient of the robot's clearance (obstacles and the map edge) at (x, y) (m); None where it is flat."""
    h = _GRADIENT_STEP_M
    c = robot.clearance(np.array([x + h, x - h, x, x]), np.array([y, y, y + h, y - h]))
    return _unit((c[0] - c[1]) / (2 * h), (c[2] - c[3]) / (2 * h))


def ground_normal(robot: Body, x: float, y: float, nx: float, ny: float) -> tuple[float, float] | None:
    """Unit downhill direction of the ground round the step (x, y) -> (nx, ny) (m): minus the first harmonic of
    its height on a circle round the step's middle; None on ground level all round."""
    radius = max(math.hypot(nx - x, ny - y), 0.01)
    cx, cy = (x + nx) / 2, (y + ny) / 2
    cos, sin = np.cos(_CIRCLE), np.sin(_CIRCLE)
    z = np.asarray(robot.world.height(cx + radius * cos, cy + radius * sin), dtype=float)
    return _unit(-float(z @ cos), -float(z @ sin))


def _unit(gx: float, gy: float) -> tuple[float, float] | None:
    norm = math.hypot(gx, gy)
    return None if not math.isfinite(norm) or norm < 1e-12 else (gx / norm, gy / norm)


CONTACTS: dict[str, Contact] = {"slide": slide, "stop": stop}
