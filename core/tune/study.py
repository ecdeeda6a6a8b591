"""A tuning study in Optuna's RDB storage: define it, run it on an executor (resuming a killed run), read it back.

    definition = StudyDefinition(scenarios=("paper_hsg",), mode="VG", space=parse_space(["planner.k_nav=0.5:0.9"]),
                                 seeds=3, config=Config())
    run = StudyRun(definition, world, storage=default_storage(state_dir), budget=100)
    run.run(LocalPool(2), progress=print)      # closes the executor when done or cancelled
    study_report(run.study, run.storage_url)   # {"study", "storage", "configurations": [...], "best": {...}}

Each Optuna trial of the study is one configuration: its searched values, evaluated over every scenario x seed
(core/tune/evaluate.py), told as core/tune/objectives.py's values, with its metrics and trial outcomes kept as
the trial's user attributes. The budget counts configurations that finished, completed or failed.

Resuming: the study keeps its definition (scenarios, mode, space, seeds, sampler, objectives, world, base
config) in its user attributes and a run of another definition under the same name is refused. Each running
trial names its runner (host:pid:run); a running trial whose runner is gone (killed, or a cancelled run of this
process) was not completed: the next run marks it failed and enqueues its values again with
user_attrs["resumes"] = its number, so no completed configuration is lost and none runs twice. Such a trial is
shown as "interrupted" and does not count towards the budget.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import Config, config_from_dict, diff_from_defaults, with_changes
from ..errors import VGNavError
from ..sim.profile import total
from ..sim.trials import MODES, TrialSpec, mode_config, trial_specs
from ..sim.world import World
from .evaluate import ConfigJob
from .executors import Executor
from .objectives import OBJECTIVES, Metrics, directions, metrics, values
from .report import interrupted_numbers, study_report
from .runners import end_runner, runner_alive, start_runner
from .size import check_size
from .space import Dimension, check_space, grid_of, parse_space
from .storage import StudyError, open_storage, shown_url

SAMPLERS = ("grid", "random", "tpe")


@dataclass(frozen=True)
class StudyDefinition:
    """What a study searches: scenarios of one world, a mode, a space, seeds per configuration, sampler, objectives."""

    scenarios: tuple[str, ...]
    mode: str
    space: tuple[Dimension, ...]
    seeds: int
    config: Config = field(default_factory=Config)   # the base config the searched values are set in
    sampler: str = "tpe"
    objectives: str = "success"
    seed: int = 0                  # base seed: trial i of every configuration uses the seeds (seed, i)
    world: str = ""                # the world file ('' the shipped grass-mud world)

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise StudyError("give at least one --scenario")
        if self.mode not in MODES:
            raise StudyError(f"unknown mode {self.mode!r} (choose from {', '.join(MODES)})")
        check_size("seeds", self.seeds)
        if self.sampler not in SAMPLERS:
            raise StudyError(f"unknown sampler {self.sampler!r} (choose from {', '.join(SAMPLERS)})")
        if self.objectives not in OBJECTIVES:
            raise StudyError(f"unknown objectives {self.objectives!r} (choose from {', '.join(OBJECTIVES)})")
        check_space(self.space)
        if self.sampler == "grid":
            grid_of(self.space)

    def to_attr(self) -> dict[str, Any]:
        """The definition as JSON data (kept in the study's user attributes)."""
        return {"scenarios": list(self.scenarios), "mode": self.mode, "space": [d.text() for d in self.space],
                "seeds": self.seeds, "sampler": self.sampler, "objectives": self.objectives, "seed": self.seed,
                "world": self.world, "config": self.config.model_dump(mode="json")}

    @classmethod
    def from_attr(cls, data: dict[str, Any]) -> StudyDefinition:
        """The definition a study keeps."""
        return cls(scenarios=tuple(data["scenarios"]), mode=data["mode"], space=parse_space(data["space"]),
                   seeds=int(data["seeds"]), config=config_from_dict(data["config"], source="the study's config"),
                   sampler=data["sampler"], objectives=data["objectives"], seed=int(data["seed"]),
                   world=data["world"])

    def default_name(self) -> str:
        """A name that the same definition always gets: mode, scenarios and a hash of the rest."""
        blob = json.dumps(self.to_attr(), sort_keys=True).encode()
        return f"{self.mode}-{'+'.join(self.scenarios)}-{hashlib.blake2b(blob, digest_size=4).hexdigest()}"

    def trials(self, world: World) -> tuple[TrialSpec, ...]:
        """The trials every configuration runs on `world`, in order: each scenario x seed index, seeds (seed, i)."""
        keep = {dim.path for dim in self.space} | set(diff_from_defaults(self.config))
        specs: list[TrialSpec] = []
        for scenario in self.scenarios:
            specs += trial_specs(world, mode=self.mode, scenario=scenario, trials=self.seeds, seed=self.seed,
                                 keep=keep)
        return tuple(specs)

    def config_of(self, params: dict[str, Any]) -> Config:
        """The config a configuration's trials run with: the searched `params` over the base config, the mode set."""
        return mode_config(with_changes(self.config, params), self.mode)

    def grid_size(self) -> int | None:
        """The number of grid points (None for a sampler other than grid)."""
        if self.sampler != "grid":
            return None
        size = 1
        for choices in grid_of(self.space).values():
            size *= len(choices)
        return size


@dataclass(frozen=True)
class Progress:
    """One configuration done: counts, its metrics (None when it failed) or error, the best so far, the rate."""

    done: int
    budget: int
    number: int
    metrics: Metrics | None
    error: str | None
    best: dict[str, Any] | None          # the best configuration so far, as in the report
    trials_per_min: float                # sim trials of this run per minute of wall time


def error_text(exc: BaseException) -> str:
    """An exception as one line 'Type: message', at most 500 characters (its start and its end kept)."""
    text = f"{type(exc).__name__}: {exc}".strip().replace("\n", " ")
    return text if len(text) <= 500 else f"{text[:200]} ... {text[-295:]}"     # the reason is often at the end


class StudyRun:
    """A study opened in its storage (created, or loaded and checked against `definition`), ready to run."""

    def __init__(self, definition: StudyDefinition, world: World, *, storage: str, budget: int,
                 name: str | None = None) -> None:
        import optuna

        check_size("budget", budget)
        self.definition, self.world = definition, world
        self.name = name or definition.default_name()
        self.storage_url = storage
        self.notes: list[str] = []
        self._specs = definition.trials(world)
        grid = definition.grid_size()
        if grid is not None and budget > grid:
            self.notes.append(f"the grid has {grid} configurations: the budget is {grid}, not {budget}")
            budget = grid
        self.budget = budget
        self._storage = open_storage(storage)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.study = optuna.create_study(storage=self._storage, study_name=self.name, load_if_exists=True,
                                         directions=directions(definition.objectives))
        kept = self.study.user_attrs.get("definition")
        if kept is None:
            self.study.set_user_attr("definition", definition.to_attr())
        elif kept != definition.to_attr():
            differ = sorted(k for k, v in definition.to_attr().items() if kept.get(k) != v)
            raise StudyError(f"study {self.name!r} in {shown_url(storage)} was made with another {', '.join(differ)}: "
                             "run its own definition again to resume it, or give another --study name")
        self.study = optuna.load_study(study_name=self.name, storage=self._storage,
                                       sampler=self._sampler(len(self.study.get_trials(deepcopy=False))))
        if definition.sampler == "grid" and not self.study.user_attrs.get("grid_enqueued"):
            self._enqueue_grid()

    def _sampler(self, offset: int) -> Any:
        """The sampler, its seed moved on by the trials the study holds (a resumed run does not redraw them).

        The grid is enqueued instead (every trial's values fixed), so the random sampler under it never draws."""
        import optuna

        seed = self.definition.seed + offset
        if self.definition.sampler == "tpe":
            return optuna.samplers.TPESampler(seed=seed)
        return optuna.samplers.RandomSampler(seed=seed)

    def _enqueue_grid(self) -> None:
        """Enqueue every grid point once, in order: the grid is run exactly, whatever runs in parallel or resumes.

        (Optuna's GridSampler picks unvisited points at random and calls study.stop() from tell, which only an
        optimize loop may do.) skip_if_exists makes a second pass after a run killed mid-way add only the rest."""
        grid = grid_of(self.definition.space)
        for point in itertools.product(*grid.values()):
            self.study.enqueue_trial(dict(zip(grid, point, strict=True)), skip_if_exists=True)
        self.study.set_user_attr("grid_enqueued", True)

    # -- counts ----------------------------------------------------------------------------------------------------
    def finished(self) -> int:
        """Configurations finished (completed or failed), interrupted ones not counted."""
        from optuna.trial import TrialState

        trials = self.study.get_trials(deepcopy=False)
        skip = interrupted_numbers(trials)
        return sum(t.state in (TrialState.COMPLETE, TrialState.FAIL) and t.number not in skip for t in trials)

    def _requeue_interrupted(self) -> int:
        from optuna.trial import TrialState

        count = 0
        for trial in self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            if runner_alive(trial.user_attrs.get("runner")):
                continue
            self.study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=True)
            self.study.enqueue_trial(trial.params, user_attrs={"resumes": trial.number})
            count += 1
        if count:
            self.notes.append(f"resumed: {count} interrupted configuration(s) run again")
        return count

    # -- running ---------------------------------------------------------------------------------------------------
    def job(self, number: int, params: dict[str, Any], threads: int) -> ConfigJob:
        """The ConfigJob of trial `number` with the searched `params` (ConfigError when they do not fit together);
        it computes with engine.threads threads, or `threads` (the executor's) when that is 0."""
        config = self.definition.config_of(params)
        return ConfigJob(number=number, config=config.model_dump(mode="json"),
                         world=self.world.spec.model_dump(mode="json"), world_path=self.world.path,
                         specs=self._specs, threads=config.engine.threads or threads)

    def run(self, executor: Executor, *, progress: Callable[[Progress], None] | None = None,
            cancel: threading.Event | None = None) -> dict[str, Any]:
        """Run configurations until the budget is spent (or `cancel` is set); close the executor; the report."""
        runner = start_runner()
        in_flight: dict[Future[Any], Any] = {}
        started, trials_done = time.perf_counter(), 0
        try:
            self._requeue_interrupted()
            done = self.finished()
            while True:
                while len(in_flight) < executor.slots and done + len(in_flight) < self.budget and \
                        not (cancel is not None and cancel.is_set()):
                    trial = self.study.ask()
                    trial.set_user_attr("runner", runner)
                    params = {d.path: d.suggest(trial) for d in self.definition.space}
                    try:
                        job = self.job(trial.number, params, executor.threads)
                    except VGNavError as exc:
                        failed: Future[Any] = Future()
                        failed.set_exception(exc)
                        in_flight[failed] = trial
                        continue
                    in_flight[executor.submit(job)] = trial
                if not in_flight or (cancel is not None and cancel.is_set()):
                    break
                finished, _ = wait(list(in_flight), timeout=0.5, return_when=FIRST_COMPLETED)
                for future in finished:
                    trial = in_flight.pop(future)
                    m, error = self._tell(trial, future)
                    done += 1
                    trials_done += len(self._specs) if m is not None else 0
                    if progress is not None:
                        minutes = (time.perf_counter() - started) / 60.0
                        progress(Progress(done=done, budget=self.budget, number=trial.number, metrics=m, error=error,
                                          best=study_report(self.study, self.storage_url)["best"],
                                          trials_per_min=trials_done / minutes if minutes > 0 else 0.0))
        finally:
            end_runner(runner)                  # trials still in flight now count as interrupted
            # Cancelled: kill the workers even with nothing in flight (one still starting would be waited for).
            executor.close(cancel=bool(in_flight) or (cancel is not None and cancel.is_set()))
        return study_report(self.study, self.storage_url)

    def _tell(self, trial: Any, future: Future[Any]) -> tuple[Metrics | None, str | None]:
        from optuna.trial import TrialState

        try:
            outcomes = future.result()
            m = metrics(outcomes)
        except Exception as exc:                # a crashed configuration is recorded as failed; the study goes on
            error = error_text(exc)
            trial.set_user_attr("error", error)
            self.study.tell(trial, state=TrialState.FAIL)
            return None, error
        trial.set_user_attr("metrics", m.to_dict())
        trial.set_user_attr("outcomes", [o.to_dict() for o in outcomes])
        profiles = [o.profile for o in outcomes if o.profile]
        if profiles:
            trial.set_user_attr("profile", total(profiles).to_dict())
        self.study.tell(trial, values(m, self.definition.objectives))
        return m, None


