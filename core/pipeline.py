"""The staged, cached run of one frame: Frame + Config -> FrameResult.

Each stage declares the config parts it reads and the stages it needs; its cache key is (frame uid, hash of
those parts, upstream keys), so a change re-runs only what is downstream of it: k_nav re-runs the planner
alone, a class toggle the navigability image, N-SGP and planner, a G kernel change the G-SGP onward.
Stages run lazily: G-Nav never touches the camera, VG-Nav skips the D-SGP unless asked to show it.

    occupancy -> g_sgp -> g_predict -> g_lnps ----------------------.
    nav_image -> nav_cloud -> n_sgp -> vg_lnps (judge G-LNPs) ------+-> plan (costs, selection, command)
    camera_cloud -^        `-> d_sgp -> v_lnps (V-Nav candidates) -'
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from . import geometry, planner, visual
from .config import Config, KernelParams, section_hash
from .errors import FrameError
from .frame import Frame
from .grids import GridPrediction, grid_axes, grid_points, split_predictions
from .lnp import Command, LNPSet, Selection
from .sgp import SGPR
from .threads import resolve_threads, usable_cores

# Config parts each stage reads (dotted paths); the cache key hashes exactly these.
READS: dict[str, tuple[str, ...]] = {
    "occupancy": ("geometry.rho_g_m", "geometry.far_points", "geometry.r_min_m", "geometry.azimuth_stride",
                  "geometry.seam_margin_rad"),
    "g_sgp": ("geometry.kernel", "geometry.num_inducing", "geometry.inducing", "geometry.fit",
              "geometry.fit_every_frame", "engine"),
    "g_predict": ("geometry.surface_grid", "geometry.threshold_grid", "geometry.lnp_grid"),
    "g_lnps": ("geometry.var_threshold_mode", "geometry.var_km", "geometry.var_kv", "geometry.var_abs",
               "geometry.b_min_s_rad", "geometry.b_max_s_rad", "geometry.lnp_range", "geometry.subgoal_distance_m",
               "geometry.rho_g_m"),
    "nav_image": ("visual.segmenter",),
    "camera_cloud": ("visual.cloud_r_min_m", "visual.cloud_r_max_m", "visual.cloud_stride"),
    "nav_cloud": (),
    "n_sgp": ("visual.n_kernel", "visual.n_num_inducing", "visual.n_inducing", "visual.grid", "engine"),
    "d_sgp": ("visual.d_kernel", "visual.d_num_inducing", "visual.rho_v_m", "visual.rho_d_m", "visual.grid",
              "engine"),
    "vg_lnps": ("visual.fov_half_azimuth_rad", "visual.lnp_navigability", "visual.nav_rows_threshold",
                "visual.nav_threshold", "geometry.lnp_grid"),
    "v_lnps": ("visual.fov_half_azimuth_rad", "visual.v_lnp_candidates", "visual.nav_threshold",
               "visual.d_var_threshold", "visual.rho_v_m", "visual.rho_d_m", "geometry.b_min_s_rad",
               "geometry.b_max_s_rad", "geometry.lnp_grid"),
    "plan": ("planner", "motion", "visual.fov_half_azimuth_rad", "visual.nav_rows_threshold",
             "visual.nav_threshold", "geometry.lnp_grid", "geometry.rho_g_m", "visual.rho_d_m"),
}
STAGES = tuple(READS)

# Stages each stage consumes; the planner's inputs depend on the mode (see PLAN_DEPS).
DEPS: dict[str, tuple[str, ...]] = {
    "occupancy": (), "g_sgp": ("occupancy",), "g_predict": ("g_sgp",), "g_lnps": ("g_predict",),
    "nav_image": (), "camera_cloud": (), "nav_cloud": ("camera_cloud", "nav_image"), "n_sgp": ("nav_cloud",),
    "d_sgp": ("camera_cloud",), "vg_lnps": ("g_lnps", "n_sgp"), "v_lnps": ("d_sgp", "n_sgp"),
}
PLAN_DEPS = {"G": ("g_lnps", "g_predict"), "VG": ("vg_lnps", "g_predict", "n_sgp"),
             "V": ("v_lnps", "g_predict", "n_sgp")}
GEOMETRY_CHAIN = ("occupancy", "g_sgp", "g_predict", "g_lnps")

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _visual_pool() -> ThreadPoolExecutor:
    """One worker thread, shared by all pipelines, that runs the visual chain beside the geometric one."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vgnav-visual")
        return _pool


