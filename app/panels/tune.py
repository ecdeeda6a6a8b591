"""The Tune tab: search config parameters against closed-loop sim trials (core/tune) from the session's config.

Pick parameters (ranges prefilled from the config model's own), a scenario, mode, budget, seeds, sampler and
workers; Start runs the study in a background thread (app/tune_jobs.py, as the REST routes do) on local processes,
Stop cancels it. Progress (configurations done / budget, best so far, trials/min), a plot of success by
configuration and against each searched parameter, and the best configurations update as each one finishes;
Load applies the picked configuration's values to the session (its diff against the current config shown first);
Replay runs one of its trials again and draws its path in the 3D scene (app/panels/tune_replay.py).
Studies live in STATE_DIR/tune/tune.db; the same definition again resumes its study. A workbench without a state
dir stores no studies (as it keeps no presets): the tab says so and offers no Start.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from core.errors import VGNavError
from core.sim.trials import MODES
from core.sim.world import STUDY_SCENARIO, STUDY_WORLD, World, load_world, world_record
from core.threads import usable_cores
from core.tune import (
    SAMPLERS,
    LocalPool,
    Progress,
    StudyDefinition,
    StudyRun,
    StudySize,
    default_storage,
    parse_space,
    size_range,
    study_report,
    trial_outcomes,
)

from ..session import Session
from ..tune_jobs import BackgroundStudy
from .tune_replay import ReplayPanel
from .tune_view import (
    best_rows,
    default_choices,
    default_range,
    diff_markdown,
    digits,
    is_range,
    objective_figure,
    param_text,
    progress_text,
    row_label,
    tunable_params,
)

DEFAULT_PARAM = "planner.k_nav"
DEFAULT_SCENARIO = STUDY_SCENARIO
NO_STORAGE = ("Studies cannot be stored: this workbench has no state directory (`vgnav serve` keeps one, "
              "`--state-dir` says where).")


def world_file(world: World) -> str:
    """The world file a study of `world` records: '' for the grass-mud world, else the file's absolute path."""
    path = Path(world.path).expanduser()
    return world_record(path) if path.is_file() else world.path


def _size_number(gui: viser.GuiApi, name: str) -> viser.GuiNumberHandle:
    """A number input for a StudySize field: its default, range and help."""
    low, high = size_range(name)
    info = StudySize.model_fields[name]
    return gui.add_number(name.capitalize(), info.default, min=low, max=high, step=1,
                          hint=f"{info.description} {low} to {high}.")


