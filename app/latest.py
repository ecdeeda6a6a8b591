"""One background thread that runs only the newest job submitted to it: newest request wins.

    worker = LatestWorker("vgnav-compare", on_error=report)
    worker.submit(job)        # replaces a queued job that has not started; a running job finishes first
    worker.wait_idle(10.0)    # nothing queued and nothing running
    worker.close()            # drop the queued job, let the running one finish, join the thread

A job is a call without arguments that reads the newest state when it starts, so dropping the jobs a newer one
has superseded loses nothing. The session's compute thread, the GUI's change applier, the compare panel and the
fit button each run on one.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from core.errors import VGNavError
from core.threads import lower_priority

log = logging.getLogger(__name__)

Job = Callable[[], None]


def failure_text(exc: Exception) -> str:
    """What a user is told of a failed job: a VGNavError's own message; anything else, a bug, as an internal
    error (logged with its traceback)."""
    if isinstance(exc, VGNavError):
        return str(exc)
    log.error("%s: job failed", threading.current_thread().name, exc_info=exc)
    return f"internal error: {type(exc).__name__}: {exc}"


class LatestWorker:
    """A daemon thread named `name` that runs the newest submitted job; an exception a job raises goes to
    `on_error` (default: logged) and the thread carries on. `nice` > 0 lowers the thread's priority by that
    much (core/threads.lower_priority), and so that of the threads its jobs start."""

    def __init__(self, name: str, *, on_error: Callable[[Exception], None] | None = None, nice: int = 0) -> None:
        self.name = name
        self._on_error = on_error
        self._nice = nice
        self._cond = threading.Condition()
        self._queued: Job | None = None
        self._running = False
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def native_id(self) -> int | None:
        """The OS id of the worker thread (what its priority is set on)."""
        return self._thread.native_id

    @property
    def busy(self) -> bool:
        """True while a job is queued or running."""
        with self._cond:
            return self._queued is not None or self._running

    def submit(self, job: Job) -> None:
        """Queue `job` in place of any queued one that has not started (ignored once closed)."""
        with self._cond:
            if not self._closed:
                self._queued = job
                self._cond.notify_all()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until no job is queued or running; False after `timeout` s."""
        with self._cond:
            return self._cond.wait_for(lambda: self._queued is None and not self._running, timeout)

    def close(self, timeout: float = 5.0) -> None:
        """Drop the queued job and join the thread once the running job (if any) returns, waiting up to `timeout` s."""
        with self._cond:
            self._closed, self._queued = True, None
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:     # a job that closes its own worker cannot join it
            self._thread.join(timeout)

    def _loop(self) -> None:
        lower_priority(self._nice)
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._queued is not None or self._closed)
                if self._closed:
                    return
                job, self._queued, self._running = self._queued, None, True
            try:
                job()
            except Exception as exc:        # a failed job must not end the thread: report it, run the next one
                self._report(exc)
            finally:
                with self._cond:
                    self._running = False
                    self._cond.notify_all()

    def _report(self, exc: Exception) -> None:
        if self._on_error is None:
            log.error("%s: job failed", self.name, exc_info=exc)
            return
        try:
            self._on_error(exc)
        except Exception:
            log.exception("%s: the error callback failed on %r", self.name, exc)
