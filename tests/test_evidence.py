"""The evidence-aware planner (core/evidence) against hand-derived cases and the synthetic scene's known layout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import Config, EvidenceParams, MemoryParams, with_changes
from core.evidence import BLOCKED, CLEAN, UNKNOWN, CellGrid, cell_states, cost_map, judge_paths, observe, remember
from core.evidence.memory import CellStates, GroundMemory, _plane_slope_deg, shifted
from core.evidence.plan import Commitment, plan_evidence
from core.evidence.route import route_from
from core.frame import Frame
from core.pipeline import Pipeline
from core.presets import PRESETS
from core.synthetic import Scene, make_frame

EVIDENCE = PRESETS["evidence"].changes


# ---------------------------------------------------------------------------------------------------- the cells
def test_cell_of_and_shift_keep_world_cells():
    grid = CellGrid.empty(0.5, (-10, -10), 20)                 # x, y in [-5, 5) m
    i, j, inside = grid.cell_of(np.array([0.26, -5.1, 4.99]), np.array([-0.01, 0.0, 4.99]))
    assert (i[0], j[0]) == (10, 9) and inside.tolist() == [True, False, True]
    grid.nav[10, 9] = 3.0                                      # world cell (0, -1): x in [0, 0.5), y in [-0.5, 0)
    grid.non[0, 0] = 1.0                                       # world cell (-10, -10)
    moved = shifted(grid, (-6, -12), 20)
    assert moved.nav[10 - 4, 9 + 2] == 3.0                     # the same world cell (0, -1), new indices
    assert moved.non.sum() == 0.0                              # (-10, -10) left the window
    np.testing.assert_allclose(moved.centre_xy(), [(-6 + 10) * 0.5, (-12 + 10) * 0.5])


def _restamped(frame: Frame, stamp: float) -> Frame:
    fields = {name: getattr(frame, name) for name in ("lidar_points", "pose", "rgb", "depth", "labels",
                                                      "class_names", "camera_points", "intrinsics", "T_base_lidar",
                                                      "T_base_camera", "goal", "source", "index", "meta")}
    return Frame(**fields, stamp=stamp)


def test_remember_decays_by_half_life():
    params = MemoryParams(half_life_s=10.0)
    frame0, frame1 = _restamped(make_frame(Scene(), width=80, height=60), 0.0), \
        _restamped(make_frame(Scene(), width=80, height=60), 10.0)
    obs = observe(frame0, np.full(frame0.labels.shape, 255, np.uint8), params)
    first = remember(None, obs, frame0, params)
    second = remember(first, obs, frame1, params)
    np.testing.assert_allclose(second.cells.nav, 1.5 * first.cells.nav, rtol=1e-6)
    np.testing.assert_allclose(second.cells.w, 1.5 * first.cells.w, rtol=1e-6)
    assert second.frames == 2
    assert remember(second, obs, frame0, params).frames == 1          # a frame older than the memory restarts it


def test_plane_slope_of_a_tilted_plane_and_flat_ground():
    n, cell = 30, 0.2
    x = (np.arange(n) + 0.5)[:, None] * cell * np.ones((1, n))
    tilted = math.tan(math.radians(10.0)) * x
    known = np.ones((n, n), bool)
    slope = _plane_slope_deg(tilted, known, 2, cell)
    np.testing.assert_allclose(slope[5:-5, 5:-5], 10.0, atol=1e-6)
    assert np.nanmax(_plane_slope_deg(np.zeros((n, n)), known, 2, cell)) < 1e-6
    sparse = known.copy()
    sparse[::2] = False                                                # every other row unknown: still a plane
    np.testing.assert_allclose(_plane_slope_deg(tilted, sparse, 2, cell)[7:-6:2, 6:-6], 10.0, atol=1e-6)


def _synthetic_states() -> CellStates:
    """The memory after one frame of the synthetic scene (core/synthetic.py): mud ahead from 0.8 m within
    |y| < 2.5, a wall at x 3.5-3.9, y -6..-3, a 30 deg slope at x -1..3.5, y > 2.5, a ditch behind."""
    frame = make_frame(Scene())
    params = MemoryParams()
    nav = np.where(frame.labels == 0, 255, 0).astype(np.uint8)
    memory = remember(None, observe(frame, nav, params), frame, params)
    return cell_states(memory.cells, params)


def _state_at(states: CellStates, name: str, x: float, y: float) -> bool:
    i, j, _ = states.grid.cell_of(np.array([x]), np.array([y]))
    return bool(getattr(states, name)[i[0], j[0]])


def test_memory_of_the_synthetic_scene():
    s = _synthetic_states()
    for x in (2.0, 4.0, 6.0, 7.0):                                   # mud straight ahead, 2-7 m
        assert _state_at(s, "seen", x, 0.1) and _state_at(s, "non_navigable", x, 0.1)
    assert _state_at(s, "seen", 6.0, 3.5) and not _state_at(s, "non_navigable", 6.0, 3.5)   # grass beyond the strip
    assert not _state_at(s, "seen", -3.0, 0.0)                        # behind the camera
    assert _state_at(s, "steep", 1.0, 3.2) or _state_at(s, "obstacle", 1.0, 3.2)             # the 30 deg slope
    assert _state_at(s, "obstacle", 3.5, -4.5) or _state_at(s, "steep", 3.5, -4.5)           # the wall's face
    assert not _state_at(s, "steep", 3.0, 0.0) and not _state_at(s, "obstacle", 3.0, 0.0)    # flat mud
    mud = s.non_navigable
    xs, ys = s.grid.cell_centres()
    in_strip = (xs[:, None] > 0.6) & (xs[:, None] < 12.2) & (np.abs(ys[None, :]) < 2.7)
    assert mud.sum() > 100 and not (mud & ~in_strip).any()           # no mud outside the strip (one cell's slack)


# ---------------------------------------------------------------------------------------------- costs and route
def _states_from(non_navigable: np.ndarray, seen: np.ndarray, cell: float = 0.2, origin=(0, 0)) -> CellStates:
    grid = CellGrid.empty(cell, origin, non_navigable.shape[0])
    false = np.zeros_like(seen)
    return CellStates(grid, seen, non_navigable & seen, false, false, false, np.full(seen.shape, np.nan),
                      np.where(seen, 1.0, np.nan))


def _mud_wall_with_gap() -> CellStates:
    """A 12 m square of seen grass at 0.2 m; a mud wall at x 5-5.6 m except the gap y in [2, 3.4] m."""
    n = 60
    xs = (np.arange(n) + 0.5) * 0.2
    mud = ((xs[:, None] > 5.0) & (xs[:, None] < 5.6)) & ~((xs[None, :] > 2.0) & (xs[None, :] < 3.4))
    return _states_from(mud, np.ones((n, n), bool))


def test_cost_to_go_on_open_ground_is_the_distance():
    n = 50
    states = _states_from(np.zeros((n, n), bool), np.ones((n, n), bool))
    params = EvidenceParams(route={"clearance_cost": 0.0})
    costs = cost_map(states, np.array([1.1, 1.1]), np.array([8.1, 5.1]), params, labels=True)
    ctg = float(costs.at(np.array([[1.1, 1.1]]))[0])
    straight = math.hypot(7.0, 4.0)
    assert straight <= ctg <= straight * 1.0824 + 1e-9              # 8-connected paths: at most 1.0824 x Euclid


def test_route_passes_the_gap_and_judge_blocks_the_mud():
    states = _mud_wall_with_gap()
    params = EvidenceParams()
    robot, goal = np.array([2.0, 6.0]), np.array([9.0, 6.0])
    costs = cost_map(states, robot, goal, params, labels=True)
    route = route_from(costs, robot)
    assert len(route) > 10 and np.hypot(*(route[-1] - goal)) < 0.3
    reach = params.judge.half_width_m + params.route.mud_margin_m          # the robot's side kept off the mud
    crossing = route[(route[:, 0] > 5.0) & (route[:, 0] < 5.6)]
    assert crossing.size and (crossing[:, 1] > 2.0 + reach).all() and (crossing[:, 1] < 3.4 - reach).all()
    # (5.3, 2.7) lies in the gap, but its line from the robot passes 0.28 m from the mud's corner (5.0, 3.4)
    judged = judge_paths(costs, robot, np.array([[7.0, 6.0], [4.5, 2.7], [4.0, 9.0], [5.3, 2.7]]), params)
    assert judged.status.tolist() == [BLOCKED, CLEAN, CLEAN, BLOCKED]
    assert judged.open_m[0] == pytest.approx(5.0 - reach - 2.0, abs=0.15)  # up to the mud's margin
    assert math.isinf(judged.cost[0]) and np.isfinite(judged.cost[1:3]).all()


def test_mud_is_kept_the_half_width_plus_margin_off_edge_to_edge():
    """One remembered mud cell: the closed cells are those whose extent lies within half_width + mud_margin of
    the mud cell's extent (hand-derived: 0.365 m at 0.2 m cells closes the 5 x 5 block round it, its diagonal
    neighbours too), and a corridor whose centre line passes the mud's edge nearer than that is blocked."""
    n = 40
    mud = np.zeros((n, n), bool)
    mud[20, 20] = True                                               # extent x, y in [4.0, 4.2) m
    states = _states_from(mud, np.ones((n, n), bool))
    params = EvidenceParams(judge={"half_width_m": 0.215}, route={"mud_margin_m": 0.15})
    robot = np.array([1.0, 4.1])
    costs = cost_map(states, robot, np.array([7.5, 4.1]), params, labels=True)
    closed = np.argwhere(costs.closed != 0)
    assert closed.min(axis=0).tolist() == [18, 18] and closed.max(axis=0).tolist() == [22, 22]
    assert len(closed) == 25 and costs.closed[21, 21] != 0           # the diagonal neighbour: 0 m edge to edge
    # lines along x at y = mud edge + 0.30 m (the side 0.085 m off the mud) and + 0.45 m (0.235 m off)
    ends = np.array([[7.0, 4.5], [7.0, 4.65]])
    judged = judge_paths(costs, np.array([1.0, 4.5]), ends[:1], params)
    assert judged.status.tolist() == [BLOCKED]
    judged = judge_paths(costs, np.array([1.0, 4.65]), ends[1:], params)
    assert judged.status.tolist() == [CLEAN]


