"""Closed-loop trials: the engine drives the simulated Jackal from a start to a goal; metrics per trial.

Each trial steps `core/sim/loop.py`'s ClosedLoop (the live simulation steps the same one): every
1 / sim.plan_rate_hz of simulated time the sensors are rendered and the engine selects a new LNP (or the goal,
in goal mode), which the motion law tracks every 1 / sim.control_rate_hz. This is the reference's structure:
its node publishes the selected LNP as a world sub-goal that a separate controller tracks at its own rate
(5 Hz); when the node finds no LNP it publishes nothing and the controller keeps the last sub-goal, as here.
The loop's rules say when a trial ends: goal (success), stuck or time limit; and when it entered mud or
high-slope ground.

Each trial runs with its scenario's documented settings (world file, scenarios.<name>.settings: e.g. the
paper's k_nav > 0.5 in simulation) applied over the config, except for parameters the caller keeps.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import Config, config_from_dict, with_changes
from ..errors import ConfigError
from ..frame import Frame
from ..lnp import Selection
from ..modes import mode_named
from ..threads import WAIT_POLICY_ENV, exit_with_parent, usable_cores
from .loop import ClosedLoop, Outcome, Step
from .mesh import WorldScene
from .profile import Profile, process_age_s
from .profiles import sensor_profile
from .simulator import Simulator, check_goal, check_pose, scene_for
from .world import World, world_from_dict

if TYPE_CHECKING:
    from ..result import FrameResult

# The rows of the paper's Table I: (label, mode, scenario).
TABLE_ROWS: tuple[tuple[str, str, str], ...] = (
    ("G-Nav", "G", "paper_hsg"),
    ("V-Nav:HSG", "V", "paper_hsg"),
    ("V-Nav:Flat", "V", "paper_flat"),
    ("VG-Nav", "VG", "paper_hsg"),
)
MODES = ("G", "V", "VG")


@dataclass(frozen=True)
class TrialSpec:
    """One trial to run: which row and mode, from where to where, with which seed."""

    row: str
    mode: str
    scenario: str
    index: int
    seed: int
    start: tuple[float, float, float]      # nominal (x m, y m, yaw rad), before jitter
    goal: tuple[float, float]
    settings: tuple[tuple[str, Any], ...] = ()   # the scenario's documented settings (path, value) applied


@dataclass
class TrialResult:
    """What one trial did. Distances m, times s (simulated), speeds m/s."""

    row: str
    mode: str
    scenario: str
    index: int
    seed: int
    start: tuple[float, float, float]       # the jittered start actually used
    goal: tuple[float, float]
    success: bool
    outcome: Outcome                        # "goal", "stuck" or "time limit" (core/sim/loop.py's rules)
    path_m: float
    time_s: float
    mean_speed_mps: float
    max_speed_mps: float
    mud: bool                               # entered a mud patch
    high_slope: bool                        # entered ground steeper than sim.high_slope_deg
    stuck: bool
    goal_distance_m: float                  # at the end
    plans: int                              # engine runs
    no_lnp_plans: int                       # engine runs that found no LNP (the last sub-goal was kept)
    engine_ms: float                        # median wall time of one engine run
    render_ms: float                        # median wall time of one sensor render
    trajectory: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 4)))   # (N, 4) t, x, y, yaw
    settings: dict[str, Any] = field(default_factory=dict)   # the scenario settings the trial ran with
    profile: dict[str, float] = field(default_factory=dict)  # where its wall time went, s (core/sim/profile.py)

    def to_dict(self, *, trajectory: bool = True) -> dict[str, Any]:
        """JSON-ready fields; the trajectory as [[t, x, y, yaw], ...] when asked."""
        data = asdict(self)
        data["trajectory"] = np.round(self.trajectory, 4).tolist() if trajectory else None
        if not trajectory:
            del data["trajectory"]
        return data


def mode_config(config: Config, mode: str) -> Config:
    """The config with planner.mode set (G, V or VG)."""
    if mode not in MODES:
        raise ConfigError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    return with_changes(config, {"planner.mode": mode})


def row_label(mode: str, scenario: str, custom: bool) -> str:
    """Table I's row name of a mode and scenario (e.g. 'V-Nav:Flat'), or 'MODE-Nav:scenario' beyond it."""
    if not custom:
        for label, row_mode, row_scenario in TABLE_ROWS:
            if (row_mode, row_scenario) == (mode, scenario):
                return label
    return f"{mode}-Nav:{'custom' if custom else scenario}"