class TunePanel:
    """The controls, progress, plots and best list of one study at a time over `session`."""

    def __init__(self, gui: viser.GuiApi, session: Session, *, scene: viser.SceneApi, folder: Path | None,
                 world: World | str | Path | None = None, on_error: Callable[[str], None] | None = None) -> None:
        """Studies run on `world`: the served one (a World), a world file, or None for the shipped study world
        (samples/worlds/mud_detour.yaml, scenario mud_behind); replays are drawn in `scene`."""
        self.session, self._on_error = session, on_error
        self.world_path = ""                         # the world file the studies record ('' the shipped world)
        self.world: World | None = None              # loaded in the background (about 2 s), as plotly is
        self.plot: viser.GuiPlotlyHandle | None = None
        self._gui = gui
        self._ready = threading.Event()
        self.storage = None if folder is None else default_storage(folder)      # None: no state dir, no studies
        self.specs = tunable_params(session.config)
        self.space: list[str] = []
        self.job: BackgroundStudy | None = None
        self.report: dict[str, Any] | None = None
        self._best: dict[str, dict[str, Any]] = {}       # best-list label: report row
        self._rate = 0.0                                 # trials/min at the last configuration done
        self._lock = threading.Lock()
        with gui.add_folder("Search space", expand_by_default=True):
            self._build_space(gui)
        with gui.add_folder("Study", expand_by_default=True):
            self._build_study(gui)
        with gui.add_folder("Results", expand_by_default=True) as self._results:
            self.best = gui.add_dropdown("Best", ("(none yet)",), hint="The best configurations, best first.")
            self.diff = gui.add_markdown("")
            self.load = gui.add_button("Load into session", disabled=True,
                                       hint="Apply this configuration's values to the session's config.")
            self.replay = ReplayPanel(gui, scene)
        self.best.on_update(lambda _: self._show_diff())
        self.load.on_click(lambda _: self.load_selected())
        self.replay.button.on_click(lambda _: self.replay_selected())
        self._pick(self.param.value)
        threading.Thread(target=self._load, args=(world,), name="vgnav-tune-load", daemon=True).start()

    def _load(self, given: World | str | Path | None) -> None:
        """Load the world and plotly off the GUI's start; then offer the world's scenarios, the plot and Start."""
        try:
            world = given if isinstance(given, World) else load_world(STUDY_WORLD if given is None else given)
        except VGNavError as exc:
            self._error(f"world: {exc}")
            return
        self.world_path = world_file(world)
        scenarios = sorted(world.spec.scenarios) or [DEFAULT_SCENARIO]
        self.scenario.options = tuple(scenarios)
        self.scenario.value = DEFAULT_SCENARIO if DEFAULT_SCENARIO in scenarios else scenarios[0]
        self.scenario.hint = f"A start/goal of the world {world.spec.name}."
        figure = objective_figure({"configurations": []}, [])
        with self._results:
            # viser 1.1.1 draws the plot aspect x its width high (its doc says width/height)
            self.plot = self._gui.add_plotly(figure, aspect=0.75, order=self.best.order - 0.5)
        self.world = world
        if self.storage is None:
            self.progress.content = NO_STORAGE
        self.start.disabled = self.storage is None
        self._ready.set()

    def wait_ready(self, timeout_s: float = 60.0) -> bool:
        """Block until the world and plot are loaded and Start is offered (tests)."""
        return self._ready.wait(timeout_s)

    # ------------------------------------------------------------------ building
    def _build_space(self, gui: viser.GuiApi) -> None:
        paths = sorted(self.specs)
        self.param = gui.add_dropdown("Parameter", paths, initial_value=DEFAULT_PARAM if DEFAULT_PARAM in paths
                                      else paths[0], hint="A parameter of the config model to search.")
        self.low = gui.add_number("Low", 0.0, hint="Lower end of the range (inside the parameter's own).")
        self.high = gui.add_number("High", 1.0, hint="Upper end of the range (inside the parameter's own).")
        self.log = gui.add_checkbox("Log scale", False, hint="Sample the range on a log scale (low > 0).")
        self.choices = gui.add_text("Values", "", hint="Values to try, comma separated (a list parameter).")
        self.add = gui.add_button("Add to space")
        self.clear = gui.add_button("Clear space")
        self.space_text = gui.add_markdown("")
        self.param.on_update(lambda _: self._pick(self.param.value))
        self.add.on_click(lambda _: self._add())
        self.clear.on_click(lambda _: self._set_space([]))
        self._set_space([])

    def _build_study(self, gui: viser.GuiApi) -> None:
        mode = self.session.config.planner.mode
        self.scenario = gui.add_dropdown("Scenario", (DEFAULT_SCENARIO,), hint="A start/goal of the world.")
        self.mode = gui.add_dropdown("Mode", MODES, initial_value=mode if mode in MODES else "VG")
        self.budget, self.seeds = (_size_number(gui, name) for name in ("budget", "seeds"))
        self.sampler = gui.add_dropdown("Sampler", SAMPLERS, initial_value="tpe",
                                        hint="grid needs a list of values for every parameter.")
        self.workers = gui.add_number("Workers", max(1, min(2, usable_cores())), min=1, max=usable_cores(), step=1,
                                      hint="Local processes running configurations at once.")
        self.start = gui.add_button("Start", disabled=True, hint="Run the study from the session's current config.")
        self.stop = gui.add_button("Stop", disabled=True, hint="Cancel the study (finished configurations stay).")
        self.progress = gui.add_markdown("*No study run yet.*")
        self.start.on_click(lambda _: self.start_study())
        self.stop.on_click(lambda _: self.stop_study(wait_s=0.0))

    # ------------------------------------------------------------------ search space
    def _pick(self, path: str) -> None:
        spec = self.specs[path]
        ranged = is_range(spec)
        self.low.visible = self.high.visible = self.log.visible = ranged
        self.choices.visible = not ranged
        if ranged:
            low, high = default_range(spec)
            step = 1 if spec.annotation is int else (spec.step or (high - low) / 100)
            self.low.step = self.high.step = step
            self.low.precision = self.high.precision = digits(low, high, step)
            self.low.value, self.high.value, self.log.value = low, high, False
        else:
            self.choices.value = default_choices(spec)

    def pick_text(self) -> str:
        """The --param text of the parameter picked now."""
        spec = self.specs[self.param.value]
        if not is_range(spec):
            return f"{spec.path}={self.choices.value}"
        return param_text(spec.path, low=float(self.low.value), high=float(self.high.value), log=self.log.value,
                          integer=spec.annotation is int)

    def _add(self) -> None:
        text = self.pick_text()
        kept = [t for t in self.space if t.partition("=")[0] != self.param.value]
        try:
            parse_space([*kept, text])
        except VGNavError as exc:
            self._error(str(exc))
            return
        self._set_space([*kept, text])

    def _set_space(self, texts: list[str]) -> None:
        self.space = texts
        self.space_text.content = ("Searched: " + ", ".join(f"`{t}`" for t in texts)) if texts else \
            "*Nothing added: Start searches the parameter picked above.*"

    # ------------------------------------------------------------------ the study
    def start_study(self) -> None:
        """Start a study of the space (or the picked parameter) from the session's config, in the background."""
        with self._lock:
            if self.job is not None and self.job.alive():
                self._error("a study is running: stop it first")
                return
            if self.storage is None:
                self._error(NO_STORAGE)
                return
            if self.world is None:
                self._error("the world is still loading")
                return
            try:
                definition = StudyDefinition(
                    scenarios=(self.scenario.value,), mode=self.mode.value,
                    space=parse_space(self.space or [self.pick_text()]), seeds=int(self.seeds.value),
                    config=self.session.config, sampler=self.sampler.value, world=self.world_path)
                run = StudyRun(definition, self.world, storage=self.storage, budget=int(self.budget.value))
                executor = LocalPool(int(self.workers.value))
            except VGNavError as exc:
                self._error(str(exc))
                return
            report = study_report(run.study, run.storage_url)
            self.progress.content = progress_text("running", run.name, run.finished(), run.budget,
                                                  report["best"], 0.0)
            self.replay.offer(run.definition, self.world)
            self.job = BackgroundStudy(run, executor, progress=self._progressed, on_end=self._ended)
            self._show_report(report)                # this study's configurations only (a resumed one's so far)
            self.job.start()
            self.start.disabled, self.stop.disabled = True, False

    def stop_study(self, wait_s: float = 60.0) -> None:
        """Cancel the running study; wait up to `wait_s` s for it to end (0: return at once)."""
        if self.job is not None:
            self.job.stop(wait_s)

    def running(self) -> bool:
        """Whether a study is running."""
        return self.job is not None and self.job.alive()

    def _progressed(self, progress: Progress) -> None:
        run = self.job.run if self.job is not None else None
        if run is None:
            return
        self._show_report(study_report(run.study, run.storage_url))
        self.progress.content = progress_text("running", run.name, progress.done, progress.budget, progress.best,
                                              progress.trials_per_min)
        self._rate = progress.trials_per_min

    def _ended(self, job: BackgroundStudy) -> None:
        run = job.run
        report = study_report(run.study, run.storage_url)
        self._show_report(report)
        state = "failed" if job.error else "stopped" if job.cancel.is_set() else "finished"
        text = progress_text(state, run.name, run.finished(), run.budget, report["best"], self._rate)
        notes = [*run.notes, *([job.error] if job.error else [])]
        self.progress.content = text + "".join(f"\n\n{note}" for note in notes)
        self.start.disabled, self.stop.disabled = False, True

    # ------------------------------------------------------------------ results
    def _show_report(self, report: dict[str, Any]) -> None:
        self.report = report
        paths = [d.path for d in self.job.run.definition.space] if self.job is not None else []
        if self.plot is not None:
            self.plot.figure = objective_figure(report, paths)
        rows = best_rows(report)
        self._best = {row_label(row): row for row in rows}
        self.best.options = tuple(self._best) or ("(none yet)",)
        self.best.value = self.best.options[0]
        self.load.disabled = not rows
        self.replay.enable(bool(rows))
        self._show_diff()

    def selected(self) -> dict[str, Any] | None:
        """The configuration picked in the best list (a report row), if any."""
        return self._best.get(self.best.value)

    def _show_diff(self) -> None:
        row = self.selected()
        self.diff.content = "" if row is None else diff_markdown(self.session.config, row["params"])

    def load_selected(self) -> None:
        """Apply the picked configuration's values to the session."""
        row = self.selected()
        if row is None:
            return
        try:
            self.session.update(dict(row["params"]))
        except VGNavError as exc:
            self._error(str(exc))
            return
        self.diff.content = f"Loaded #{row['number']} into the session."

    def replay_selected(self) -> threading.Thread | None:
        """Replay the picked trial of the picked configuration (ReplayPanel.replay); its thread, or None."""
        row = self.selected()
        if row is None or self.job is None:
            return None
        return self.replay.replay(row["number"], dict(row["params"]), trial_outcomes(self.job.run.study, row["number"]))

    def _error(self, message: str) -> None:
        self.progress.content = f"**Refused:** {message}"
        if self._on_error is not None:
            self._on_error(message)

    def close(self) -> None:
        """Cancel a running study and wait for it."""
        self.stop_study()