def test_robot_inside_the_mud_margin_may_leave_it_but_not_close_in():
    """A robot whose centre stands inside the mud's margin (0.2 m from the mud's edge): an LNP ahead of it that
    runs nearer to the mud is blocked even within its own disc, one along the same distance or away is open."""
    n = 40
    mud = np.zeros((n, n), bool)
    mud[20:, :] = True                                               # mud for x >= 4.0 m
    states = _states_from(mud, np.ones((n, n), bool))
    params = EvidenceParams(judge={"half_width_m": 0.215}, route={"mud_margin_m": 0.15})
    robot = np.array([3.7, 4.0])                                     # cell x [3.6, 3.8): 0.2 m from the mud's edge
    costs = cost_map(states, robot, np.array([0.5, 4.0]), params, labels=True)
    judged = judge_paths(costs, robot, np.array([[3.9, 4.4], [3.7, 4.6], [3.0, 4.0]]), params)
    assert judged.status.tolist() == [BLOCKED, CLEAN, CLEAN]         # closer in; along; away
    route = route_from(costs, robot)
    assert len(route) > 1 and (route[1:, 0] <= 3.7 + 1e-9).all()


def test_route_target_in_a_diagonal_gap_is_the_next_cell_not_none():
    """A one-cell diagonal channel (cells (5,5), (4,4), (3,3), (2,2) open, all else closed) and a robot off its
    cell's centre: every straight line from it to a route point clips the closed cell (5,4), so no point has an
    open line; the target is the route's next cell (the route reaches it from the robot's cell), not 'none'."""
    from core.evidence.route import CLOSED_MUD, CostMap, line_open, route_target

    n, cell = 8, 0.2
    grid = CellGrid.empty(cell, (0, 0), n)
    closed = np.full((n, n), CLOSED_MUD, np.uint8)
    for k in (5, 4, 3, 2):
        closed[k, k] = 0
    zeros = np.zeros((n, n))
    costs = CostMap(grid, closed, zeros.astype(bool), np.where(closed == 0, 1.0, np.inf), zeros,
                    np.full((n, n), -1), np.array([0.5, 0.5]), True)
    route = np.array([[1.1, 1.1], [0.9, 0.9], [0.7, 0.7], [0.5, 0.5]])
    robot = np.array([1.19, 1.05])                                   # in cell (5, 5), off its centre
    assert not any(line_open(costs, robot, p) for p in route[1:])
    assert route_target(costs, route, robot, 4.0) == 1
    assert route_target(costs, route, np.array([1.1, 1.1]), 4.0) == 3     # from the centre: the whole channel


