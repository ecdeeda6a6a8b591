"""Cost-to-go over the memory window: closed cells, per-metre costs, Dijkstra from the goal, the route.

Closed (the robot's centre may not enter): cells whose extent lies within half_width_m + mud_margin_m of a
non-navigable cell's extent (edge to edge, so the robot's side keeps mud_margin_m clear of remembered mud wherever
in a cell its centre or a straight line through the cell passes), and cells whose centre lies within
robot_radius_m + obstacle_margin_m of an obstacle or steep cell (width clearance). Open cells cost per metre

    c = 1 + unknown_cost [unseen] + clearance_cost max(0, 1 - d_edge / clearance_band_m)

where d_edge is the distance (m) from the cell to the nearest closed cell. The cost-to-go ctg of every open cell
is the least sum of c x step length (8-connected) to the goal: Dijkstra from the goal's cells, or, when the goal
lies outside the window, from the window's edge cells seeded with (1 + unknown_cost) |goal - cell| (everything
beyond the window is unseen). The route from the robot follows ctg downhill.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..config import EvidenceParams
from .memory import CellGrid, CellStates

OPEN, CLOSED_MUD, CLOSED_GEOMETRY = 0, 1, 2


@dataclass(frozen=True)
class CostMap:
    """Per-cell costs and the cost-to-go of one plan (arrays (size, size), indexed like the memory window)."""

    grid: CellGrid
    closed: np.ndarray               # uint8: OPEN, CLOSED_MUD or CLOSED_GEOMETRY
    unknown: np.ndarray              # bool: unseen by the camera (always False without labels)
    cost: np.ndarray                 # float: cost per metre, inf where closed
    ctg: np.ndarray                  # float: cost-to-go to the goal, inf where unreachable
    toward: np.ndarray               # int: flat index of the next cell toward the goal, -1 at the goal side
    goal_xy: np.ndarray              # (2,) m
    labels: bool                     # the camera's labels counted (VG-Nav)

    def at(self, xy: np.ndarray) -> np.ndarray:
        """ctg at world points (k, 2) m; inf outside the window."""
        i, j, inside = self.grid.cell_of(xy[:, 0], xy[:, 1])
        out = np.full(len(xy), math.inf)
        out[inside] = self.ctg[i[inside], j[inside]]
        return out


def cost_map(states: CellStates, robot_xy: np.ndarray, goal_xy: np.ndarray, params: EvidenceParams, *,
             labels: bool) -> CostMap:
    """Closed cells, per-metre costs and the cost-to-go to `goal_xy` for a robot at `robot_xy` (m).

    `labels`: the camera's labels count (VG-Nav); without them (G-Nav) only geometry closes cells and nothing is
    unknown. So that a robot inside a margin can leave it, cells of the robot's own disc (robot radius + obstacle
    margin + one cell) that are not themselves non-navigable, obstacle or steep stay open to it: of the mud's
    margin only those no nearer to the mud than the robot's own cell (it may move along or away, never closer).
    """
    grid, r, j = states.grid, params.route, params.judge
    cell = grid.cell_m
    mud = states.non_navigable if labels else np.zeros_like(states.seen)
    geo = states.blocked_geometry
    mud_reach = j.half_width_m + r.mud_margin_m
    d_mud = _edge_distance_to(mud, cell)
    d_geo = _distance_to(geo, cell)
    closed_mud = d_mud < mud_reach
    closed_geo = d_geo <= j.robot_radius_m + r.obstacle_margin_m
    xs, ys = grid.cell_centres()
    d_robot = np.hypot(xs[:, None] - robot_xy[0], ys[None, :] - robot_xy[1])
    disc = (d_robot <= j.robot_radius_m + r.obstacle_margin_m + cell) & ~mud & ~geo
    ri, rj, inside = grid.cell_of(np.array([robot_xy[0]]), np.array([robot_xy[1]]))
    robot_mud = float(d_mud[ri[0], rj[0]]) if inside[0] else math.inf
    own_mud = disc & (d_mud >= robot_mud)
    closed = np.where(closed_geo & ~disc, CLOSED_GEOMETRY, np.where(closed_mud & ~own_mud, CLOSED_MUD, OPEN))
    closed = closed.astype(np.uint8)
    unknown = (~states.seen & (d_robot > j.blind_m)) if labels else np.zeros_like(states.seen)
    edge = np.minimum(d_mud - mud_reach, d_geo - j.robot_radius_m - r.obstacle_margin_m)
    band = r.clearance_cost * np.clip(1.0 - edge / max(r.clearance_band_m, 1e-9), 0.0, 1.0) \
        if r.clearance_band_m > 0 else 0.0
    cost = np.where(closed == OPEN, 1.0 + r.unknown_cost * unknown + band, math.inf)
    ctg, toward = _cost_to_go(grid, cost, goal_xy, r.unknown_cost)
    return CostMap(grid, closed, unknown, cost, ctg, toward, np.asarray(goal_xy, float), labels)


def _distance_to(mask: np.ndarray, cell_m: float) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest cell of `mask` (inf when there is none)."""
    if not mask.any():
        return np.full(mask.shape, math.inf)
    return ndimage.distance_transform_edt(~mask, sampling=cell_m)


