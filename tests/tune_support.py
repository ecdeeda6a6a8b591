"""Shared pieces of the tuning tests: a tiny flat world on disk, quick trial settings, a fake evaluation function,
an in-process executor, and a fake `ray` module."""

from __future__ import annotations

import types
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import yaml
from sim_worlds import flat_world

from core.tune import ConfigJob, TrialOutcome

# A flat world, the goal 2.5 m straight ahead, a coarse mesh, one engine thread, no jitter, 6 s of simulated time:
# a G-mode trial takes about a second.
QUICK_SETS = {"sim.terrain_min_cell_m": 0.5, "sim.terrain_max_cell_m": 1.0, "sim.terrain_slope_tol_deg": 5.0,
              "sim.start_jitter_m": 0.0, "sim.start_jitter_deg": 0.0, "engine.threads": 1, "sim.time_limit_s": 6.0}


def tiny_world_file(folder: Path) -> Path:
    """A world file in `folder`: flat ground, scenario 'ahead' from (-1, 0) facing east to (1.5, 0)."""
    world = flat_world(start=(-1.0, 0.0, 0.0), goal=(1.5, 0.0))
    path = folder / "tiny.yaml"
    path.write_text(yaml.safe_dump(world.spec.model_dump(mode="json"), sort_keys=False))
    return path


def served_files(folder: Path) -> tuple[Path, Path]:
    """(world, config) files in `folder` for `vgnav serve --sim ahead --world WORLD --config CONFIG`: the tiny world
    and the defaults with QUICK_SETS."""
    from core.config import Config, save_config, with_changes

    config = folder / "quick.yaml"
    save_config(with_changes(Config(), QUICK_SETS), config)
    return tiny_world_file(folder), config


def quick_set_args() -> list[str]:
    """QUICK_SETS as `--set PATH=VALUE` arguments."""
    return [arg for path, value in QUICK_SETS.items() for arg in ("--set", f"{path}={value}")]


def fake_trials(job: ConfigJob) -> list[TrialOutcome]:
    """Outcomes without a simulation: k_nav >= 0.7 reaches the goal on a path 10 + k_nav m; below, mud."""
    k_nav = job.config["planner"]["k_nav"]
    return [TrialOutcome(scenario=s.scenario, index=s.index, seed=s.seed, outcome="goal" if k_nav >= 0.7 else "stuck",
                         mud=k_nav < 0.7, high_slope=False, path_m=10.0 + k_nav, time_s=5.0) for s in job.specs]


def crashing_trials(job: ConfigJob) -> list[TrialOutcome]:
    """fake_trials, but k_nav = 0.6 raises (a configuration whose evaluation crashes)."""
    if abs(job.config["planner"]["k_nav"] - 0.6) < 1e-9:
        raise ValueError("engine blew up at k_nav 0.6")
    return fake_trials(job)


class InlineExecutor:
    """Runs jobs on threads of this process (the study's loop under test, not the processes)."""

    def __init__(self, fn: Any = fake_trials, slots: int = 2) -> None:
        self.slots, self.threads, self.fn = slots, 1, fn
        self.jobs: list[ConfigJob] = []
        self.closed_with: bool | None = None
        self._pool = ThreadPoolExecutor(slots)

    def submit(self, job: ConfigJob):
        self.jobs.append(job)
        return self._pool.submit(self.fn, job)

    def close(self, *, cancel: bool = False) -> None:
        self.closed_with = cancel
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


def fake_ray(*, cpus: int = 2, refuse: str | None = None) -> types.ModuleType:
    """A stand-in `ray` module recording its calls: init(address=...), remote(num_cpus=...)(fn).remote(job), get,
    cancel, cluster_resources; `refuse` makes init raise ConnectionError with that text."""
    module = types.ModuleType("ray")
    module.calls = []

    class Ref:
        def __init__(self, fn, job) -> None:
            self.fn, self.job = fn, job

    class Remote:
        def __init__(self, fn, options) -> None:
            self.fn, self.options = fn, options

        def remote(self, job):
            module.calls.append(("remote", job.number))
            return Ref(self.fn, job)

    def init(address=None, **kwargs):
        module.calls.append(("init", address))
        if refuse:
            raise ConnectionError(refuse)

    def remote(**options):
        module.calls.append(("decorate", options))
        return lambda fn: Remote(fn, options)

    def get(ref):
        module.calls.append(("get", ref.job.number))
        return ref.fn(ref.job)

    module.init, module.remote, module.get = init, remote, get
    module.cancel = lambda ref, force=False: module.calls.append(("cancel", ref.job.number))
    module.cluster_resources = lambda: {"CPU": float(cpus)}
    return module


def pid_then_sleep(path: str) -> None:
    """A pool job that writes its process id to `path`, then sleeps two minutes (a long configuration)."""
    import os
    import time
    from pathlib import Path

    Path(path).write_text(str(os.getpid()))
    time.sleep(120)


def payload_size(payload: Any) -> int:
    """A pool job that returns the length of what it was sent (a job far larger than a pipe's buffer)."""
    return len(payload)


def die_or_size(payload: Any) -> int:
    """A pool job that kills its own process when sent "die" (a segfault in a configuration), else payload_size."""
    import os
    import signal

    if payload == "die":
        os.kill(os.getpid(), signal.SIGKILL)
    return len(payload)


class SlowToSend:
    """A job payload whose pickling takes `seconds` of Python time (as a study's ConfigJob of thousands of trial
    specs does) and then `size` bytes: a cancel lands while the pool is still sending it. It arrives as the bytes."""

    def __init__(self, seconds: float = 0.5, size: int = 8_000_000) -> None:
        self.seconds, self.size = seconds, size

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        import time

        time.sleep(self.seconds)
        return bytes, (self.size,)
