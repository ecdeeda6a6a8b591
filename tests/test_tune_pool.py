"""The local pool of `vgnav tune` (core/tune/executors.py): a cancel ends it whatever its workers are doing (still
starting, reading a large job, computing), and a worker that dies fails its configuration instead of hanging it."""

from __future__ import annotations

import os
import threading

import pytest
from tune_support import SlowToSend, die_or_size, payload_size
from waiting import until

from core.tune import ExecutorError, LocalPool

LARGE = 8_000_000                 # bytes: far over a pipe's 64 KiB, sending it blocks until the worker reads it
HANG_S = 120                      # a deadlock detector, not a timing: every close here takes about a second


def _close_in_thread(pool: LocalPool, *, cancel: bool) -> threading.Thread:
    closer = threading.Thread(target=pool.close, kwargs={"cancel": cancel}, daemon=True)
    closer.start()
    closer.join(HANG_S)
    return closer


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.parametrize("round_", range(3))
def test_a_cancel_right_after_a_large_job_is_submitted_ends_the_pool(round_) -> None:
    """The cancel of issue 24 item 2: the job is still being sent to a worker that has not started yet."""
    pool = LocalPool(1, fn=payload_size, threads=1)
    pids = pool.pids()
    future = pool.submit(SlowToSend(0.5, LARGE))
    closer = _close_in_thread(pool, cancel=True)
    assert not closer.is_alive(), "close(cancel=True) hung"
    with pytest.raises(ExecutorError, match="cancelled"):
        future.result(timeout=0)
    until(lambda: not any(_alive(pid) for pid in pids), HANG_S)      # killed (reaped by a thread of the pool)


def test_a_large_job_runs_and_close_waits_for_it() -> None:
    pool = LocalPool(2, fn=payload_size, threads=1)
    futures = [pool.submit(SlowToSend(0.1, LARGE)), pool.submit("abc"), pool.submit(SlowToSend(0.1, LARGE))]
    assert [f.result(timeout=HANG_S) for f in futures] == [LARGE, 3, LARGE]
    closer = _close_in_thread(pool, cancel=False)
    assert not closer.is_alive()


def test_a_worker_that_dies_fails_its_job_and_the_pool_goes_on() -> None:
    pool = LocalPool(1, fn=die_or_size, threads=1)
    try:
        dead = pool.submit("die")
        with pytest.raises(ExecutorError, match="worker process died"):
            dead.result(timeout=HANG_S)
        assert pool.submit("four").result(timeout=HANG_S) == 4
    finally:
        pool.close(cancel=True)
