"""LNPs judged along their path: the ground the robot drives over to reach each one, at its width.

An LNP g_i is `blocked` when the straight centre line from the robot to it crosses a closed cell of the cost map
(non-navigable ground within mud_margin_m, or an obstacle or steep cell within robot_radius + obstacle_margin:
so the corridor of the robot's width is clear), `unknown` when more than unknown_share of the corridor
(2 (robot_radius + corridor_margin) wide, beyond blind_m from the robot) is unseen by the camera, else `clean`.
Its cost is the cost of reaching the goal through it: |g_i - robot| (1 + unknown_cost u_i) + ctg(g_i), with u_i the
unseen share; blocked LNPs cost inf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import EvidenceParams
from .route import OPEN, CostMap, segment_cells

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
    half = j.robot_radius_m + j.corridor_margin_m
    k = len(ends)
    status = np.full(k, CLEAN, dtype=object)
    unseen = np.zeros(k)
    open_m = np.zeros(k)
    length = np.hypot(*(ends - robot_xy).T) if k else np.zeros(0)
    for n in range(k):
        ci, cj, along, inside = segment_cells(costs.grid, robot_xy, ends[n])
        closed = inside.copy()
        closed[inside] = costs.closed[ci[inside], cj[inside]] != OPEN
        open_m[n] = float(along[closed].min()) if closed.any() else length[n]
        wi, wj, w_along, w_inside = segment_cells(costs.grid, robot_xy, ends[n], half)
        far = w_along > j.blind_m
        if costs.labels and far.any():
            inside_far = w_inside[far]
            hidden = np.ones(inside_far.size, bool)                  # beyond the window: unseen
            hidden[inside_far] = costs.unknown[wi[far][inside_far], wj[far][inside_far]]
            unseen[n] = float(hidden.mean())
        if closed.any():
            status[n] = BLOCKED
        elif unseen[n] > j.unknown_share:
            status[n] = UNKNOWN
    through = costs.at(ends) if k else np.zeros(0)
    cost = np.where(status == BLOCKED, math.inf, length * (1.0 + r.unknown_cost * unseen) + through)
    return JudgedPaths(np.asarray(robot_xy, float), np.asarray(ends, float), status.astype(str), unseen, open_m, cost)