def test_unseen_corridor_is_unknown_and_blind_zone_is_not():
    n = 60
    seen = np.zeros((n, n), bool)
    seen[:, :30] = True                                              # y < 6 m seen, y >= 6 m not
    states = _states_from(np.zeros((n, n), bool), seen)
    params = EvidenceParams()
    robot = np.array([6.0, 5.5])
    costs = cost_map(states, robot, np.array([6.0, 11.0]), params, labels=True)
    judged = judge_paths(costs, robot, np.array([[6.0, 10.5], [6.0, 1.0], [6.0, 6.3]]), params)
    assert judged.status.tolist() == [UNKNOWN, CLEAN, CLEAN]         # the last lies within blind_m (1 m)
    assert judged.unseen_share[0] > 0.8
    # without labels (G-Nav) nothing is unknown
    g = judge_paths(cost_map(states, robot, np.array([6.0, 11.0]), params, labels=False), robot,
                    np.array([[6.0, 10.5]]), params)
    assert g.status.tolist() == [CLEAN]


def test_width_clearance_closes_cells_near_obstacles():
    n = 60
    states = _states_from(np.zeros((n, n), bool), np.ones((n, n), bool))
    obstacle = np.zeros((n, n), bool)
    obstacle[30, 30] = True                                          # one obstacle cell, centre (6.1, 6.1)
    states = CellStates(states.grid, states.seen, states.non_navigable, obstacle, states.steep,
                        states.height_known, states.slope_deg, states.nav_share)
    params = EvidenceParams()
    costs = cost_map(states, np.array([1.0, 1.0]), np.array([11.0, 11.0]), params, labels=True)
    xs, ys = states.grid.cell_centres()
    d = np.hypot(xs[:, None] - 6.1, ys[None, :] - 6.1)
    reach = params.judge.robot_radius_m + params.route.obstacle_margin_m
    assert (costs.closed[d <= reach - 1e-9] != 0).all() and (costs.closed[d > reach + 1e-9] == 0).all()


