"""Where configurations run: a local process pool or an existing Ray cluster, behind one small interface.

Both run the same per-configuration function (core/tune/evaluate.py's `evaluate_configuration`, or one given in
its place) on the same `ConfigJob`s, so a study gives the same per-configuration outcomes on either:

    executor = LocalPool(workers=2)            # spawned processes on this machine
    executor = RayExecutor("auto")             # one Ray task per configuration on the cluster `ray start` made
    future = executor.submit(job)              # a concurrent.futures.Future of the function's result
    executor.close(cancel=True)                # stop: drop queued jobs, end the running ones

`slots` is how many configurations run at once (the study keeps that many in flight) and `threads` the torch
threads each one computes with.
"""

from __future__ import annotations

import logging
import multiprocessing
import socket
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Protocol

from ..errors import VGNavError
from ..sim.trials import worker_thread_env
from ..threads import exit_with_parent, usable_cores
from .evaluate import ConfigJob, evaluate_configuration

RAY_INSTALL = 'Ray is not installed: pip install "vgnav-workbench[ray]" (or pip install ".[ray]" in a checkout)'
JobFunction = Callable[[ConfigJob], Any]


class ExecutorError(VGNavError):
    """An executor that cannot start: Ray missing, a cluster that cannot be reached, a bad worker count."""


class Executor(Protocol):
    """Runs ConfigJobs: `slots` at once, each with `threads` threads."""

    slots: int
    threads: int

    def submit(self, job: ConfigJob) -> Future[Any]:
        """Start the job; its result (or the exception it raised) comes in the future."""
        ...

    def close(self, *, cancel: bool = False) -> None:
        """Release the workers; `cancel` ends running jobs too instead of waiting for them."""
        ...


def _init_process(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)
    exit_with_parent()


class LocalPool:
    """`workers` spawned processes on this machine (default: the usable cores), one configuration each at a time."""

    def __init__(self, workers: int | None = None, *, fn: JobFunction = evaluate_configuration,
                 threads: int = 0) -> None:
        workers = usable_cores() if workers is None else workers
        if workers < 1:
            raise ExecutorError(f"--workers must be at least 1, not {workers}")
        self.slots = workers
        self.threads = threads or max(1, usable_cores() // workers)
        self._fn = fn
        self._lock = threading.Lock()
        self._pending: set[Future[Any]] = set()
        with worker_thread_env(self.threads):
            self._pool = multiprocessing.get_context("spawn").Pool(workers, initializer=_init_process,
                                                                   initargs=(self.threads,))

    def submit(self, job: ConfigJob) -> Future[Any]:
        """Queue the job on the pool."""
        future: Future[Any] = Future()
        future.set_running_or_notify_cancel()
        with self._lock:
            self._pending.add(future)

        def done(result: Any) -> None:
            self._settle(future, result, None)

        def failed(exc: BaseException) -> None:
            self._settle(future, None, exc)

        self._pool.apply_async(self._fn, (job,), callback=done, error_callback=failed)
        return future

    def _settle(self, future: Future[Any], result: Any, exc: BaseException | None) -> None:
        with self._lock:
            if future not in self._pending:
                return
            self._pending.discard(future)
        if exc is None:
            future.set_result(result)
        else:
            future.set_exception(exc)

    def close(self, *, cancel: bool = False) -> None:
        """Wait for the queued jobs and end the processes; `cancel` kills them at once (their futures fail)."""
        if cancel:
            self._pool.terminate()
            with self._lock:
                left, self._pending = self._pending, set()
            for future in left:
                future.set_exception(ExecutorError("cancelled before it finished"))
        else:
            self._pool.close()
        self._pool.join()


def import_ray() -> Any:
    """The `ray` module, or ExecutorError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ExecutorError(RAY_INSTALL) from None
    return ray


class RayExecutor:
    """One Ray task per configuration on the cluster at `address` ('auto': the one `ray start` runs here).

    A thin adapter: the task is the same function the local pool runs, given the same job; `slots` is `workers`
    or the cluster's CPUs, and each task asks Ray for one CPU and computes with one thread."""

    def __init__(self, address: str, *, workers: int | None = None, fn: JobFunction = evaluate_configuration) -> None:
        ray = import_ray()
        why = unanswered(address)         # before ray.init, which retries a dead address for minutes
        if why is not None:
            raise ExecutorError(f"cannot reach the Ray cluster at {address!r}: {why}")
        try:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False, logging_level=logging.WARNING)
        except Exception as exc:          # ConnectionError, RuntimeError, ValueError: Ray's own words say which
            raise ExecutorError(f"cannot reach the Ray cluster at {address!r}: {exc}") from None
        self._ray = ray
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = workers or max(1, cpus)
        self.threads = 1
        self._task = ray.remote(num_cpus=1)(fn)
        self._threads = ThreadPoolExecutor(self.slots, thread_name_prefix="vgnav-ray")
        self._lock = threading.Lock()
        self._refs: set[Any] = set()

    def submit(self, job: ConfigJob) -> Future[Any]:
        """Start the job as a Ray task; a thread waits for it with ray.get."""
        ref = self._task.remote(job)
        with self._lock:
            self._refs.add(ref)
        return self._threads.submit(self._get, ref)

    def _get(self, ref: Any) -> Any:
        try:
            return self._ray.get(ref)
        finally:
            with self._lock:
                self._refs.discard(ref)

    def close(self, *, cancel: bool = False) -> None:
        """Wait for the tasks (or cancel them: ray.cancel with force) and stop waiting threads."""
        if cancel:
            with self._lock:
                refs = list(self._refs)
            for ref in refs:
                self._ray.cancel(ref, force=True)
        self._threads.shutdown(wait=True, cancel_futures=cancel)


def unanswered(address: str, timeout_s: float = 2.0) -> str | None:
    """Why nothing answers at a Ray address 'HOST:PORT' or 'ray://HOST:PORT' (None: something listens, or 'auto').

    Ray itself retries such an address for minutes, or names something else (its token check runs first)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return None
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        return f"nothing answers at {host}:{port} ({exc.strerror or type(exc).__name__})"
    return None


def make_executor(*, workers: int | None = None, ray_address: str | None = None,
                  fn: JobFunction = evaluate_configuration) -> Executor:
    """The local pool, or the Ray executor when `ray_address` is given ('auto' or host:port)."""
    if ray_address is not None:
        return RayExecutor(ray_address, workers=workers, fn=fn)
    return LocalPool(workers, fn=fn)