def scenario_settings(world: World, scenario: str, keep: Collection[str] = ()) -> tuple[tuple[str, Any], ...]:
    """The scenario's sensor profile and, over it, its documented settings, as (path, value), without those
    whose path is in `keep`."""
    spec = world.scenario(scenario)
    pairs = {**sensor_profile(spec.sensors), **{s.path: s.value for s in spec.settings}}
    return tuple((path, value) for path, value in pairs.items() if path not in keep)


def trial_specs(world: World, *, mode: str, scenario: str, trials: int, seed: int,
                start: Sequence[float] | None = None, goal: Sequence[float] | None = None,
                settings: bool = True, keep: Collection[str] = ()) -> list[TrialSpec]:
    """The trials of a run: `mode` G, V, VG or 'all' (Table I's four rows on the paper's scenarios).

    Each trial carries its scenario's documented settings (unless `settings` is False), except for the
    parameters named in `keep` (the ones the user set, which win).
    """
    if trials <= 0:
        raise ConfigError(f"trials must be a positive count, not {trials}")
    spec = world.scenario(scenario)
    custom = start is not None or goal is not None
    s = tuple(float(v) for v in (start if start is not None else (spec.start.x_m, spec.start.y_m, spec.start.yaw_rad)))
    g = tuple(float(v) for v in (goal if goal is not None else (spec.goal.x_m, spec.goal.y_m)))
    if len(s) != 3 or len(g) != 2:
        raise ConfigError("start must be X,Y,YAW and goal X,Y")
    check_pose(world, s[0], s[1], "start")
    check_goal(world, g[0], g[1])
    if mode == "all" and scenario == "paper_hsg" and not custom:
        rows = list(TABLE_ROWS)
    elif mode == "all":
        rows = [(row_label(m, scenario, custom), m, scenario) for m in MODES]
    elif mode in MODES:
        rows = [(row_label(mode, scenario, custom), mode, scenario)]
    else:
        raise ConfigError(f"unknown mode {mode!r} (choose from {', '.join(MODES)}, all)")
    out = []
    for label, row_mode, row_scenario in rows:
        row_start, row_goal = s, g
        if row_scenario != scenario:
            other = world.scenario(row_scenario)
            row_start = (other.start.x_m, other.start.y_m, other.start.yaw_rad)
            row_goal = (other.goal.x_m, other.goal.y_m)
        row_settings = scenario_settings(world, row_scenario, keep) if settings else ()
        out += [TrialSpec(label, row_mode, row_scenario, i, seed, row_start, row_goal, row_settings)
                for i in range(trials)]
    return out


def jittered_start(world: World, spec: TrialSpec, config: Config) -> tuple[float, float, float]:
    """The trial's start: the nominal one offset by its own seed (uniform, sim.start_jitter_m / _deg)."""
    rng = np.random.default_rng([spec.seed, spec.index, 7])
    p = config.sim
    dx, dy = rng.uniform(-p.start_jitter_m, p.start_jitter_m, 2)
    dyaw = math.radians(rng.uniform(-p.start_jitter_deg, p.start_jitter_deg))
    return spec.start[0] + float(dx), spec.start[1] + float(dy), spec.start[2] + dyaw


