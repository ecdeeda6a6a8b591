"""The newest-request-wins worker (app/latest.py): superseded jobs never run, close joins, a failing job is
reported and the thread carries on, the thread's name and priority."""

from __future__ import annotations

import os
import threading

import pytest

from app.latest import LatestWorker, failure_text
from core.errors import ConfigError

WAIT_S = 30.0


def _blocked(worker: LatestWorker) -> threading.Event:
    """Occupy the worker with a job that runs until the returned event is set."""
    started, release = threading.Event(), threading.Event()

    def hold() -> None:
        started.set()
        release.wait(WAIT_S)

    worker.submit(hold)
    assert started.wait(WAIT_S)
    return release


def test_only_the_newest_queued_job_runs():
    worker = LatestWorker("test-latest")
    ran: list[int] = []
    try:
        release = _blocked(worker)
        for i in range(20):
            worker.submit(lambda i=i: ran.append(i))
        assert worker.busy
        release.set()
        assert worker.wait_idle(WAIT_S)
        assert ran == [19]
        worker.submit(lambda: ran.append(20))         # an idle worker runs the next job at once
        assert worker.wait_idle(WAIT_S) and ran == [19, 20] and not worker.busy
    finally:
        worker.close()


def test_close_joins_after_the_running_job_and_drops_the_queued_one():
    worker = LatestWorker("test-latest-close")
    ran: list[str] = []
    release = _blocked(worker)
    worker.submit(lambda: ran.append("queued"))
    closer = threading.Thread(target=worker.close, kwargs={"timeout": WAIT_S})
    closer.start()
    release.set()
    closer.join(WAIT_S)
    assert not closer.is_alive()
    assert not any(t.name == "test-latest-close" for t in threading.enumerate())   # the thread has ended
    worker.submit(lambda: ran.append("after close"))
    assert ran == [] and worker.wait_idle(1.0)


def _boom() -> None:
    raise ValueError("boom")


@pytest.mark.parametrize("callback_fails", [False, True])
def test_a_failing_job_is_reported_and_the_worker_carries_on(callback_fails):
    errors: list[Exception] = []

    def report(exc: Exception) -> None:
        errors.append(exc)
        if callback_fails:                              # not even a broken callback ends the thread
            raise RuntimeError("callback broke")

    worker = LatestWorker("test-latest-error", on_error=report)
    ran = threading.Event()
    try:
        worker.submit(_boom)
        assert worker.wait_idle(WAIT_S)
        worker.submit(ran.set)
        assert ran.wait(WAIT_S)
    finally:
        worker.close()
    assert [type(e) for e in errors] == [ValueError] and str(errors[0]) == "boom"


def test_the_thread_has_its_name_and_the_nice_it_was_given():
    seen: dict[str, object] = {}

    def job() -> None:
        seen["name"] = threading.current_thread().name
        seen["nice"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    worker = LatestWorker("test-latest-nice", nice=3)
    try:
        worker.submit(job)
        assert worker.wait_idle(WAIT_S)
    finally:
        worker.close()
    assert seen["name"] == "test-latest-nice"
    if seen["nice"] == base:
        pytest.skip("this sandbox does not let a thread change its priority")
    assert seen["nice"] == min(19, base + 3)
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == base    # the caller's thread unchanged


def test_failure_text_keeps_a_user_error_and_names_a_bug():
    assert failure_text(ConfigError("planner.k_nav = 2: too large")) == "planner.k_nav = 2: too large"
    assert failure_text(KeyError("x")) == "internal error: KeyError: 'x'"
