"""The evidence-aware planner's stages in the pipeline: one frame's cells, the memory, the plan, the selection.

    ground (the frame's cells; VG: with its navigability image) -> memory (+ the previous frame's state)
        -> evidence (+ G-LNPs) -> plan

`ground` depends on the frame alone, `memory` and `evidence` also on the state carried from the previous frame
(its token is part of their cache keys), so re-running a frame with a changed parameter reuses the memory it
was given and never adds the frame twice.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .. import planner, visual
from ..lnp import LNPSet, Selection
from ..modes import Mode
from .judge import CLEAN
from .memory import observe, remember
from .plan import EvidencePlan, PlannerState, commitment_of, plan_evidence

if TYPE_CHECKING:
    from ..frame import Frame
    from ..result import FrameResult
    from ..stages import StageRun


def evidence_chain(run: StageRun, result: FrameResult, state: PlannerState | None, *, labels: bool) -> None:
    """Add the frame to the memory and plan over it: fills result.evidence, result.nav_image (with labels) and
    result.state, the state the next frame starts from."""
    cfg, frame = result.config, result.frame
    params = cfg.evidence

    def ground() -> tuple:
        nav = visual.navigability_image(frame, cfg.visual.segmenter) if labels else None   # full resolution
        return nav, observe(frame, None if nav is None else nav.image, params.memory)

    nav_image, obs = run.stage("ground", ground)
    if nav_image is not None:
        result.nav_image = nav_image
    before = state.memory if state is not None else None
    memory = run.stage("memory", lambda: remember(before, obs, frame, params.memory))
    goal_xy = planner.resolve_goal(frame.goal, cfg.planner)
    previous = state.commitment if state is not None else None
    plan = run.stage("evidence", lambda: plan_evidence(memory, result.g_lnps.xyz_world[:, :2], frame.pose[:2, 3],
                                                       goal_xy, previous, params, labels=labels))
    result.evidence = plan
    result.state = PlannerState(memory, commitment_of(plan), PlannerState.derived(run.keys["evidence"]))


def camera_half_fov(frame: Frame, fallback: float) -> float:
    """Half the camera's horizontal field of view (rad) from the frame's intrinsics and image width, else
    `fallback`."""
    size = frame.image_size
    if frame.intrinsics is None or size is None:
        return fallback
    return float(math.atan2(size[1] / 2.0, frame.intrinsics[0, 0]))


def evidence_selection(result: FrameResult, mode: Mode, goal_xy: np.ndarray) -> tuple:
    """The planner stage's outputs (as the pipeline's `_plan`) from the evidence plan: the LNP sets with C_g
    and their evidence cost (the goal's cost through each, scaled to [0, 1], blocked = 1), the selection, the
    command."""
    cfg, frame, plan = result.config, result.frame, result.evidence
    g = planner.goal_cost(result.g_lnps, goal_xy, cfg.planner)
    judged = plan.judged
    finite = judged.cost[np.isfinite(judged.cost)]
    cost = np.where(np.isfinite(judged.cost), judged.cost / max(float(finite.max()) if finite.size else 1.0, 1e-9),
                    1.0)
    if mode.needs_camera:
        half = camera_half_fov(frame, cfg.visual.fov_half_azimuth_rad) if cfg.evidence.judge.fov_from_camera \
            else cfg.visual.fov_half_azimuth_rad
        vg = g.with_(kind="VG", in_fov=np.abs(g.azimuth) < half, navigable=judged.status == CLEAN,
                     nav_score=judged.unseen_share, cost=cost)
        g_set, lnps = g.with_(cost=g.c_g), vg
    else:
        g_set = lnps = g.with_(cost=cost)
        vg = None
    selection = _selection(result, lnps, plan, goal_xy)
    if selection.kind in ("lnp", "goal", "route"):
        command = planner.motion_command(selection.rho, selection.azimuth, cfg.motion)
    else:
        command = planner.stop()
    return g_set, vg, None, lnps, selection, command, goal_xy


def _selection(result: FrameResult, lnps: LNPSet, plan: EvidencePlan, goal_xy: np.ndarray) -> Selection:
    frame, tol = result.frame, result.config.planner.goal_tolerance_m
    T = frame.T_world_lidar
    a_goal, d_goal = planner.goal_in_lidar(goal_xy, T)
    goal_world = np.array([goal_xy[0], goal_xy[1], float(frame.pose[2, 3])])
    if d_goal <= tol:
        return Selection("reached", None, a_goal, 0.0, d_goal, goal_world, 0.0, f"goal within {tol} m")
    if plan.kind == "goal":
        return Selection("goal", None, a_goal, 0.0, d_goal, goal_world, plan.cost, plan.reason)
    if plan.kind == "lnp" and plan.index is not None:
        i = plan.index
        return Selection("lnp", i, float(lnps.azimuth[i]), float(lnps.elevation[i]), float(lnps.rho[i]),
                         lnps.xyz_world[i].copy(), plan.cost, plan.reason)
    if plan.target_xy is None:
        return Selection("none", None, 0.0, 0.0, 0.0, np.full(3, np.nan), math.inf, plan.reason)
    world = np.array([plan.target_xy[0], plan.target_xy[1], float(T[2, 3])])
    local = np.linalg.inv(T) @ np.append(world, 1.0)
    rho = float(math.hypot(local[0], local[1]))
    return Selection("route", None, float(math.atan2(local[1], local[0])), float(math.atan2(local[2], rho)), rho,
                     world, plan.cost, plan.reason)
