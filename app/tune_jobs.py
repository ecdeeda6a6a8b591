"""A tuning study running in a background thread, cancellable: what the REST routes and the Tune tab share.

    job = BackgroundStudy(study_run, LocalPool(2), progress=print).start()
    job.alive()        # still running
    job.stop()         # cancel: configurations in flight end (a later run of the same study runs them again)
    job.error          # 'Type: message' (core.tune.error_text) when the study stopped on an exception, else None

The thread is a daemon: a server that exits does not wait for a study; the study's storage keeps what finished.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

from core.tune import error_text

log = logging.getLogger(__name__)


class BackgroundStudy:
    """`run` (a core.tune.StudyRun) on `executor` in a daemon thread; `progress` and `on_end` called from it."""

    def __init__(self, run: Any, executor: Any, *, progress: Callable[[Any], None] | None = None,
                 on_end: Callable[[BackgroundStudy], None] | None = None) -> None:
        self.run, self.executor = run, executor
        self.cancel = threading.Event()
        self.error: str | None = None
        self._progress, self._on_end = progress, on_end
        self.thread = threading.Thread(target=self._work, name=f"vgnav-tune-{run.name}", daemon=True)

    def start(self) -> BackgroundStudy:
        """Start the thread; self."""
        self.thread.start()
        return self

    def alive(self) -> bool:
        """Whether the study is still running."""
        return self.thread.is_alive()

    def stop(self, timeout_s: float = 60.0) -> None:
        """Cancel the study and wait up to `timeout_s` s for its thread to end."""
        self.cancel.set()
        if self.thread.is_alive() and threading.current_thread() is not self.thread:
            self.thread.join(timeout_s)

    def _work(self) -> None:
        try:
            self.run.run(self.executor, progress=self._progress, cancel=self.cancel)
        except Exception as exc:           # the study stops; its storage still holds what it finished
            self.error = error_text(exc)
            log.error("tune study %s failed", self.run.name, exc_info=exc)
        finally:
            if self._on_end is not None:
                self._on_end(self)
