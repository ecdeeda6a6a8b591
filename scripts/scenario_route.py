"""Does a scenario test mud avoidance? The mud on its straight line, and the shortest mud-free, low-slope route.

    .venv/bin/python scripts/scenario_route.py --scenario launch_detour \
        --world ../shared/worlds/grass_mud/gazebo/postoffice_with_mud_view.world [--cell 0.25] [--margin 0.5] \
        [--map out.png]

Samples the world's own layers on a grid of --cell m: mud (`World.in_mud`, the test a trial counts), slope
(`World.slope_deg` against sim.high_slope_deg) and the robot's clearance to obstacles and the map edge
(`Jackal.clearance`). A cell is open when it is clear, not steeper than the high-slope limit and at least
--margin m from every mud cell; the route is Dijkstra's shortest 8-connected path over open cells from start
to goal, shortened by string pulling over open cells. Prints the straight line's mud intervals (m from the
start), the route's length, its closest approach to mud and its steepest point, or that no route exists.
"""

from __future__ import annotations

import argparse
import heapq
import math
import sys
from itertools import pairwise
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from core.config import Config  # noqa: E402
from core.sim.robot import Jackal  # noqa: E402
from core.sim.world import load_world  # noqa: E402

_MOVES = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)]


def _shortest(open_cells: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """Dijkstra over 8-connected open cells (unit cell steps); the cells of the path, [] when there is none."""
    rows, cols = open_cells.shape
    dist = np.full(open_cells.shape, np.inf)
    came: dict[tuple[int, int], tuple[int, int]] = {}
    dist[start], queue = 0.0, [(0.0, start)]
    while queue:
        d, (i, j) = heapq.heappop(queue)
        if (i, j) == goal:
            path = [goal]
            while path[-1] != start:
                path.append(came[path[-1]])
            return path[::-1]
        if d > dist[i, j]:
            continue
        for di, dj, step in _MOVES:
            a, b = i + di, j + dj
            if 0 <= a < rows and 0 <= b < cols and open_cells[a, b] and d + step < dist[a, b]:
                dist[a, b], came[(a, b)] = d + step, (i, j)
                heapq.heappush(queue, (d + step, (a, b)))
    return []


def _pulled(points: np.ndarray, open_at) -> np.ndarray:
    """The grid path (N, 2) (m) shortened by string pulling: from each kept point on, the farthest later point
    whose straight segment stays on open cells (`open_at(x, y)`, sampled every 5 cm) is the next one kept."""
    kept, i = [points[0]], 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1:
            n = max(2, int(np.linalg.norm(points[j] - points[i]) / 0.05))
            segment = points[i] + np.linspace(0.0, 1.0, n)[:, None] * (points[j] - points[i])
            if open_at(segment[:, 0], segment[:, 1]).all():
                break
            j -= 1
        kept.append(points[j])
        i = j
    return np.array(kept)


def _draw(path: str, world, scenario: str, layers: np.ndarray, start: np.ndarray, goal: np.ndarray,
          route: np.ndarray) -> None:
    """A PNG of the layers (RGB), the straight line (white, dashed) and the route (yellow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, x1, y0, y1 = world.bounds
    fig, ax = plt.subplots(figsize=(7, 7), dpi=100)
    ax.imshow(layers.astype(float), origin="lower", extent=(x0, x1, y0, y1))
    ax.plot(*np.array([start, goal]).T, "w--", linewidth=1)
    ax.plot(route[:, 0], route[:, 1], "y-", linewidth=1.5)
    ax.set_title(f"{world.spec.name} / {scenario}: mud red, steep dark red, blocked green, open blue", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    print(f"  map: {path}")


def main() -> int:
    """Print the scenario's straight-line mud and its mud-free route."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", required=True, help="a world file (ours or SDF)")
    parser.add_argument("--scenario", required=True)
    parser.add_argument("--cell", type=float, default=0.25, help="grid cell (m)")
    parser.add_argument("--margin", type=float, default=0.5, help="keep this far from mud (m)")
    parser.add_argument("--map", help="write a PNG of the layers and the route here")
    args = parser.parse_args()
    world, config = load_world(args.world), Config()
    scenario = world.scenario(args.scenario)
    start, goal = np.array([scenario.start.x_m, scenario.start.y_m]), np.array([scenario.goal.x_m, scenario.goal.y_m])
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1, args.cell) + args.cell / 2, np.arange(y0, y1, args.cell) + args.cell / 2
    gx, gy = np.meshgrid(xs, ys)                                                       # [rows, cols]
    mud = np.asarray(world.in_mud(gx, gy))
    steep = np.asarray(world.slope_deg(gx, gy)) > config.sim.high_slope_deg
    clear = np.asarray(Jackal(world, config.sim).clearance(gx, gy)) >= 0.0
    near_mud = distance_transform_edt(~mud) * args.cell < args.margin
    open_cells = clear & ~steep & ~near_mud
    length = float(np.linalg.norm(goal - start))
    s = np.arange(0.0, length, 0.05)
    line = start + s[:, None] * (goal - start) / length
    on_line = np.asarray(world.in_mud(line[:, 0], line[:, 1]))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on_line.astype(np.int8), [0]])))
    spans = [(float(s[a]), float(s[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    print(f"{world.spec.name} / {args.scenario}: start ({start[0]:.2f}, {start[1]:.2f}), goal ({goal[0]:.2f}, "
          f"{goal[1]:.2f}), straight line {length:.2f} m")
    print(f"  mud on the straight line: {sum(b - a for a, b in spans):.2f} m in "
          f"{', '.join(f'{a:.1f}-{b:.1f} m' for a, b in spans) or 'none'}")
    cell = lambda p: (int((p[1] - y0) / args.cell), int((p[0] - x0) / args.cell))   # noqa: E731
    for name, p in (("start", start), ("goal", goal)):
        if not open_cells[cell(p)]:
            print(f"  the {name} cell is not open (mud within {args.margin} m, steep or blocked)")
            return 1
    path = _shortest(open_cells, cell(start), cell(goal))
    pts = np.array([(xs[j], ys[i]) for i, j in path]).reshape(-1, 2)
    def at(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return ((y - y0) / args.cell).astype(int), ((x - x0) / args.cell).astype(int)

    if len(pts):
        pts = _pulled(pts, lambda x, y: open_cells[at(x, y)])
    if args.map:
        _draw(args.map, world, args.scenario, np.dstack([mud * 0.6 + steep * 0.4, ~clear * 0.8, open_cells * 0.5]),
              start, goal, pts)
    if not path:
        print(f"  no route: every way keeps closer than {args.margin} m to mud, crosses ground steeper than "
              f"{config.sim.high_slope_deg:.0f} deg or is blocked")
        return 1
    route = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    n = max(2, int(route / 0.05))
    along = np.concatenate([a + np.linspace(0.0, 1.0, n)[:, None] * (b - a) for a, b in pairwise(pts)])
    mud_distance = distance_transform_edt(~mud)[at(along[:, 0], along[:, 1])].min() * args.cell
    slope = float(np.asarray(world.slope_deg(along[:, 0], along[:, 1])).max())
    print(f"  mud-free route: {route:.1f} m ({route / length:.2f} x the straight line), at least "
          f"{mud_distance:.2f} m from mud, steepest {slope:.1f} deg (high slope above "
          f"{config.sim.high_slope_deg:.0f} deg)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
