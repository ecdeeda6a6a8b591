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
import os
import queue
import socket
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Protocol

from ..errors import VGNavError
from ..sim.trials import worker_thread_env
from ..threads import exit_with_parent, usable_cores
from .evaluate import ConfigJob, evaluate_configuration

RAY_INSTALL = 'Ray is not installed: pip install "vgnav-workbench[ray]" (or pip install ".[ray]" in a checkout)'
JobFunction = Callable[[ConfigJob], Any]


class ExecutorError(VGNavError):
    """An executor that cannot start: Ray missing, a cluster that cannot be reached, a bad worker count."""


class WorkerDied(ExecutorError):
    """A pool worker that died with its job (a segfault, the OOM killer, a kill)."""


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


def _serve(conn: Connection, fn: JobFunction, threads: int) -> None:
    """A pool worker's loop: receive a job, run `fn` on it, send back ("ok", result) or ("error", exception)."""
    import torch

    torch.set_num_threads(threads)
    exit_with_parent()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):             # the pool closed its end: no more jobs
            return
        try:
            answer: tuple[str, Any] = ("ok", fn(job))
        except Exception as exc:                # the job's own error goes back to its future
            answer = ("error", exc)
        try:
            conn.send(answer)
        except (EOFError, OSError):
            return
        except Exception as exc:                # a result or an exception that does not pickle
            conn.send(("error", ExecutorError(f"the job's answer cannot be sent back: {error_line(exc)}")))


def error_line(exc: BaseException) -> str:
    """An exception as 'Type: message' on one line."""
    return f"{type(exc).__name__}: {exc}".replace("\n", " ")


class _Worker:
    """One spawned process and the parent's end of its pipe; a thread of the pool feeds it one job at a time."""

    def __init__(self, context: Any, fn: JobFunction, threads: int) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, fn, threads), daemon=True,
                                       name="vgnav-tune-worker")
        self.process.start()
        child.close()                           # the worker's end lives in the worker only: its death is EOF here

    def run(self, job: Any) -> Any:
        """Send the job, wait for its answer; ExecutorError when the worker dies (or is killed) meanwhile."""
        try:
            self.conn.send(job)
            status, value = self.conn.recv()
        except (EOFError, OSError):
            code = self.process.exitcode        # None while it is still being taken down: no wait here
            raise WorkerDied("the worker process died" + (f" (exit code {code})" if code is not None else "")
                             ) from None
        if status == "error":
            raise value
        return value

    def end(self, *, kill: bool) -> None:
        """Stop the process: at once (`kill`, reaped in the background), or by closing its pipe after the job in
        hand."""
        if not kill:
            self.conn.close()
            self.process.join()
            return
        if self.process.is_alive():
            self.process.kill()
        self.conn.close()
        # A killed process can take seconds to be gone (its memory unmapped on a busy machine, with torch half
        # imported): waitpid would hold the cancel that long, so a thread reaps it.
        threading.Thread(target=self.process.join, name="vgnav-tune-reap", daemon=True).start()


