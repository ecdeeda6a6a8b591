"""One configuration's sim trials, run in one process: the function every executor runs (local pool and Ray alike).

A `ConfigJob` carries everything the trials need as plain data (the full config, the world's spec, the trial
specs with their seeds, the thread count), so it pickles to a pool worker or a Ray task unchanged and gives the
same outcomes wherever it runs. Each process keeps the last world and its ray-casting scene: consecutive
configurations on the same world and mesh settings reuse them.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from typing import Any

from ..config import Config, config_from_dict, with_changes
from ..sim.mesh import WorldScene
from ..sim.profile import process_age_s
from ..sim.simulator import scene_for
from ..sim.trials import TrialSpec, run_trial
from ..sim.world import World, world_from_dict
from .objectives import TrialOutcome

_LAST: dict[str, Any] = {}     # this process's last world and scene: {"key": ..., "world": ..., "scene": ...}


@dataclass(frozen=True)
class ConfigJob:
    """One configuration to evaluate: the study's trial number, the full config, the world, its trials, threads."""

    number: int
    config: dict[str, Any]          # Config.model_dump(mode="json") with the searched values and the mode set
    world: dict[str, Any]           # the world's spec, model_dump(mode="json")
    world_path: str
    specs: tuple[TrialSpec, ...]    # every scenario x seed of the configuration
    threads: int                    # torch and ray-casting threads of the process that runs it


def _world_and_scene(job: ConfigJob, config: Config) -> tuple[World, WorldScene, dict[str, float]]:
    """The job's world and scene (this process's last ones when the same) and the start-up (s) they cost now."""
    startup = {} if _LAST else {"process_startup": process_age_s()}    # the process's first job carries it
    started = time.perf_counter()
    sim = config.sim
    blob = json.dumps([job.world, job.world_path, sim.terrain_max_cell_m, sim.terrain_min_cell_m,
                       sim.terrain_slope_tol_deg, sim.raycast_threads], sort_keys=True)
    key = hashlib.blake2b(blob.encode(), digest_size=16).hexdigest()
    if _LAST.get("key") != key:
        world = world_from_dict(job.world, source=job.world_path)
        _LAST.update(key=key, world=world, scene=scene_for(world, config))
        startup["world_scene"] = time.perf_counter() - started
    return _LAST["world"], _LAST["scene"], startup


def evaluate_configuration(job: ConfigJob) -> list[TrialOutcome]:
    """Run the configuration's trials one after another here; their outcomes in the order of job.specs."""
    import torch

    torch.set_num_threads(job.threads)
    config = config_from_dict(job.config, source=f"configuration {job.number}")
    if config.sim.raycast_threads == 0:
        config = with_changes(config, {"sim.raycast_threads": job.threads})
    world, scene, startup = _world_and_scene(job, config)
    out = []
    for spec in job.specs:
        r = run_trial(spec, world, config, scene, startup=startup)
        startup = {}
        out.append(TrialOutcome(scenario=r.scenario, index=r.index, seed=r.seed, outcome=r.outcome, mud=r.mud,
                                high_slope=r.high_slope, path_m=r.path_m, time_s=r.time_s, profile=r.profile))
    return out