def test_commitment_keeps_a_nearly_as_good_target_and_drops_a_worse_one():
    n = 60
    mud = np.zeros((n, n), bool)
    mud[28:32, 20:40] = True                                         # a mud bar across x 5.6-6.4, y 4-8
    states = _states_from(mud, np.ones((n, n), bool))
    memory = GroundMemory(states.grid, 0.0, 1)
    params = EvidenceParams(memory={"min_evidence": 0.5})
    memory.cells.nav[...] = 10.0
    memory.cells.non[mud] = 10.0
    memory.cells.nav[mud] = 0.0
    robot, goal = np.array([2.0, 6.0]), np.array([10.0, 6.0])
    lnps = np.array([[5.5, 9.0], [5.5, 3.0]])                        # round the bar's two ends, mirror images
    fresh = plan_evidence(memory, lnps, robot, goal, None, params, labels=True)
    assert fresh.kind in ("lnp", "route") and not fresh.committed
    other = lnps[1] if fresh.target_xy[1] > 6.0 else lnps[0]
    kept = plan_evidence(memory, lnps, robot, goal, Commitment(other, "lnp", fresh.cost), params, labels=True)
    assert kept.committed and np.allclose(kept.target_xy, other)
    far = np.array([2.5, 11.5])                                      # a poor target: far off the way
    dropped = plan_evidence(memory, lnps, robot, goal, Commitment(far, "route", 30.0), params, labels=True)
    assert not dropped.committed


