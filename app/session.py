"""The one session the 3D scene, the GUI panels and the REST API share.

It owns the loaded source and frame index, the current Config with undo/redo, the staged pipeline with its
cache, the last good result and the last error, and an autosave of config and state (atomic writes, so a
kill -9 never loses a tuned parameter; a write that fails rolls the change back, so memory and disk agree; a
lock gives a state dir one session). Changes are cheap calls from any thread (viser runs callbacks in a
thread pool); the heavy work runs on one newest-request-wins worker (app/latest.py), coalescing queued changes
and dropping results that a newer change has made stale (a generation counter).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

from core.config import (
    Config,
    atomic_write_text,
    config_from_dict,
    config_to_yaml,
    get_path,
    with_changes,
)
from core.errors import ConfigError
from core.frame import Frame
from core.pipeline import Pipeline
from core.result import FrameResult

from .carried import CarriedStates
from .fitting import FitReport, fit_g_sgp
from .latest import LatestWorker, failure_text
from .state_dir import CONFIG_FILE, STATE_FILE, StateDirLock

log = logging.getLogger(__name__)

MAX_UNDO = 200
SAVE_YIELD_S = 0.1   # an autosave waits at most this long for the run of the change it saves
COMPUTE_NICE = 5     # the engine thread runs this much nicer than the event loops and the browser (core/threads)


class Source(Protocol):
    """What the session needs of a frame source (core.io sources, the live simulator)."""

    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> Frame: ...
    def describe(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Update:
    """What listeners receive: a new result (or an error) for a generation, and what changed."""

    generation: int
    result: FrameResult | None      # the last good result (unchanged when `error` is set)
    error: str | None               # why this generation failed, or None
    config_changed: bool            # the config differs from the previous update's
    frame_changed: bool


Listener = Callable[[Update], None]


class AutosaveError(ConfigError):
    """The state dir cannot take the autosave; the change that needed it was rolled back (names the folder)."""


@dataclass(frozen=True)
class _Saved:
    """What the autosave holds on disk, with the in-memory state that goes with it (what a rollback restores)."""

    config: Config
    undo: tuple[Config, ...]
    redo: tuple[Config, ...]
    state: dict[str, Any]
    source: Source


class Session:
    """Loaded frames, the current config, the pipeline cache, undo/redo and autosave; thread-safe."""

    def __init__(self, source: Source, *, source_name: str = "", config: Config | None = None,
                 state_dir: str | Path | None = None, frame_index: int = 0, frame_cache: int = 4) -> None:
        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self.state_dir = Path(state_dir) if state_dir is not None else None
        self.source, self.source_name = source, source_name
        self._config = config if config is not None else Config()
        self._frame_index = 0
        self._frames: OrderedDict[int, Frame] = OrderedDict()
        self._frame_cache = frame_cache
        self._undo: list[Config] = []
        self._redo: list[Config] = []
        self._pipeline = Pipeline(self._config)
        self._carried = CarriedStates()
        self._listeners: list[Listener] = []
        self._change_listeners: list[Callable[[int], None]] = []
        self._save_lock = threading.Lock()
        self._generation = 0            # bumped by every change
        self._done_generation = 0       # the newest generation whose run finished (ok or error)
        self._published: tuple[Config, int] | None = None
        self._saved: _Saved | None = None
        self._rolled_back = 0           # changes up to this generation were undone by a failed autosave
        self._save_failure = ""
        self.result: FrameResult | None = None
        self.error: str | None = None
        self.busy = False
        self._stop = False
        self.state_lock = StateDirLock(self.state_dir) if self.state_dir is not None else None
        self._worker = LatestWorker("vgnav-session", nice=COMPUTE_NICE)
        try:
            self.select_frame(frame_index)       # the first autosave: an unusable state dir fails here
        except BaseException:
            self._worker.close()
            self._release_state_dir()
            raise

    # ------------------------------------------------------------------ state
    @property
    def config(self) -> Config:
        """The current config (immutable use: change it through set_config / update)."""
        return self._config

    @property
    def frame_index(self) -> int:
        """Index of the current frame in the source."""
        return self._frame_index

    @property
    def generation(self) -> int:
        """Counter of changes; results carry the generation they were computed for."""
        return self._generation

    @property
    def num_frames(self) -> int:
        """Number of frames in the source."""
        return len(self.source)

    def frame(self, index: int | None = None) -> Frame:
        """The frame at `index` (default: the current one), from a small LRU cache."""
        index = self._frame_index if index is None else index
        with self._lock:
            if index in self._frames:
                self._frames.move_to_end(index)
                return self._frames[index]
        frame = self.source[index]
        with self._lock:
            self._frames[index] = frame
            while len(self._frames) > self._frame_cache:
                self._frames.popitem(last=False)
        return frame

    def subscribe_changes(self, listener: Callable[[int], None]) -> Callable[[], None]:
        """Call `listener(generation)` right after every change is scheduled (config, frame or source), from
        the changing thread, before its result exists (for 'computing' badges and GUI sync); returns an
        unsubscribe."""
        with self._lock:
            self._change_listeners.append(listener)
        return lambda: self._change_listeners.remove(listener) if listener in self._change_listeners else None

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call `listener(update)` after every finished run (from the worker thread); returns an unsubscribe."""
        with self._lock:
            self._listeners.append(listener)
        return lambda: self._listeners.remove(listener) if listener in self._listeners else None

    # ---------------------------------------------------------------- changes
    def set_config(self, config: Config, *, record: bool = True) -> int:
        """Make `config` current (undoable), save it, and schedule a recompute; returns the generation."""
        if not isinstance(config, Config):
            raise ConfigError(f"expected a Config, got {type(config).__name__}")
        with self._lock:
            generation = self._set_config_locked(config, record)
        self._save(generation)
        return generation

    def update(self, changes: dict[str, Any]) -> int:
        """Apply dotted-path changes, e.g. {"planner.k_nav": 0.7}; all or nothing (ConfigError names the field)."""
        with self._lock:
            generation = self._set_config_locked(with_changes(self._config, changes), True)
        self._save(generation)
        return generation

    def _set_config_locked(self, config: Config, record: bool) -> int:
        if config == self._config:
            return self._generation
        if record:
            self._undo.append(self._config)
            del self._undo[:-MAX_UNDO]
            self._redo.clear()
        self._config = config
        return self._bump()

    def replace_config(self, data: dict[str, Any]) -> int:
        """Make a whole config dict current (validated; missing sections take defaults)."""
        return self.set_config(config_from_dict(data, source="config"))

    def reset(self, path: str | None = None) -> int:
        """Reset one parameter (dotted path) or, with None, every parameter to the reference default."""
        if path is None:
            return self.set_config(Config())
        return self.update({path: get_path(Config(), path)})

    def undo(self) -> bool:
        """Go back one config change; False when there is nothing to undo."""
        return self._step_history(self._undo, self._redo)

    def redo(self) -> bool:
        """Re-apply an undone change; False when there is nothing to redo."""
        return self._step_history(self._redo, self._undo)

    def _step_history(self, source: list[Config], other: list[Config]) -> bool:
        """Take the config from the top of `source`, keeping the current one on `other`; False when empty."""
        with self._lock:
            if not source:
                return False
            other.append(self._config)
            self._config = source.pop()
            generation = self._bump()
        self._save(generation)
        return True

    @property
    def can_undo(self) -> bool:
        """True when undo() would change something."""
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        """True when redo() would change something."""
        return bool(self._redo)

    def select_frame(self, index: int) -> int:
        """Make frame `index` current and schedule a recompute; IndexError names the valid range."""
        with self._lock:
            generation = self._select_frame_locked(index)
        self._save(generation)
        return generation

    def _select_frame_locked(self, index: int) -> int:
        count = len(self.source)
        if not 0 <= index < count:
            raise ConfigError(f"frame {index} is out of range: the source has frames 0 .. {count - 1}")
        self._frame_index = int(index)
        return self._bump()

    def set_source(self, source: Source, *, name: str = "", frame_index: int = 0) -> int:
        """Replace the loaded source (a bag, a folder, the simulator) and select one of its frames."""
        with self._lock:
            if len(source) == 0:
                raise ConfigError(f"{name or 'source'} has no frames")
            self.source, self.source_name = source, name
            self._frames.clear()
            self._pipeline.clear()
            self._carried.clear()
            generation = self._select_frame_locked(frame_index)
        self._save(generation)
        return generation

    # ------------------------------------------------------------------ runs
    def wait(self, generation: int | None = None, timeout: float = 30.0) -> Update:
        """Block until the run for `generation` (default: the newest) or a newer one has finished."""
        deadline = time.monotonic() + timeout
        with self._lock:
            target = self._generation if generation is None else generation
            while self._done_generation < target:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no result for generation {target} within {timeout} s")
                self._wake.wait(left)
            return Update(self._done_generation, self.result, self.error, False, False)

    def run_now(self, *, frame_index: int | None = None, config: Config | None = None) -> FrameResult:
        """Compute synchronously on the caller's thread with a private pipeline (compare views, batch runs)."""
        frame = self.frame(self._frame_index if frame_index is None else frame_index)
        return Pipeline(config or self._config).run(frame)

    def fit_g_hyperparameters(self, *, callback: Callable[[int, float], bool | None] | None = None) -> FitReport:
        """Maximise the G-SGP's ELBO on the current frame with the `geometry.fit` settings, on the caller's thread.

        `callback(iteration, elbo)` sees every iterate; returning False cancels. Unless cancelled, the fitted
        kernel (clipped to the config's ranges) is applied as one undoable change. ELBO values in nats.
        """
        with self._lock:
            config, index = self._config, self._frame_index
        report = fit_g_sgp(self.frame(index), config, callback=callback)
        if not report.cancelled:
            self.update(report.changes)
        return report

    def close(self) -> None:
        """Stop the worker thread and let another session use the state dir."""
        with self._lock:
            self._stop = True
            self._wake.notify_all()
        self._worker.close()
        self._release_state_dir()

    def _release_state_dir(self) -> None:
        if self.state_lock is not None:
            self.state_lock.release()

    def _bump(self) -> int:
        self._generation += 1
        self._wake.notify_all()
        self._worker.submit(self._compute)
        return self._generation

    def _compute(self) -> None:
        """Run the pipeline on the newest config and frame (on the worker thread) and publish the result."""
        with self._lock:
            if self._stop or self._done_generation >= self._generation:
                return                  # closed, or a run that started after this job was queued covered it
            generation, config, index = self._generation, self._config, self._frame_index
            self.busy = True
        error, result = None, None
        try:
            result = self._pipeline.run(self.frame(index), config, state=self._carried.before(index, config))
            self._carried.after(index, config, result)
        except Exception as exc:   # an engine bug must not kill the server: report it, keep the last result
            error = failure_text(exc)
        with self._lock:
            self.busy = False
            stale = generation < self._generation
            self._done_generation = max(self._done_generation, generation)
            if error is None:
                self.result = result
            self.error = error
            self._wake.notify_all()
            if stale and error is None:
                return                 # a newer change is queued: do not publish a result it has outdated
            previous = self._published
            self._published = (config, index)
            update = Update(generation, self.result, error, previous is None or previous[0] != config,
                            previous is None or previous[1] != index)
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(update)
            except Exception:
                log.exception("session listener failed")

    # --------------------------------------------------------------- autosave
    def _save(self, generation: int) -> None:
        # Called after change `generation`, outside the session lock, so the worker starts computing at once; the
        # write waits up to SAVE_YIELD_S for that run and is done before the changing call returns (kill -9 safe).
        # Writers queue on the save lock and each writes the state current when it gets there, so the last one
        # to finish has written the newest state; a writer whose state is already on disk skips the write. A write
        # that fails rolls memory back to what the disk holds, and every change it undid raises AutosaveError.
        self._notify_change()
        if self.state_dir is None:
            return
        with self._lock:   # let a quick result go first: the dump and fsync would slow it down (GIL, disk)
            self._wake.wait_for(lambda: self._done_generation >= generation or self._stop, SAVE_YIELD_S)
        with self._save_lock:
            if self._rolled_back >= generation:
                raise AutosaveError(self._save_failure)
            with self._lock:
                now = _Saved(self._config, tuple(self._undo), tuple(self._redo),
                             {"source": self.source_name, "frame_index": self._frame_index}, self.source)
            saved = self._saved
            config_due = saved is None or now.config != saved.config
            state_due = saved is None or now.state != saved.state
            disk = saved or now
            try:
                if config_due:
                    atomic_write_text(self.state_dir / CONFIG_FILE, config_to_yaml(now.config))
                    disk = replace(disk, config=now.config, undo=now.undo, redo=now.redo)
                if state_due:
                    atomic_write_text(self.state_dir / STATE_FILE, json.dumps(now.state, indent=2))
                    disk = replace(disk, state=now.state, source=now.source)
            except OSError as exc:
                message = (f"state dir {self.state_dir}: cannot save the session there "
                           f"({exc.strerror or exc}); the change was not applied")
                if saved is not None:            # None: the first save, in the constructor, which fails with it
                    self._saved = disk
                    self._roll_back(disk, message)
                raise AutosaveError(message) from None
            self._saved = disk

    def _roll_back(self, disk: _Saved, message: str) -> None:
        with self._lock:
            self._config, self._undo, self._redo = disk.config, list(disk.undo), list(disk.redo)
            if self.source is not disk.source:
                self.source = disk.source
                self._frames.clear()
                self._pipeline.clear()
                self._carried.clear()
            self.source_name, self._frame_index = disk.state["source"], disk.state["frame_index"]
            self._rolled_back, self._save_failure = self._generation, message
            self._bump()
        self._notify_change()

    def _notify_change(self) -> None:
        for listener in list(self._change_listeners):
            try:
                listener(self._generation)
            except Exception:
                log.exception("session change listener failed")