def load_study(storage: str, name: str) -> tuple[Any, StudyDefinition]:
    """An existing study and its definition (StudyError naming the studies the storage holds)."""
    import optuna

    rdb = open_storage(storage)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.load_study(study_name=name, storage=rdb)
    except KeyError:
        names = optuna.get_all_study_names(rdb)
        raise StudyError(f"no study {name!r} in {shown_url(storage)} (it holds: {', '.join(names) or 'none'})"
                         ) from None
    data = study.user_attrs.get("definition")
    if not isinstance(data, dict):
        raise StudyError(f"study {name!r} in {shown_url(storage)} was not made by vgnav tune")
    return study, StudyDefinition.from_attr(data)


def list_studies(storage: str) -> dict[str, Any]:
    """{"storage", "studies": [{"study", "mode", "scenarios", "configurations", "complete", "best"}...]}: every
    study `vgnav tune` made in the storage, by name (the report's counts and best configuration)."""
    import optuna

    rdb = open_storage(storage)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    rows = []
    for name in sorted(optuna.get_all_study_names(rdb)):
        study = optuna.load_study(study_name=name, storage=rdb)
        data = study.user_attrs.get("definition")
        if not isinstance(data, dict):
            continue                                # not one of ours
        report = study_report(study, storage)
        rows.append({"study": name, "mode": data.get("mode"), "scenarios": data.get("scenarios"),
                     "configurations": len(report["configurations"]),
                     "complete": sum(c["state"] == "complete" for c in report["configurations"]),
                     "best": report["best"]})
    return {"storage": shown_url(storage), "studies": rows}


def best_config(study: Any, definition: StudyDefinition, storage: str) -> Config:
    """The base config with the best configuration's values and the study's mode (StudyError when none completed)."""
    best = study_report(study, storage)["best"]
    if best is None:
        raise StudyError(f"study {study.study_name!r} has no completed configuration yet")
    return definition.config_of(best["params"])


def default_storage(state_dir: str | os.PathLike[str]) -> str:
    """The default storage: the SQLite file tune.db in the state dir (made when missing)."""
    folder = Path(state_dir).expanduser().absolute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"state dir {folder}: cannot use it ({exc.strerror or exc})") from None
    return f"sqlite:///{folder / 'tune.db'}"