# ----------------------------------------------------------------------------------------------- the pipeline
def test_reference_pipeline_is_stateless_and_has_no_evidence_stages():
    frame = make_frame(Scene())
    result = Pipeline(Config()).run(frame)
    assert result.state is None and result.evidence is None
    assert not {"ground", "memory", "evidence"} & set(result.timings)
    again = Pipeline(Config()).run(frame, state=None)
    assert again.selected.azimuth == result.selected.azimuth and again.command == result.command


def test_evidence_state_is_carried_and_never_adds_a_frame_twice():
    cfg = with_changes(Config(), EVIDENCE)
    pipe = Pipeline(cfg)
    f0, f1 = _restamped(make_frame(Scene()), 0.0), _restamped(make_frame(Scene(), x=0.3), 0.2)
    r0 = pipe.run(f0)
    assert r0.state.memory.frames == 1
    again = pipe.run(f0, with_changes(cfg, {"planner.k_nav": 0.8}))    # a change the memory does not read
    assert not again.recomputed["memory"] and again.state.memory.frames == 1
    r1 = pipe.run(f1, state=r0.state)
    assert r1.state.memory.frames == 2 and r1.state.token != r0.state.token
    assert pipe.run(f1, state=r0.state).state.token == r1.state.token   # same inputs, same state


def test_evidence_vg_target_is_flat_grass():
    scene = Scene()
    frame = make_frame(scene, goal=(10.0, 0.0))                     # the goal lies beyond 11 m of mud
    sel = Pipeline(with_changes(Config(), EVIDENCE)).run(frame).selected
    assert sel.moves
    x, y = np.array([sel.xyz_world[0]]), np.array([sel.xyz_world[1]])
    assert int(scene.labels(x, y)[0]) == 0 and float(scene.height(x, y)[0]) == 0.0   # flat grass


def _heap_dijkstra(cost: np.ndarray, seeds: dict[tuple[int, int], float], cell: float) -> np.ndarray:
    """An independent cost-to-go: textbook Dijkstra with a heap over the 8-neighbour grid, edge weight
    cell * |step| * (c_a + c_b) / 2, from the seeds' initial costs."""
    import heapq

    n = cost.shape[0]
    dist = np.full(cost.shape, math.inf)
    heap = []
    for (i, j), c in seeds.items():
        if c < dist[i, j]:
            dist[i, j] = c
            heapq.heappush(heap, (c, i, j))
    while heap:
        d, i, j = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di, dj) == (0, 0) or not (0 <= a < n and 0 <= b < n) or not math.isfinite(cost[a, b]):
                    continue
                nd = d + cell * math.hypot(di, dj) * 0.5 * (cost[i, j] + cost[a, b])
                if nd < dist[a, b]:
                    dist[a, b] = nd
                    heapq.heappush(heap, (nd, a, b))
    return dist


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cost_to_go_matches_a_textbook_dijkstra(seed):
    from core.evidence.route import _cost_to_go, _seeds

    rng = np.random.default_rng(seed)
    n, cell = 15, 0.2
    grid = CellGrid.empty(cell, (-7, -7), n)
    cost = 1.0 + rng.uniform(0, 2, (n, n))
    cost[rng.uniform(size=(n, n)) < 0.2] = math.inf
    goal = np.array([0.5, 0.3])                                       # inside the window
    ctg, toward = _cost_to_go(grid, cost, goal, 0.5)
    flat, values = _seeds(grid, cost, goal, 0.5)
    seeds = {(int(f // n), int(f % n)): float(max(v, 1e-9)) for f, v in zip(flat, values, strict=True)}
    expected = _heap_dijkstra(cost, seeds, cell)
    np.testing.assert_allclose(ctg, expected, rtol=1e-9, atol=1e-9)
    # following `toward` from any reachable cell reaches a seed, losing exactly each step's weight
    i, j = np.argwhere(np.isfinite(ctg) & (ctg > 1.0))[0]
    here = i * n + j
    while toward.ravel()[here] >= 0:
        there = toward.ravel()[here]
        (a, b), (c, d) = divmod(here, n), divmod(there, n)
        step = cell * math.hypot(a - c, b - d) * 0.5 * (cost[a, b] + cost[c, d])
        assert ctg[a, b] - ctg[c, d] == pytest.approx(step)
        here = there
    assert here in set(flat.tolist())
