"""The evidence-aware planner in the scene (world frame, under /evidence): the ground memory's cells, the
corridor each LNP was judged by, and the route when one is planned (core/evidence)."""

from __future__ import annotations

import numpy as np

from core.evidence import BLOCKED, CLEAN, UNKNOWN
from core.evidence.route import OPEN
from core.result import FrameResult

from .colors import NAVIGABLE_RGB, NON_NAVIGABLE_RGB, legend_html
from .layer import Layer, PointsNode

SEEN_GRASS_RGB = NAVIGABLE_RGB
MUD_RGB = (150, 95, 45)
GEOMETRY_RGB = NON_NAVIGABLE_RGB       # obstacle or steep
CLOSED_RGB = (235, 175, 120)           # open to nothing: within a margin of mud, an obstacle or a steep cell
HEIGHT_ONLY_RGB = (150, 150, 150)      # heights known, labels not (G-Nav, or beyond the camera)
UNKNOWN_RGB = (150, 150, 150)
ROUTE_RGB = (0, 190, 230)
STATUS_RGB = {CLEAN: NAVIGABLE_RGB, UNKNOWN: UNKNOWN_RGB, BLOCKED: NON_NAVIGABLE_RGB}
LIFT_M = 0.03                          # drawn this far above the cell's ground


def _no_plan(result: FrameResult) -> str | None:
    if result.evidence is None:
        return "the evidence-aware planner is off (evidence.enabled)"
    return None


def _ground_z(result: FrameResult, xy: np.ndarray) -> np.ndarray:
    """World z (m) of the memory's ground at points (k, 2): the cell's mean height, else the robot's ground."""
    plan = result.evidence
    cells = plan.states.grid
    i, j, inside = cells.cell_of(xy[:, 0], xy[:, 1])
    z = np.full(len(xy), float(result.frame.pose[2, 3]) - 0.07)
    ok = inside.copy()
    ok[inside] = plan.states.height_known[i[inside], j[inside]]
    z[ok] = cells.z[i[ok], j[ok]] / np.maximum(cells.w[i[ok], j[ok]], 1e-9)
    return z


class MemoryCells(Layer):
    """The ground memory: each remembered cell coloured by what the planner reads of it."""

    key, title, path = "memory", "Ground memory (evidence)", "/evidence/memory"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.cells = PointsNode(scene, f"{self.path}/cells", point_shape="square")

    def unavailable(self, result: FrameResult) -> str | None:
        return _no_plan(result)

    def inputs(self, result: FrameResult) -> tuple:
        return (result.evidence.states, result.evidence.costs)

    def draw(self, result: FrameResult, previous) -> None:
        states, costs = result.evidence.states, result.evidence.costs
        grid = states.grid
        known = states.seen | states.height_known
        i, j = np.nonzero(known)
        xs, ys = grid.cell_centres()
        xy = np.stack([xs[i], ys[j]], axis=1)
        colors = np.empty((len(i), 3), np.uint8)
        colors[:] = HEIGHT_ONLY_RGB
        seen = states.seen[i, j]
        colors[seen] = SEEN_GRASS_RGB
        colors[(costs.closed[i, j] != OPEN)] = CLOSED_RGB
        colors[states.non_navigable[i, j] & costs.labels] = MUD_RGB
        colors[states.blocked_geometry[i, j]] = GEOMETRY_RGB
        z = _ground_z(result, xy) + LIFT_M
        self.cells.set(np.column_stack([xy, z]), colors, point_size=grid.cell_m * 0.95)

    def clear(self) -> None:
        self.cells.hide()

    def legend(self, result: FrameResult) -> str:
        plan = result.evidence
        grid, states = plan.states.grid, plan.states
        size = grid.size * grid.cell_m
        note = (f"{int(states.seen.sum())} cells seen by the camera, {int(states.non_navigable.sum())} non-navigable, "
                f"{int(states.blocked_geometry.sum())} obstacle or steep; window {size:.0f} x {size:.0f} m of "
                f"{grid.cell_m:.2f} m cells, {result.state.memory.frames if result.state else 0} frames remembered")
        return legend_html(self.title, swatches={"seen grass": SEEN_GRASS_RGB, "mud (non-navigable)": MUD_RGB,
                                                 "obstacle / steep": GEOMETRY_RGB, "closed (margin)": CLOSED_RGB,
                                                 "heights only": HEIGHT_ONLY_RGB}, note=note)


