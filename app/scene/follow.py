"""The camera follows the robot (live simulation): each client's camera, and the initial camera of clients still to
connect, moves by the robot's displacement, so the user's own view angle and distance are kept.

    follow = CameraFollow(lambda: [server.initial_camera, *(c.camera for c in server.get_clients().values())])
    follow.moved(robot_xyz)          # after each step
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np


class CameraFollow:
    """Moves `cameras()` (objects with .position and .look_at, world m) along with the robot."""

    def __init__(self, cameras: Callable[[], Iterable[Any]]) -> None:
        self._cameras = cameras
        self._last: np.ndarray | None = None
        self.enabled = True

    def reset(self, position: np.ndarray | None = None) -> None:
        """Start from the robot at `position` (world x, y, z m; None: from the next `moved`)."""
        self._last = None if position is None else np.asarray(position, np.float64)

    def moved(self, position: np.ndarray) -> np.ndarray:
        """The robot is at `position` (world m) now: shift every camera by the step since the last call (when
        enabled); the step (m)."""
        position = np.asarray(position, np.float64)
        step = np.zeros(3) if self._last is None else position - self._last
        self._last = position
        if self.enabled and np.any(step):
            for camera in self._cameras():
                position, look_at = np.asarray(camera.position, np.float64), np.asarray(camera.look_at, np.float64)
                camera.look_at = tuple(look_at + step)
                camera.position = tuple(position + step)
        return step