@dataclass(frozen=True)
class GPSummary:
    """What the workbench shows of a fitted SGP."""

    num_data: int
    num_inducing: int
    inducing_points: np.ndarray   # (M, 2) [a, b] rad
    elbo: float
    hyperparameters: dict[str, Any]


@dataclass
class FrameResult:
    """Every intermediate of one run, for drawing, plus per-stage wall times (ms) and recompute flags."""

    frame: Frame
    config: Config
    mode: str                                  # the mode asked for
    mode_used: str                             # the mode that ran (VG/V fall back to G without a camera)
    occupancy: geometry.OccupancySurface
    g_gp: GPSummary
    surface: GridPrediction                    # S_mu_g (mean) and S_sigma_g (var) on the display grid
    threshold_grid: GridPrediction             # the grid whose variance statistics set V_th
    lnp_grid: GridPrediction                   # candidate cells of G-LNPs
    v_th: float                                # variance threshold V_th
    free: np.ndarray                           # (rows, cols) bool on the LNP grid: var > V_th
    g_lnps: LNPSet                             # costed as G-LNPs (C_g) whatever the mode
    nav_image: visual.NavImage | None = None
    camera: visual.CameraCloud | None = None
    nav_values: np.ndarray | None = None       # (n,) iota of each camera point
    n_gp: GPSummary | None = None
    n_grid: GridPrediction | None = None       # N-SGP mean on the visual grid (var None)
    d_gp: GPSummary | None = None
    d_grid: GridPrediction | None = None       # D-SGP on the visual grid: mean rho_v - r, var
    vg_lnps: LNPSet | None = None              # the G-LNPs judged by the N-SGP, costed with C_vg
    v_lnps: LNPSet | None = None               # V-Nav candidates, costed with C_v
    lnps: LNPSet | None = None                 # the set the selection indexes (the mode's)
    selected: Selection | None = None
    command: Command = field(default_factory=planner.stop)
    goal_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    timings: dict[str, float] = field(default_factory=dict)       # ms spent in each stage this run
    recomputed: dict[str, bool] = field(default_factory=dict)     # False: served from the cache
    warnings: list[str] = field(default_factory=list)
    wall_ms: float = 0.0                                          # wall time of the whole run (ms)

    @property
    def total_ms(self) -> float:
        """Sum of this run's stage times (ms); more than wall_ms when the two chains ran side by side."""
        return float(sum(self.timings.values()))


def _gp_summary(gp: SGPR, n: int) -> GPSummary:
    return GPSummary(num_data=n, num_inducing=int(gp.num_inducing_used), inducing_points=gp.inducing_points,
                     elbo=float(gp.elbo()), hyperparameters=dict(gp.hyperparameters))


def _fit_gp(kernel: KernelParams, num_inducing: int, inducing: str, config: Config, inputs: np.ndarray,
            targets: np.ndarray) -> SGPR:
    engine = config.engine
    gp = SGPR.from_params(kernel, num_inducing=num_inducing, inducing=inducing, device=engine.device,
                          dtype=getattr(torch, engine.dtype), jitter=engine.jitter)
    return gp.fit(inputs, targets)


class _Run:
    """One run of the pipeline: every needed stage's key, planned up front, and the timings and flags."""

    def __init__(self, cache: dict[str, tuple[str, Any]], frame: Frame, config: Config,
                 needed: tuple[str, ...], plan_deps: tuple[str, ...]) -> None:
        self.cache, self.frame, self.config = cache, frame, config
        self.keys: dict[str, str] = {}
        for name in needed:   # `needed` lists every stage after its inputs
            deps = plan_deps if name == "plan" else DEPS[name]
            parts = [str(frame.uid), section_hash(config, *READS[name]) if READS[name] else "",
                     *(self.keys[d] for d in deps)]
            self.keys[name] = hashlib.blake2b("|".join(parts).encode(), digest_size=8).hexdigest()
        self.timings: dict[str, float] = {}
        self.recomputed: dict[str, bool] = {}

    def dirty(self, name: str) -> bool:
        """True when `name` must be computed (its cached key differs)."""
        cached = self.cache.get(name)
        return cached is None or cached[0] != self.keys[name]

    def stage(self, name: str, compute: Callable[[], Any]) -> Any:
        """Serve `name` from the cache when its key is unchanged, else compute it and time it (ms)."""
        if not self.dirty(name):
            self.timings[name], self.recomputed[name] = 0.0, False
            return self.cache[name][1]
        start = time.perf_counter()
        value = compute()
        self.timings[name] = (time.perf_counter() - start) * 1e3
        self.recomputed[name] = True
        self.cache[name] = (self.keys[name], value)
        return value