class LocalPool:
    """`workers` spawned processes on this machine (default: the usable cores), one configuration each at a time.

    Each worker has its own pipe and a thread here that sends it a job and waits for the answer. A cancel kills
    the processes, which ends every send and wait on their pipes at once: a job still being sent to a worker that
    has not started yet cannot hold the pool (multiprocessing.Pool's terminate waited for such a send forever). A
    worker that dies fails the job it held and is replaced for the next one."""

    def __init__(self, workers: int | None = None, *, fn: JobFunction = evaluate_configuration,
                 threads: int = 0) -> None:
        workers = usable_cores() if workers is None else workers
        if workers < 1:
            raise ExecutorError(f"--workers must be at least 1, not {workers}")
        self.slots = workers
        self.threads = threads or max(1, usable_cores() // workers)
        self._fn = fn
        self._context = multiprocessing.get_context("spawn")
        self._jobs: queue.SimpleQueue[tuple[Any, Future[Any]] | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._cancelled = False
        with worker_thread_env(self.threads):
            self._workers = [_Worker(self._context, fn, self.threads) for _ in range(workers)]
        self._feeders = [threading.Thread(target=self._feed, args=(k,), name=f"vgnav-tune-feed-{k}", daemon=True)
                         for k in range(workers)]
        for feeder in self._feeders:
            feeder.start()

    def pids(self) -> list[int]:
        """The process ids of the workers now."""
        with self._lock:
            return [w.process.pid for w in self._workers if w.process.pid is not None]

    def submit(self, job: ConfigJob) -> Future[Any]:
        """Queue the job for the next free worker."""
        future: Future[Any] = Future()
        future.set_running_or_notify_cancel()
        with self._lock:
            if self._cancelled:
                raise ExecutorError("the pool is closed")
            self._jobs.put((job, future))
        return future

    def _feed(self, k: int) -> None:
        """Worker k's thread: its jobs one at a time, until the sentinel or a cancel."""
        while (item := self._jobs.get()) is not None:
            job, future = item
            with self._lock:
                worker, cancelled = self._workers[k], self._cancelled
            if cancelled:
                future.set_exception(ExecutorError("cancelled before it started"))
                continue
            try:
                future.set_result(worker.run(job))
            except Exception as exc:
                with self._lock:
                    cancelled = self._cancelled
                future.set_exception(ExecutorError("cancelled before it finished") if cancelled else exc)
                if isinstance(exc, WorkerDied) and not cancelled:
                    self._respawn(k)

    def _respawn(self, k: int) -> None:
        """A fresh process in place of worker k, which died."""
        dead = self._workers[k]
        dead.end(kill=True)
        with worker_thread_env(self.threads):
            fresh = _Worker(self._context, self._fn, self.threads)
        with self._lock:
            self._workers[k] = fresh

    def close(self, *, cancel: bool = False) -> None:
        """Wait for the queued jobs and end the processes; `cancel` kills them at once (their futures fail)."""
        if cancel:
            with self._lock:
                self._cancelled = True
                workers = list(self._workers)
            for worker in workers:              # ends any send to or wait on a worker now
                if worker.process.is_alive():
                    worker.process.kill()
        for _ in self._feeders:
            self._jobs.put(None)
        for feeder in self._feeders:
            feeder.join()
        for worker in self._workers:
            worker.end(kill=cancel)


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
        target, found_in = (address, "") if address != "auto" else auto_address()
        why = None if target is None else unanswered(target)   # before ray.init: it retries a dead address for minutes
        if why is not None:
            shown = repr(address) if not found_in else f"'auto' ({target}, from {found_in})"
            hint = "; a head that ended without `ray stop` leaves that file: start one with `ray start --head`" \
                if found_in.endswith("ray_current_cluster") else ""
            raise ExecutorError(f"cannot reach the Ray cluster at {shown}: {why}{hint}")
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


def auto_address() -> tuple[str | None, str]:
    """(address, where it was found) of the cluster `ray.init("auto")` would try first: RAY_ADDRESS, else the file
    the last `ray start` here wrote ($RAY_TMPDIR, else $TMPDIR, else /tmp: ray/ray_current_cluster, which a head
    that died without `ray stop` leaves behind); (None, "") when neither names one (Ray then looks for a head by
    its processes, and says so at once when there is none)."""
    from_env = os.environ.get("RAY_ADDRESS", "").strip()
    if from_env:
        return from_env, "RAY_ADDRESS"
    folder = os.environ.get("RAY_TMPDIR") or os.environ.get("TMPDIR") or "/tmp"
    address_file = Path(folder) / "ray" / "ray_current_cluster"
    try:
        text = address_file.read_text().strip()
    except OSError:
        return None, ""
    return (text, str(address_file)) if text else (None, "")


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