def run_trial(spec: TrialSpec, world: World, config: Config, scene: WorldScene | None = None, *,
              on_frame: Callable[[int, Frame], None] | None = None,
              on_result: Callable[[int, FrameResult], None] | None = None,
              startup: Mapping[str, float] | None = None) -> TrialResult:
    """Run one closed-loop trial of the engine in mode spec.mode; on_frame(i, frame) sees every planning frame,
    on_result(i, result) the engine's whole result of every plan. `startup` (s by part: process_startup,
    world_scene) is what the process spent before this trial on its behalf, added to the trial's profile."""
    from ..pipeline import Pipeline

    started = time.perf_counter()
    profile = Profile(startup)
    if scene is None:
        scene = scene_for(world, config)
        profile.add("world_scene", time.perf_counter() - started)
    setup = time.perf_counter()
    cfg = mode_config(with_changes(config, dict(spec.settings)) if spec.settings else config, spec.mode)
    start = jittered_start(world, spec, cfg)
    sim = Simulator(world, cfg, scenario=spec.scenario, start=start, goal=spec.goal, scene=scene)
    # the camera's colours only where the segmenter reads them (or a caller sees the frames); sim frames carry labels
    sim.render_rgb = on_frame is not None or cfg.visual.segmenter.method in ("rgb_range", "hsv_range")
    sim.lidar_stride = 1 if on_frame is not None else cfg.geometry.azimuth_stride   # the columns S_g keeps
    sim.camera_step = 1 if on_frame is not None else cfg.visual.image_downsample     # the pixels the engine reads
    sim.reset((spec.seed, spec.index), start=start)   # its frame is not planned on, but draws the trial's noise
    pipeline = Pipeline(cfg)
    carried: list[Any] = [None]          # the planner state each run hands to the next (None: stateless)

    def plan(frame: Frame) -> Selection | None:
        result = pipeline.run(frame, state=carried[0])
        carried[0] = result.state
        profile.add_stages(result.timings)
        if on_result is not None:
            on_result(loop.plans, result)
        return result.selected

    loop = ClosedLoop(sim, plan, cfg,
                      camera=mode_named(spec.mode).needs_camera or on_frame is not None)
    profile.add("trial_setup", time.perf_counter() - setup)
    engine_ms: list[float] = []
    render_ms: list[float] = []

    def measured(step: Step) -> None:
        engine_ms.append(step.plan_ms)
        render_ms.append(step.render_ms)
        if on_frame is not None:
            on_frame(len(engine_ms) - 1, step.frame)

    outcome = loop.run(measured)
    profile.merge(loop.profile)
    steps = loop.step_lengths_m
    duration = sim.time
    return TrialResult(
        row=spec.row, mode=spec.mode, scenario=spec.scenario, index=spec.index, seed=spec.seed, start=start,
        goal=spec.goal, success=outcome == "goal", outcome=outcome, path_m=float(steps.sum()), time_s=duration,
        mean_speed_mps=float(steps.sum() / duration) if duration > 0 else 0.0,
        max_speed_mps=float(steps.max() / sim.dt) if steps.size else 0.0, mud=loop.mud, high_slope=loop.high_slope,
        stuck=outcome == "stuck", goal_distance_m=loop.goal_distance_m, plans=loop.plans,
        no_lnp_plans=loop.no_lnp_plans, engine_ms=float(np.median(engine_ms)) if engine_ms else 0.0,
        render_ms=float(np.median(render_ms)) if render_ms else 0.0, trajectory=loop.trajectory,
        settings=dict(spec.settings),
        profile=profile.close(time.perf_counter() - started + sum((startup or {}).values())).to_dict())


def recorded_trial(spec: TrialSpec, world: World, config: Config, *, every: int = 5,
                   scene: WorldScene | None = None) -> tuple[TrialResult, list[Frame]]:
    """Run one trial and keep every `every`-th planning frame (with its camera, whatever the mode)."""
    frames: list[Frame] = []

    def keep(i: int, frame: Frame) -> None:
        if i % every == 0:
            frames.append(frame)

    return run_trial(spec, world, config, scene, on_frame=keep), frames


