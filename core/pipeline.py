"""The staged, cached run of one frame through the VG-SGP method: Frame + Config -> FrameResult.

Each stage declares the config parts it reads and the stages it needs (`READS`, `DEPS`; the cache is
`core.stages`), so a change re-runs only what is downstream of it: k_nav re-runs the planner alone, a class
toggle the navigability image, N-SGP and planner, a G kernel change the G-SGP onward. The mode (`core.modes`)
says which stages run: G-Nav never touches the camera, VG-Nav skips the D-SGP unless asked to show it.

    occupancy -> g_sgp -> g_predict -> g_lnps ----------------------.
    nav_image -> nav_cloud -> n_sgp -> vg_lnps (judge G-LNPs) ------+-> plan (costs, selection, command)
    camera_cloud -^        `-> d_sgp -> v_lnps (V-Nav candidates) -'
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from . import geometry, planner, visual
from .config import Config, PlannerParams
from .errors import FrameError
from .evidence.plan import PlannerState
from .evidence.stages import evidence_chain, evidence_selection
from .frame import Frame
from .grids import GridPrediction, grid_axes, grid_points, split_predictions
from .lnp import LNPSet
from .modes import MODES, Mode, mode_for, mode_named, without_camera
from .result import FrameResult, GPSummary
from .sgp import SGPR
from .stages import StageCache, StageRun, closure, side_pool, torch_threads
from .threads import resolve_threads, usable_cores

# Config parts each stage reads (dotted paths); the cache key hashes exactly these.
READS: dict[str, tuple[str, ...]] = {
    "occupancy": ("geometry.rho_g_m", "geometry.far_points", "geometry.r_min_m", "geometry.azimuth_stride",
                  "geometry.seam_margin_rad", "geometry.input_decimals"),
    "g_sgp": ("geometry.kernel", "geometry.num_inducing", "geometry.inducing", "geometry.truncation", "geometry.fit",
              "geometry.fit_every_frame", "engine"),
    "g_predict": ("geometry.surface_grid", "geometry.threshold_grid", "geometry.lnp_grid"),
    "g_lnps": ("geometry.var_threshold_mode", "geometry.var_km", "geometry.var_kv", "geometry.var_abs",
               "geometry.b_min_s_rad", "geometry.b_max_s_rad", "geometry.lnp_range", "geometry.subgoal_distance_m",
               "geometry.rho_g_m", "geometry.lnp_rule"),
    "nav_image": ("visual.segmenter", "visual.image_downsample"),
    "camera_cloud": ("visual.cloud_r_min_m", "visual.cloud_r_max_m", "visual.cloud_stride", "visual.image_downsample",
                     "visual.angle_frame", "visual.cloud_range_origin"),
    "nav_cloud": (),
    "n_sgp": ("visual.n_kernel", "visual.n_num_inducing", "visual.n_inducing", "visual.grid", "engine"),
    "d_sgp": ("visual.d_kernel", "visual.d_num_inducing", "visual.rho_v_m", "visual.rho_d_m", "visual.grid",
              "engine"),
    "vg_lnps": ("visual.fov_half_azimuth_rad", "visual.lnp_navigability", "visual.nav_rows_threshold",
                "visual.nav_threshold", "geometry.lnp_grid", "visual.strip_columns", "visual.strip_width_columns",
                "visual.full_strip_as_outside_fov", "visual.score_at_threshold", "visual.angle_frame",
                "visual.support_radius_rad"),
    "v_lnps": ("visual.fov_half_azimuth_rad", "visual.v_lnp_candidates", "visual.nav_threshold",
               "visual.d_var_threshold", "visual.rho_v_m", "visual.rho_d_m", "geometry.b_min_s_rad",
               "geometry.b_max_s_rad", "geometry.lnp_grid", "visual.angle_frame"),
    # the evidence-aware planner (core/evidence): one frame's cells, the memory, the plan over it
    "ground": ("evidence.memory", "visual.segmenter"),
    "memory": ("evidence.memory",),
    "evidence": ("evidence", "planner", "visual.fov_half_azimuth_rad"),
    "plan": ("planner", "motion", "visual.fov_half_azimuth_rad", "visual.nav_rows_threshold",
             "visual.nav_threshold", "geometry.lnp_grid", "geometry.rho_g_m", "visual.rho_d_m", "evidence"),
}
STAGES = tuple(READS)

# Stages each stage consumes; the planner's inputs depend on the mode (`Mode.plan_deps`).
DEPS: dict[str, tuple[str, ...]] = {
    "occupancy": (), "g_sgp": ("occupancy",), "g_predict": ("g_sgp",), "g_lnps": ("g_predict",),
    "nav_image": (), "camera_cloud": (), "nav_cloud": ("camera_cloud", "nav_image"), "n_sgp": ("nav_cloud",),
    "d_sgp": ("camera_cloud",), "vg_lnps": ("g_lnps", "n_sgp"), "v_lnps": ("d_sgp", "n_sgp"),
    "ground": (), "memory": ("ground",), "evidence": ("memory", "g_lnps"),
    "plan": (),
}
STATEFUL = ("memory", "evidence")   # stages that read the state carried from the previous frame
EVIDENCE_LABELS = "ground"          # its key also says whether the mode reads the camera's labels
LNP_SETS = tuple(m.lnps for m in MODES.values())   # the FrameResult fields the planner costs


class Pipeline:
    """Runs frames through the VG-SGP method, keeping the last result of every stage for reuse."""

    def __init__(self, config: Config | None = None, *, cache: StageCache | None = None) -> None:
        self.config = config if config is not None else Config()
        self.cache = cache if cache is not None else StageCache()

    def clear(self) -> None:
        """Forget every cached stage."""
        self.cache.clear()

    def run(self, frame: Frame, config: Config | None = None, *, state: PlannerState | None = None) -> FrameResult:
        """Compute (or reuse) every stage the mode needs for this frame; `config` replaces self.config.

        When both the G-SGP and a visual SGP must be fitted they run side by side, one torch thread each
        (`engine.parallel_chains`); FrameResult.wall_ms is the run's wall time, timings are per stage.
        `state` is what the previous frame's result handed on (`FrameResult.state`; None: start afresh): the
        evidence-aware planner's memory and commitment. The reference procedure reads none and passes it on.
        """
        started = time.perf_counter()
        if config is not None:
            self.config = config
        cfg = self.config
        torch.set_flush_denormal(True)
        warnings: list[str] = []
        mode = mode_for(cfg.planner.mode, cfg.evidence.enabled)
        if mode.needs_camera and not frame.has_camera:
            fallback = without_camera(mode)
            warnings.append(f"frame has no camera data: {mode.name}-Nav ran as {fallback.name}-Nav")
            mode = fallback
        show_d = ("d_sgp",) if frame.has_camera and cfg.visual.d_sgp_always else ()
        deps = {**DEPS, "plan": mode.plan_deps}
        needed = closure((*mode.stages, *show_d, "plan"), deps)
        token = state.token if state is not None else ""
        extra = {name: token for name in STATEFUL}
        extra[EVIDENCE_LABELS] = "labels" if mode.needs_camera else "heights"
        run = StageRun(self.cache, frame.uid, cfg, needed, reads=READS, deps=deps, extra=extra)
        need_n, need_d = "n_sgp" in needed, "d_sgp" in needed

        # Fit the geometric and the visual SGPs side by side when both are due (one thread each: on a laptop
        # CPU that beats two threads per fit, since most of each fit is single-threaded M x M algebra).
        parallel = cfg.engine.parallel_chains and usable_cores() > 1 and run.dirty("g_sgp") and \
            any(run.dirty(s) for s in ("n_sgp", "d_sgp") if s in needed)
        vis = None
        with torch_threads(1 if parallel else resolve_threads(cfg.engine.threads)):
            future = side_pool().submit(_visual_chain, run, frame, cfg, need_n, need_d) if parallel else None
            try:
                geo = _geometry_chain(run, frame, cfg)
            finally:
                vis = future.result() if future is not None else None
            if future is None and "camera_cloud" in needed:
                vis = _visual_chain(run, frame, cfg, need_n, need_d)
        occ, g_gp, g_summary, (surface, thr_grid, lnp_grid), (v_th, g_lnps, free) = geo
        if g_summary.num_inducing < cfg.geometry.num_inducing:
            warnings.append(f"G-SGP: only {g_summary.num_data} points, so {g_summary.num_inducing} inducing "
                            f"points instead of {cfg.geometry.num_inducing}")
        result = FrameResult(frame=frame, config=cfg, mode=cfg.planner.mode, mode_used=mode.name, occupancy=occ,
                             g_gp=g_summary, surface=surface, threshold_grid=thr_grid, lnp_grid=lnp_grid,
                             v_th=v_th, free=free, g_lnps=g_lnps, warnings=warnings)
        if vis is not None:
            _take_visual(result, vis)
            _judge(run, result, vis.get("n_gp"), with_v="v_lnps" in needed)
        result.state = state
        if mode.evidence:
            evidence_chain(run, result, state, labels=mode.needs_camera)
        plan = run.stage("plan", lambda: _plan(result, mode, g_gp))
        result.g_lnps, result.vg_lnps, result.v_lnps, result.lnps, result.selected, result.command, \
            result.goal_xy = plan
        result.timings, result.recomputed = run.timings, run.recomputed
        result.wall_ms = (time.perf_counter() - started) * 1e3
        return result


# --------------------------------------------------------------------- geometry chain
def _geometry_chain(run: StageRun, frame: Frame, cfg: Config) -> tuple:
    """S_g -> G-SGP -> S_mu_g, S_sigma_g -> V_th -> G-LNPs."""
    geo = cfg.geometry
    occ = run.stage("occupancy", lambda: geometry.occupancy_surface(
        frame.lidar_points, geo, organized_shape=frame.meta.get("lidar_shape")))
    g_gp, g_summary = run.stage("g_sgp", lambda: _g_sgp(occ, cfg))
    grids = run.stage("g_predict", lambda: _g_predict(g_gp, cfg))
    return occ, g_gp, g_summary, grids, run.stage("g_lnps", lambda: _g_lnps(grids, frame, cfg))


def _g_sgp(occ: geometry.OccupancySurface, cfg: Config) -> tuple[SGPR, GPSummary]:
    gp = geometry.fit_g_sgp(occ, cfg)
    return gp, GPSummary.of(gp, occ.occupancy.size)


def _g_predict(gp: SGPR, cfg: Config) -> tuple[GridPrediction, GridPrediction, GridPrediction]:
    geo = cfg.geometry
    axes = [grid_axes(g) for g in (geo.surface_grid, geo.threshold_grid, geo.lnp_grid)]
    mean, var = gp.predict(np.concatenate([grid_points(*a) for a in axes]))
    surface, thr, lnp = split_predictions(axes, mean, var)
    return surface, thr, lnp


def _g_lnps(grids: tuple[GridPrediction, ...], frame: Frame, cfg: Config) -> tuple[float, LNPSet, np.ndarray]:
    v_th = geometry.variance_threshold(grids[1], cfg.geometry)
    lnps, free, _ = geometry.find_g_lnps(grids[2], v_th, cfg.geometry, frame.T_world_lidar)
    return v_th, lnps, free


# --------------------------------------------------------------------- visual chain
def _visual_chain(run: StageRun, frame: Frame, cfg: Config, need_n: bool, need_d: bool) -> dict[str, Any]:
    """I_nav -> camera cloud -> navigability cloud -> N-SGP, and the D-SGP; independent of the geometry."""
    torch.set_flush_denormal(True)   # per thread
    vis = cfg.visual
    out: dict[str, Any] = {}
    cam = out["camera"] = run.stage("camera_cloud", lambda: visual.camera_cloud(frame, vis))
    if cam.azimuth.size == 0:
        raise FrameError(f"no camera points between {vis.cloud_r_min_m} m and {vis.cloud_r_max_m} m")
    if need_n:
        nav = out["nav_image"] = run.stage("nav_image", lambda: visual.navigability_image(
            frame, vis.segmenter, downsample=vis.image_downsample))
        values = out["nav_values"] = run.stage("nav_cloud", lambda: visual.navigability_values(cam, nav))
        out["n_gp"], out["n_summary"], out["n_grid"], out["n_support"] = run.stage(
            "n_sgp", lambda: _n_sgp(cam, values, cfg))
    if need_d:
        out["d_summary"], out["d_grid"] = run.stage("d_sgp", lambda: _d_sgp(cam, cfg))
    return out


def _visual_axes(cfg: Config) -> tuple[tuple[np.ndarray, np.ndarray], tuple[int, int]]:
    axes = grid_axes(cfg.visual.grid)
    return axes, (axes[1].size, axes[0].size)


def _n_sgp(cam: visual.CameraCloud, values: np.ndarray,
           cfg: Config) -> tuple[SGPR, GPSummary, GridPrediction, visual.CameraSupport]:
    """The N-SGP fitted on the navigability cloud, its mean on the visual grid and the camera data's angular support
    there (the points before the stride; its distances are computed when a reader first asks)."""
    vis = cfg.visual
    axes, shape = _visual_axes(cfg)
    gp = geometry.fit_sgp(vis.n_kernel, cam.n_inputs, values, num_inducing=vis.n_num_inducing,
                          inducing=vis.n_inducing, engine=cfg.engine)
    mean = gp.predict_mean(grid_points(*axes))
    return (gp, GPSummary.of(gp, values.size), GridPrediction(*axes, mean.reshape(shape), None),
            visual.camera_support(cam.support_inputs, *axes))


def _d_sgp(cam: visual.CameraCloud, cfg: Config) -> tuple[GPSummary, GridPrediction] | tuple[None, None]:
    vis = cfg.visual
    near = cam.rng < vis.rho_d_m
    if near.sum() < 2:
        return None, None
    axes, shape = _visual_axes(cfg)
    gp = geometry.fit_sgp(vis.d_kernel, np.stack([cam.azimuth[near], cam.elevation[near]], axis=1),
                          vis.rho_v_m - cam.rng[near], num_inducing=vis.d_num_inducing, inducing="stride",
                          engine=cfg.engine)
    mean, var = gp.predict(grid_points(*axes))
    return GPSummary.of(gp, int(near.sum())), GridPrediction(*axes, mean.reshape(shape), var.reshape(shape))


def _take_visual(result: FrameResult, vis_out: dict[str, Any]) -> None:
    """Fill the visual fields of the result from the visual chain, with its warnings."""
    vis = result.config.visual
    result.camera = vis_out["camera"]
    result.nav_image, result.nav_values = vis_out.get("nav_image"), vis_out.get("nav_values")
    result.n_gp, result.n_grid = vis_out.get("n_summary"), vis_out.get("n_grid")
    result.n_support = vis_out.get("n_support")
    result.d_gp, result.d_grid = vis_out.get("d_summary"), vis_out.get("d_grid")
    if result.nav_image is not None and result.nav_image.unknown_classes:
        result.warnings.append(f"navigable classes not in this frame: {', '.join(result.nav_image.unknown_classes)}"
                               f" (frame classes: {', '.join(result.frame.class_names)})")
    if "d_grid" in vis_out and result.d_grid is None:
        result.warnings.append(f"D-SGP: fewer than 2 camera points nearer than rho_d = {vis.rho_d_m} m")


# --------------------------------------------------------------------- judge
def _judge(run: StageRun, result: FrameResult, n_gp: SGPR | None, *, with_v: bool) -> None:
    """The VG-LNPs (G-LNPs judged by the N-SGP) and, for V-Nav, the V-LNPs."""
    if n_gp is not None:
        result.vg_lnps = run.stage("vg_lnps", lambda: _vg_lnps(result, n_gp))
    if with_v:
        result.v_lnps = run.stage("v_lnps", lambda: _v_lnps(result, n_gp))


def _vg_lnps(result: FrameResult, n_gp: SGPR) -> LNPSet:
    """The G-LNPs judged: by the N-SGP at the LNP (point) or by the strip of grid columns each is given."""
    vis, lnps, frame = result.config.visual, result.g_lnps, result.frame
    if vis.lnp_navigability == "point":
        score = n_gp.predict_mean(visual.lnp_angles(lnps, frame, vis.angle_frame)) if len(lnps) else np.zeros(0)
        return visual.judge_lnps(lnps, nav_score=score, params=vis, point_test=True)
    in_fov = np.abs(lnps.azimuth) < vis.fov_half_azimuth_rad
    own = vis.strip_columns == "own_azimuth"
    azimuth = visual.lnp_angles(lnps, frame, vis.angle_frame)[:, 0] if own and len(lnps) else lnps.azimuth
    columns = visual.strip_columns(azimuth, in_fov, result.n_grid.azimuth, params=vis,
                                   lnp_grid_azimuth=result.lnp_grid.azimuth,
                                   strip_width_rad=result.config.geometry.lnp_grid.azimuth_step_rad)
    navigable = result.n_grid.mean > vis.nav_threshold
    return visual.judge_lnps(lnps, nav_score=visual.strip_rows(columns, navigable), params=vis, point_test=False,
                             columns=columns, navigable_cells=navigable, support=result.n_support,
                             support_radius_rad=vis.support_radius_rad)


def _v_lnps(result: FrameResult, n_gp: SGPR | None) -> LNPSet:
    """V-LNPs on the D-SGP; outside the LiDAR frame their N-SGP score is predicted at their own angles."""
    cfg = result.config
    if result.d_grid is None:
        return LNPSet("V", *(np.zeros(0),) * 3, np.zeros((0, 3)), np.zeros((0, 3)),
                      np.zeros(0, bool), np.zeros(0, bool), np.zeros(0))
    azimuths = grid_axes(cfg.geometry.lnp_grid)[0]
    lnps = visual.find_v_lnps(result.d_grid, result.n_grid, azimuths=azimuths, geometry=cfg.geometry,
                              params=cfg.visual, T_world_lidar=result.frame.T_world_lidar)
    if cfg.visual.angle_frame == "lidar" or n_gp is None or len(lnps) == 0:
        return lnps
    score = n_gp.predict_mean(visual.lnp_angles(lnps, result.frame, cfg.visual.angle_frame))
    return lnps.with_(navigable=score > cfg.visual.nav_threshold, nav_score=score)


# --------------------------------------------------------------------- plan
def _plan(result: FrameResult, mode: Mode, g_gp: SGPR) -> tuple:
    """Every LNP set costed for the goal, the mode's selection (goal mode first) and its motion command."""
    cfg, frame = result.config, result.frame
    p = cfg.planner
    goal_xy = planner.resolve_goal(frame.goal, p)
    T_plan = planner.plan_transform(frame.pose, frame.T_base_lidar, p)
    if mode.evidence:
        return evidence_selection(result, mode, goal_xy)
    costed = {name: _costed(getattr(result, name), goal_xy, p, T_plan) for name in LNP_SETS}
    lnps = costed[mode.lnps]
    if p.goal_free_range == "gsgp":
        def g_mean_at(a: float, b: float) -> float:
            return float(g_gp.predict_mean(np.array([[a, b]]))[0])
    else:
        g_mean_at = result.surface.mean_at
    selection = planner.goal_selection(goal_xy, T_plan, float(frame.pose[2, 3]), by_depth=mode.goal_by_depth,
                                       by_camera=mode.needs_camera, config=cfg, g_mean_at=g_mean_at,
                                       n_grid=result.n_grid, lnp_count=len(lnps))
    if selection is None:
        selection = planner.select_lnp(lnps, tie_break=p.tie_break)
    if selection.moves:
        command = planner.motion_command(selection.rho, selection.azimuth, cfg.motion)
    else:
        command = planner.stop()
    return costed["g_lnps"], costed["vg_lnps"], costed["v_lnps"], lnps, selection, command, goal_xy


def _costed(lnps: LNPSet | None, goal_xy: np.ndarray, params: PlannerParams,
            T_plan: np.ndarray) -> LNPSet | None:
    """C_g for the goal, then the cost of the mode whose LNPs these are (C_g, C_vg or C_v)."""
    if lnps is None:
        return None
    return mode_named(lnps.kind).cost(planner.goal_cost(lnps, goal_xy, params, T_world_lidar=T_plan), params)