class JudgedPaths(Layer):
    """The corridor of each LNP, from the robot to it, coloured by its verdict (clean, unknown, blocked)."""

    key, title, path = "judged", "LNPs judged along their path", "/evidence/judged"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.lines = None

    def unavailable(self, result: FrameResult) -> str | None:
        return _no_plan(result)

    def inputs(self, result: FrameResult) -> tuple:
        return (result.evidence.judged,)

    def draw(self, result: FrameResult, previous) -> None:
        judged = result.evidence.judged
        if len(judged) == 0:
            self.clear()
            return
        start = np.repeat(judged.start[None, :], len(judged), axis=0)
        direction = judged.ends - start
        length = np.maximum(np.hypot(*direction.T), 1e-9)
        # a blocked corridor is drawn up to where it closes, the others to their LNP
        reach = np.where(judged.status == BLOCKED, np.minimum(judged.open_m, length), length)
        ends = start + direction * (reach / length)[:, None]
        z0, z1 = _ground_z(result, start) + 0.1, _ground_z(result, ends) + 0.1
        segments = np.stack([np.column_stack([start, z0]), np.column_stack([ends, z1])], axis=1).astype(np.float32)
        colors = np.array([STATUS_RGB[s] for s in judged.status], np.uint8)
        colors = np.repeat(colors[:, None, :], 2, axis=1)
        if self.lines is None:
            self.lines = self.scene.add_line_segments(f"{self.path}/lines", segments, colors, thickness=2.0,
                                                      thickness_units="screen")
        else:
            self.lines.points, self.lines.colors = segments, colors
            self.lines.visible = True

    def clear(self) -> None:
        if self.lines is not None:
            self.lines.visible = False

    def legend(self, result: FrameResult) -> str:
        status = result.evidence.judged.status
        counts = {s: int((status == s).sum()) for s in (CLEAN, UNKNOWN, BLOCKED)}
        note = (f"{counts[CLEAN]} clean, {counts[UNKNOWN]} unknown (mostly unseen), {counts[BLOCKED]} blocked "
                "(drawn up to where mud, an obstacle or a steep cell closes them, at the robot's width)")
        return legend_html(self.title, swatches={s: STATUS_RGB[s] for s in (CLEAN, UNKNOWN, BLOCKED)}, note=note)


class Route(Layer):
    """The route over the memory from the robot to the goal side, and why it was or was not followed."""

    key, title, path = "route", "Route over the memory", "/evidence/route"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.line = None

    def unavailable(self, result: FrameResult) -> str | None:
        return _no_plan(result)

    def inputs(self, result: FrameResult) -> tuple:
        return (result.evidence,)

    def draw(self, result: FrameResult, previous) -> None:
        route = result.evidence.route
        if len(route) < 2:
            self.clear()
            return
        pts = np.column_stack([route, _ground_z(result, route) + 0.15]).astype(np.float32)
        segments = np.stack([pts[:-1], pts[1:]], axis=1)
        if self.line is None:
            self.line = self.scene.add_line_segments(f"{self.path}/line", segments, ROUTE_RGB, thickness=5.0,
                                                     thickness_units="screen")
        else:
            self.line.points = segments
            self.line.visible = True

    def clear(self) -> None:
        if self.line is not None:
            self.line.visible = False

    def legend(self, result: FrameResult) -> str:
        plan = result.evidence
        followed = "followed" if plan.kind == "route" else f"not followed: {plan.kind} chosen"
        length = float(np.hypot(*np.diff(plan.route, axis=0).T).sum()) if len(plan.route) > 1 else 0.0
        note = f"{length:.1f} m inside the window, cost-to-go {plan.ctg_robot:.1f}; {followed} ({plan.reason})"
        return legend_html(self.title, swatches={"route": ROUTE_RGB}, note=note)