def _edge_distance_to(mask: np.ndarray, cell_m: float) -> np.ndarray:
    """Distance (m) from each cell's extent to the nearest extent of a cell of `mask`, edge to edge (0 for a
    cell of `mask` and its 8 neighbours; inf when `mask` is empty): the centre distance to `mask` grown by one
    cell, since two cells' extents lie one cell nearer than their centres on each axis that separates them."""
    return _distance_to(ndimage.binary_dilation(mask, structure=np.ones((3, 3), bool)), cell_m)


_NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _cost_to_go(grid: CellGrid, cost: np.ndarray, goal_xy: np.ndarray, unknown_cost: float
                ) -> tuple[np.ndarray, np.ndarray]:
    n = grid.size
    cell = grid.cell_m
    source = n * n
    flat_cost = np.pad(cost, 1, constant_values=math.inf)                 # (n + 2, n + 2): the edge is closed
    centre = flat_cost[1:-1, 1:-1]
    index = np.arange(n * n).reshape(n, n)
    targets, weights = [], []
    for di, dj in _NEIGHBOURS:                                            # the graph in CSR order, row by row
        other = flat_cost[1 + di:n + 1 + di, 1 + dj:n + 1 + dj]
        targets.append(index + di * n + dj)
        weights.append(0.5 * (centre + other) * cell * math.hypot(di, dj))
    targets, weights = np.stack(targets, axis=-1).reshape(n * n, 8), np.stack(weights, axis=-1).reshape(n * n, 8)
    valid = np.isfinite(weights)
    seeds, seed_cost = _seeds(grid, cost, goal_xy, unknown_cost)
    counts = np.append(valid.sum(axis=1), seeds.size)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    indices = np.concatenate([targets[valid], seeds])
    data = np.concatenate([weights[valid], np.maximum(seed_cost, 1e-9)])   # csgraph drops explicit zeros
    graph = csr_matrix((data, indices, indptr), shape=(n * n + 1, n * n + 1))
    dist, pred = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
    toward = pred[:n * n].astype(np.int64)
    toward[toward == source] = -1
    return dist[:n * n].reshape(n, n), toward.reshape(n, n)


