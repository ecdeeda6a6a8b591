"""LNPs judged along their path: the ground the robot drives over to reach each one, at its width.

An LNP g_i is `blocked` when the straight centre line from the robot to it crosses a closed cell of the cost map
(remembered mud within half_width_m + mud_margin_m of it, edge to edge, or an obstacle or steep cell within
robot_radius + obstacle_margin: so the corridor of the robot's width is clear), `unknown` when more than
unknown_share of the corridor (2 (robot_radius + corridor_margin) wide, beyond blind_m from the robot) is unseen by
the camera, else `clean`.
Its cost is the cost of reaching the goal through it: |g_i - robot| (1 + unknown_cost u_i) + ctg(g_i), with u_i the
unseen share; blocked LNPs cost inf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import EvidenceParams
from .route import CostMap, closed_along, segment_cells

CLEAN, UNKNOWN, BLOCKED = "clean", "unknown", "blocked"


@dataclass(frozen=True)
class JudgedPaths:
    """The corridor verdict of each of k targets seen from one robot position (world x-y, m)."""

    start: np.ndarray                # (2,) the robot
    ends: np.ndarray                 # (k, 2) the targets
    status: np.ndarray               # (k,) str: clean, unknown or blocked
    unseen_share: np.ndarray         # (k,) share of the corridor beyond blind_m the camera has not seen
    open_m: np.ndarray               # (k,) m along the centre line before the first closed cell (the length if none)
    cost: np.ndarray                 # (k,) cost of the goal through the target (inf when blocked or cut off)

    def __len__(self) -> int:
        return int(self.ends.shape[0])


def judge_paths(costs: CostMap, robot_xy: np.ndarray, ends: np.ndarray, params: EvidenceParams) -> JudgedPaths:
    """Judge the straight corridors from `robot_xy` to each of `ends` (k, 2) over the cost map."""
    j, r = params.judge, params.route
    ends = np.asarray(ends, float).reshape(-1, 2)
    k = len(ends)
    if k == 0:
        empty = np.zeros(0)
        return JudgedPaths(np.asarray(robot_xy, float), ends, np.zeros(0, dtype="<U7"), empty, empty, empty)
    length = np.hypot(*(ends - robot_xy).T)
    blocked, open_m = closed_along(costs, robot_xy, ends)
    unseen = np.zeros(k)
    if costs.labels:
        wi, wj, along, inside = segment_cells(costs.grid, robot_xy, ends, j.robot_radius_m + j.corridor_margin_m)
        hidden = np.ones(wi.shape, bool)                                 # beyond the window: unseen
        hidden[inside] = costs.unknown[wi[inside], wj[inside]]
        far = along > j.blind_m
        unseen = np.where(far.any(axis=1), (hidden & far).sum(axis=1) / np.maximum(far.sum(axis=1), 1), 0.0)
    status = np.where(blocked, BLOCKED, np.where(unseen > j.unknown_share, UNKNOWN, CLEAN))
    through = costs.at(ends)
    cost = np.where(blocked, math.inf, length * (1.0 + r.unknown_cost * unseen) + through)
    return JudgedPaths(np.asarray(robot_xy, float), ends, status, unseen, open_m, cost)