# -- parallel runs ---------------------------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def _init_worker(world_data: dict[str, Any], world_path: str, config_data: dict[str, Any], threads: int) -> None:
    import torch

    torch.set_num_threads(threads)
    exit_with_parent()
    config = config_from_dict(config_data)
    if config.sim.raycast_threads == 0:
        config = with_changes(config, {"sim.raycast_threads": threads})
    age, started = process_age_s(), time.perf_counter()
    world = world_from_dict(world_data, source=world_path)
    _WORKER.update(world=world, config=config, scene=scene_for(world, config),
                   startup={"process_startup": age, "world_scene": time.perf_counter() - started})


def _run_in_worker(spec: TrialSpec) -> TrialResult:
    startup = _WORKER.pop("startup", None)      # the first trial of the process carries its start-up
    return run_trial(spec, _WORKER["world"], _WORKER["config"], _WORKER["scene"], startup=startup)


def run_trials(specs: Sequence[TrialSpec], world: World, config: Config, *, workers: int = 1,
               progress: Callable[[TrialResult, int, int], None] | None = None) -> list[TrialResult]:
    """Run every trial (in `workers` processes when > 1); results in the order of `specs`.

    Each process computes with engine.threads torch threads (0: the cores shared out among the workers) and
    as many ray-casting threads when sim.raycast_threads is 0: oversubscribed OpenMP threads on a busy
    machine are many times slower than one thread each.
    """
    threads = trial_thread_count(config, workers)
    results: list[TrialResult | None] = [None] * len(specs)
    if workers <= 1:
        with trial_threads(config) as cfg:
            age, started = process_age_s(), time.perf_counter()
            scene = scene_for(world, cfg)
            startup: dict[str, float] | None = {"process_startup": age,
                                                "world_scene": time.perf_counter() - started}
            for i, spec in enumerate(specs):
                results[i] = run_trial(spec, world, cfg, scene, startup=startup)
                startup = None
                if progress:
                    progress(results[i], i + 1, len(specs))
        return results  # type: ignore[return-value]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    world_data = world.spec.model_dump(mode="json")
    with worker_thread_env(threads), \
            ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                initializer=_init_worker,
                                initargs=(world_data, world.path, config.model_dump(mode="json"), threads)) as pool:
        futures = {pool.submit(_run_in_worker, spec): i for i, spec in enumerate(specs)}
        for done, future in enumerate(as_completed(futures), start=1):
            results[futures[future]] = future.result()
            if progress:
                progress(results[futures[future]], done, len(specs))
    return results  # type: ignore[return-value]


def trial_thread_count(config: Config, workers: int) -> int:
    """Torch threads of each of `workers` trial processes: engine.threads, or (0) the cores shared out."""
    return config.engine.threads or max(1, usable_cores() // workers)


@contextlib.contextmanager
def trial_threads(config: Config, workers: int = 1) -> Iterator[Config]:
    """While inside: torch computes with the threads a trial of a `workers`-process run has; yields the config
    with as many ray-casting threads when sim.raycast_threads is 0 (as run_trials runs each trial)."""
    import torch

    threads = trial_thread_count(config, workers)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield config if config.sim.raycast_threads else with_changes(config, {"sim.raycast_threads": threads})
    finally:
        torch.set_num_threads(before)


@contextlib.contextmanager
def worker_thread_env(threads: int) -> Iterator[None]:
    """While inside: the environment that worker processes started now inherit gives their numpy BLAS and OpenMP
    pools `threads` threads (read when they import numpy), sleeping rather than spinning (core/threads.py)."""
    limits = {name: str(threads) for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    limits[WAIT_POLICY_ENV] = os.environ.get(WAIT_POLICY_ENV, "PASSIVE")
    saved = {name: os.environ.get(name) for name in limits}
    os.environ.update(limits)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