def _seeds(grid: CellGrid, cost: np.ndarray, goal_xy: np.ndarray, unknown_cost: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the cells the goal is reached from, with the cost of the rest of the way (m-costs)."""
    n = grid.size
    xs, ys = grid.cell_centres()
    d_goal = np.hypot(xs[:, None] - goal_xy[0], ys[None, :] - goal_xy[1])
    edge = np.zeros((n, n), bool)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    seed = edge.copy()
    inside = grid.cell_of(np.array([goal_xy[0]]), np.array([goal_xy[1]]))[2][0]
    near_goal = d_goal <= grid.cell_m
    if inside:
        seed |= near_goal
    seed &= np.isfinite(cost)
    value = np.where(near_goal, d_goal, (1.0 + unknown_cost) * d_goal)
    flat = np.flatnonzero(seed)
    return flat, value.ravel()[flat]


def route_from(costs: CostMap, robot_xy: np.ndarray, max_cells: int = 100000) -> np.ndarray:
    """(k, 2) world cell centres (m) from the robot's cell down the cost-to-go to the goal side; (0, 2) when the
    robot's cell has no way to the goal."""
    grid = costs.grid
    i, j, inside = grid.cell_of(np.array([robot_xy[0]]), np.array([robot_xy[1]]))
    if not inside[0] or not np.isfinite(costs.ctg[i[0], j[0]]):
        return np.zeros((0, 2))
    flat = int(i[0] * grid.size + j[0])
    cells = [flat]
    toward = costs.toward.ravel()
    while toward[flat] >= 0 and len(cells) < max_cells:
        flat = int(toward[flat])
        cells.append(flat)
    idx = np.asarray(cells)
    xs, ys = grid.cell_centres()
    return np.stack([xs[idx // grid.size], ys[idx % grid.size]], axis=1)


def segment_cells(grid: CellGrid, start: np.ndarray, ends: np.ndarray, half_width_m: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cells the segments from `start` to each of `ends` (k, 2) m cover, sampled about every half cell along
    each (the same count for all) and across a width of 2 half_width_m: window indices (i, j), distance along the
    segment (m) and whether inside the window, each (k, samples)."""
    ends = np.atleast_2d(np.asarray(ends, float))
    step = grid.cell_m / 2
    delta = ends - start                                                    # (k, 2)
    length = np.hypot(delta[:, 0], delta[:, 1])
    count = max(2, int(math.ceil(float(length.max(initial=0.0)) / step)) + 1)
    frac = np.linspace(0.0, 1.0, count)
    direction = delta / np.maximum(length, 1e-12)[:, None]
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    k = int(math.ceil(half_width_m / step)) if half_width_m > 0 else 0
    offsets = np.linspace(-half_width_m, half_width_m, 2 * k + 1) if k else np.zeros(1)
    along = length[:, None, None] * frac[None, :, None] * np.ones((1, 1, offsets.size))          # (k, T, O)
    pts = start + along[..., None] * direction[:, None, None, :] + \
        offsets[None, None, :, None] * normal[:, None, None, :]                                 # (k, T, O, 2)
    i, j, inside = grid.cell_of(pts[..., 0], pts[..., 1])
    shape = (len(ends), -1)
    return i.reshape(shape), j.reshape(shape), along.reshape(shape), inside.reshape(shape)


def closed_along(costs: CostMap, start: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per segment from `start` to each of `ends` (k, 2): whether its centre line crosses a closed cell, and the
    distance (m) to the first one (the segment's length when none); cells outside the window are open."""
    i, j, along, inside = segment_cells(costs.grid, start, ends)
    closed = np.zeros(i.shape, bool)
    closed[inside] = costs.closed[i[inside], j[inside]] != OPEN
    length = np.hypot(*(np.atleast_2d(ends) - start).T)
    first = np.where(closed, along, np.inf).min(axis=1)
    return closed.any(axis=1), np.minimum(first, length)


def line_open(costs: CostMap, start: np.ndarray, end: np.ndarray) -> bool:
    """True when the centre line from `start` to `end` (m) crosses no closed cell (outside the window: open)."""
    return not bool(closed_along(costs, start, np.asarray(end, float)[None])[0][0])


def route_target(costs: CostMap, route: np.ndarray, robot_xy: np.ndarray, lookahead_m: float) -> int | None:
    """Index of the farthest route point within lookahead_m (m) of the robot whose straight line from it is open;
    when none is (the robot stands off its cell's centre beside a closed cell, e.g. in a narrow gap), the route's
    next cell (1), which the route reaches from the robot's cell; 0 when the route has no point beyond the robot's
    cell; None for an empty route."""
    if len(route) == 0:
        return None
    dist = np.hypot(*(route - robot_xy).T)
    near = np.flatnonzero(dist <= lookahead_m)
    near = near[near > 0]
    if near.size == 0:
        return 1 if len(route) > 1 else 0
    blocked, _ = closed_along(costs, robot_xy, route[near])
    open_ = near[~blocked]
    return int(open_.max()) if open_.size else int(near.min())