@contextmanager
def _threads(count: int) -> Iterator[None]:
    """Run the block with `count` torch threads (0: leave as is), restoring the previous count."""
    before = torch.get_num_threads()
    if count > 0 and count != before:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


class Pipeline:
    """Runs frames through the VG-SGP method, keeping the last result of every stage for reuse."""

    def __init__(self, config: Config | None = None) -> None:
        self.config = config if config is not None else Config()
        self._cache: dict[str, tuple[str, Any]] = {}

    def clear(self) -> None:
        """Forget every cached stage."""
        self._cache.clear()

    def run(self, frame: Frame, config: Config | None = None) -> FrameResult:
        """Compute (or reuse) every stage the mode needs for this frame; `config` replaces self.config.

        When both the G-SGP and a visual SGP must be fitted they run side by side, one torch thread each
        (`engine.parallel_chains`); FrameResult.wall_ms is the run's wall time, timings are per stage.
        """
        started = time.perf_counter()
        if config is not None:
            self.config = config
        cfg = self.config
        torch.set_flush_denormal(True)
        warnings: list[str] = []
        mode = cfg.planner.mode
        if mode in ("VG", "V") and not frame.has_camera:
            warnings.append(f"frame has no camera data: {mode}-Nav ran as G-Nav")
            mode = "G"
        need_n = mode != "G"
        need_d = frame.has_camera and (mode == "V" or cfg.visual.d_sgp_always)
        visual_stages = (("nav_image", "camera_cloud", "nav_cloud", "n_sgp") if need_n else ("camera_cloud",)) \
            + (("d_sgp",) if need_d else ())
        visual_stages = visual_stages if (need_n or need_d) else ()
        judge = ("vg_lnps",) if need_n else ()
        judge += ("v_lnps",) if mode == "V" else ()
        run = _Run(self._cache, frame, cfg, (*GEOMETRY_CHAIN, *visual_stages, *judge, "plan"), PLAN_DEPS[mode])

        # Fit the geometric and the visual SGPs side by side when both are due (one thread each: on a laptop
        # CPU that beats two threads per fit, since most of each fit is single-threaded M x M algebra).
        parallel = cfg.engine.parallel_chains and usable_cores() > 1 and run.dirty("g_sgp") and \
            any(run.dirty(s) for s in ("n_sgp", "d_sgp") if s in visual_stages)
        vis = None
        with _threads(1 if parallel else resolve_threads(cfg.engine.threads)):
            future = _visual_pool().submit(self._visual_chain, run, need_n, need_d) if parallel else None
            try:
                geo = self._geometry_chain(run)
            finally:
                vis = future.result() if future is not None else None
            if future is None and visual_stages:
                vis = self._visual_chain(run, need_n, need_d)
        occ, (_, g_summary), (surface, thr_grid, lnp_grid), (v_th, g_lnps, free) = geo
        if g_summary.num_inducing < cfg.geometry.num_inducing:
            warnings.append(f"G-SGP: only {g_summary.num_data} points, so {g_summary.num_inducing} inducing "
                            f"points instead of {cfg.geometry.num_inducing}")
        result = FrameResult(frame=frame, config=cfg, mode=cfg.planner.mode, mode_used=mode, occupancy=occ,
                             g_gp=g_summary, surface=surface, threshold_grid=thr_grid, lnp_grid=lnp_grid,
                             v_th=v_th, free=free, g_lnps=g_lnps, warnings=warnings)
        if vis is not None:
            self._judge(run, result, vis, mode)
        plan = run.stage("plan", lambda: self._plan(result, mode))
        result.g_lnps, result.vg_lnps, result.v_lnps, result.lnps, result.selected, result.command, \
            result.goal_xy = plan
        result.timings, result.recomputed = run.timings, run.recomputed
        result.wall_ms = (time.perf_counter() - started) * 1e3
        return result

    # ----------------------------------------------------------------- stages
    @staticmethod
    def _geometry_chain(run: _Run) -> tuple:
        """S_g -> G-SGP -> S_mu_g, S_sigma_g -> V_th -> G-LNPs."""
        frame, cfg = run.frame, run.config
        geo = cfg.geometry
        occ = run.stage("occupancy", lambda: geometry.occupancy_surface(
            frame.lidar_points, geo, organized_shape=frame.meta.get("lidar_shape")))
        g_gp, g_summary = run.stage("g_sgp", lambda: Pipeline._g_sgp(occ, cfg))
        grids = run.stage("g_predict", lambda: Pipeline._g_predict(g_gp, cfg))

        def g_lnps_stage() -> tuple[float, LNPSet, np.ndarray]:
            v_th = geometry.variance_threshold(grids[1], geo)
            lnps, free, _ = geometry.find_g_lnps(grids[2], v_th, geo, frame.T_world_lidar)
            return v_th, lnps, free

        return occ, (g_gp, g_summary), grids, run.stage("g_lnps", g_lnps_stage)

    @staticmethod
    def _g_sgp(occ: geometry.OccupancySurface, cfg: Config) -> tuple[SGPR, GPSummary]:
        geo = cfg.geometry
        gp = _fit_gp(geo.kernel, geo.num_inducing, geo.inducing, cfg, occ.inputs, occ.occupancy)
        if geo.fit_every_frame:
            fit = geo.fit
            gp.optimize(iterations=fit.iterations, optimizer=fit.optimizer, learning_rate=fit.learning_rate,
                        fit_inducing=fit.fit_inducing, fit_noise=fit.fit_noise)
        return gp, _gp_summary(gp, occ.occupancy.size)

    @staticmethod
    def _g_predict(gp: SGPR, cfg: Config) -> tuple[GridPrediction, GridPrediction, GridPrediction]:
        geo = cfg.geometry
        axes = [grid_axes(g) for g in (geo.surface_grid, geo.threshold_grid, geo.lnp_grid)]
        mean, var = gp.predict(np.concatenate([grid_points(*a) for a in axes]))
        surface, thr, lnp = split_predictions(axes, mean, var)
        return surface, thr, lnp

    @staticmethod
    def _visual_chain(run: _Run, need_n: bool, need_d: bool) -> dict[str, Any]:
        """I_nav -> camera cloud -> navigability cloud -> N-SGP, and the D-SGP; independent of the geometry."""
        torch.set_flush_denormal(True)   # per thread
        frame, cfg = run.frame, run.config
        vis = cfg.visual
        out: dict[str, Any] = {}
        cam = out["camera"] = run.stage("camera_cloud", lambda: visual.camera_cloud(frame, vis))
        if cam.azimuth.size == 0:
            raise FrameError(f"no camera points between {vis.cloud_r_min_m} m and {vis.cloud_r_max_m} m")
        axes = grid_axes(vis.grid)
        shape = (axes[1].size, axes[0].size)
        if need_n:
            nav = out["nav_image"] = run.stage("nav_image", lambda: visual.navigability_image(frame, vis.segmenter))
            values = out["nav_values"] = run.stage("nav_cloud", lambda: visual.navigability_values(cam, nav))

            def n_stage() -> tuple[SGPR, GPSummary, GridPrediction]:
                inputs = np.stack([cam.azimuth, cam.elevation], axis=1)
                gp = _fit_gp(vis.n_kernel, vis.n_num_inducing, vis.n_inducing, cfg, inputs, values)
                mean = gp.predict_mean(grid_points(*axes))
                return gp, _gp_summary(gp, values.size), GridPrediction(*axes, mean.reshape(shape), None)

            out["n_gp"], out["n_summary"], out["n_grid"] = run.stage("n_sgp", n_stage)
        if need_d:
            def d_stage() -> tuple[GPSummary, GridPrediction] | tuple[None, None]:
                near = cam.rng < vis.rho_d_m
                if near.sum() < 2:
                    return None, None
                inputs = np.stack([cam.azimuth[near], cam.elevation[near]], axis=1)
                gp = _fit_gp(vis.d_kernel, vis.d_num_inducing, "stride", cfg, inputs, vis.rho_v_m - cam.rng[near])
                mean, var = gp.predict(grid_points(*axes))
                return _gp_summary(gp, int(near.sum())), GridPrediction(*axes, mean.reshape(shape), var.reshape(shape))

            out["d_summary"], out["d_grid"] = run.stage("d_sgp", d_stage)
        return out

    @staticmethod
    def _judge(run: _Run, result: FrameResult, vis_out: dict[str, Any], mode: str) -> None:
        """Fill the visual fields of the result, the VG-LNPs (G-LNPs judged by the N-SGP) and the V-LNPs."""
        cfg, frame = run.config, run.frame
        vis = cfg.visual
        result.camera = vis_out["camera"]
        result.nav_image, result.nav_values = vis_out.get("nav_image"), vis_out.get("nav_values")
        result.n_gp, result.n_grid = vis_out.get("n_summary"), vis_out.get("n_grid")
        result.d_gp, result.d_grid = vis_out.get("d_summary"), vis_out.get("d_grid")
        if result.nav_image is not None and result.nav_image.unknown_classes:
            result.warnings.append(f"navigable classes not in this frame: {', '.join(result.nav_image.unknown_classes)}"
                                   f" (frame classes: {', '.join(frame.class_names)})")
        if "d_grid" in vis_out and result.d_grid is None:
            result.warnings.append(f"D-SGP: fewer than 2 camera points nearer than rho_d = {vis.rho_d_m} m")
        n_gp = vis_out.get("n_gp")
        if n_gp is not None:
            def vg_stage() -> LNPSet:
                lnps = result.g_lnps
                if vis.lnp_navigability == "point":
                    score = n_gp.predict_mean(np.stack([lnps.azimuth, lnps.elevation], axis=1)) \
                        if len(lnps) else np.zeros(0)
                    return visual.judge_lnps(lnps, nav_score=score, params=vis, point_test=True)
                score = visual.strip_navigability(lnps.azimuth, result.n_grid, vis.nav_threshold,
                                                  cfg.geometry.lnp_grid.azimuth_step_rad)
                return visual.judge_lnps(lnps, nav_score=score, params=vis, point_test=False)

            result.vg_lnps = run.stage("vg_lnps", vg_stage)
        if mode == "V":
            def v_stage() -> LNPSet:
                if result.d_grid is None:
                    return LNPSet("V", *(np.zeros(0),) * 3, np.zeros((0, 3)), np.zeros((0, 3)),
                                  np.zeros(0, bool), np.zeros(0, bool), np.zeros(0))
                azimuths = grid_axes(cfg.geometry.lnp_grid)[0]
                return visual.find_v_lnps(result.d_grid, result.n_grid, azimuths=azimuths, geometry=cfg.geometry,
                                          params=vis, T_world_lidar=frame.T_world_lidar)

            result.v_lnps = run.stage("v_lnps", v_stage)

    def _plan(self, result: FrameResult, mode: str) -> tuple:
        cfg, frame = result.config, result.frame
        p = cfg.planner
        goal_xy = frame.goal if (p.use_frame_goal and frame.goal is not None) else np.array([p.goal_x_m, p.goal_y_m])
        g_lnps = planner.goal_cost(result.g_lnps, goal_xy, p)
        vg_lnps = v_lnps = None
        if result.vg_lnps is not None:
            vg_lnps = planner.mode_cost(planner.goal_cost(result.vg_lnps, goal_xy, p), p)
        if result.v_lnps is not None:
            v_lnps = planner.mode_cost(planner.goal_cost(result.v_lnps, goal_xy, p), p)
        lnps = {"G": g_lnps, "VG": vg_lnps, "V": v_lnps}[mode]
        a_goal, d_goal = planner.goal_in_lidar(goal_xy, frame.T_world_lidar)
        selection = self._goal_selection(result, mode, goal_xy, a_goal, d_goal)
        if selection is None:
            selection = planner.select_lnp(lnps)
        if selection.kind in ("lnp", "goal"):
            command = planner.motion_command(selection.rho, selection.azimuth, cfg.motion)
        else:
            command = planner.stop()
        return g_lnps, vg_lnps, v_lnps, lnps, selection, command, np.asarray(goal_xy, float)

    @staticmethod
    def _goal_selection(result: FrameResult, mode: str, goal_xy: np.ndarray, a_goal: float,
                        d_goal: float) -> Selection | None:
        cfg = result.config
        p, vis = cfg.planner, cfg.visual
        goal_world = np.array([goal_xy[0], goal_xy[1], result.frame.pose[2, 3]])
        if d_goal <= p.goal_tolerance_m:
            return Selection("reached", None, a_goal, 0.0, d_goal, goal_world, 0.0,
                             f"goal within {p.goal_tolerance_m} m")
        if not p.goal_mode:
            return None
        in_fov = abs(a_goal) < vis.fov_half_azimuth_rad
        if mode == "V":
            clear = in_fov and d_goal <= vis.rho_d_m
            reason = "goal in view, nearer than rho_d"
        else:
            free_range = cfg.geometry.rho_g_m - result.surface.mean_at(a_goal, 0.0)
            clear = d_goal < free_range
            reason = f"goal nearer ({d_goal:.2f} m) than the free range {free_range:.2f} m in its direction"
        if clear and mode != "G" and in_fov and result.n_grid is not None:
            rows = visual.strip_navigability(np.array([a_goal]), result.n_grid, vis.nav_threshold,
                                             cfg.geometry.lnp_grid.azimuth_step_rad)
            clear = bool(rows[0] > vis.nav_rows_threshold)
            reason += ", visually navigable"
        if not clear:
            return None
        return Selection("goal", None, a_goal, 0.0, d_goal, goal_world, 0.0, reason)
