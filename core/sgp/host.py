"""The engine's calls into numpy's and scipy's BLAS (OpenBLAS) run on one thread.

OpenBLAS keeps its own pool of worker threads, which spin after each call like OpenMP's do (core/threads.py). On
two shared cores, with torch's team beside them, a 2-thread OpenBLAS made the G-SGP fit + predict take 1.5 s
instead of 76 ms under load (issue 13, measured), and the engine's matrices are small enough that a second BLAS
thread gained nothing when quiet. `one_blas_thread()` limits OpenBLAS to one thread while the engine's host
linear algebra runs; it is re-entrant and counted, so that the G and visual chains, which run side by side,
restore the user's setting only when the last of them leaves.

The limit is set through OpenBLAS's own `openblas_set_num_threads` (found by threadpoolctl), not threadpoolctl's
`limit()`: since threadpoolctl 3.8 a limit set from any Python thread but the first one that set one is silently
ignored (its "controlling thread"), and the visual chain's thread is such a thread; the engine then ran its BLAS
calls on two threads that spin for each other, which made a trial's engine 7x slower under load (issue 26, h26c).
"""

from __future__ import annotations

import itertools
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy  # noqa: F401  (both OpenBLAS copies loaded before the controller looks for them)
import scipy.linalg  # noqa: F401
from threadpoolctl import ThreadpoolController


class _OneThread:
    """A counted limit: the first holder sets OpenBLAS to one thread, the last one restores it (from any thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holders = 0
        self._saved: list[tuple[Callable[[int], Any], int]] = []
        self._libs: list[tuple[Any, Callable[[int], Any]]] = []
        self._modules_seen = -1

    def _openblas(self) -> list[tuple[Any, Callable[[int], Any]]]:
        """Every OpenBLAS loaded now, with its setter; scanned again (7-11 ms) only after a new module was imported
        (opencv brings a third copy of its own)."""
        if len(sys.modules) != self._modules_seen:
            self._modules_seen = len(sys.modules)
            libs = ThreadpoolController().select(internal_api="openblas").lib_controllers
            self._libs = [(lib, _setter(lib)) for lib in libs]
        return self._libs

    def enter(self) -> None:
        with self._lock:
            if self._holders == 0:
                self._saved = []
                for lib, set_threads in self._openblas():
                    threads = lib.get_num_threads()
                    if threads is not None and threads != 1:
                        self._saved.append((set_threads, threads))
                        set_threads(1)
            self._holders += 1

    def leave(self) -> None:
        with self._lock:
            self._holders -= 1
            if self._holders == 0:
                for set_threads, threads in self._saved:
                    set_threads(threads)
                self._saved = []


def _setter(lib: Any) -> Callable[[int], Any]:
    """The library's own thread-count setter: `openblas_set_num_threads` under its symbol prefix and suffix, process
    wide (threadpoolctl's per-thread OpenMP call where OpenBLAS is built on OpenMP)."""
    if getattr(lib, "threading_layer", None) != "openmp":
        for prefix, suffix in itertools.product(("", "scipy_"), ("", "64_", "_64")):
            function = getattr(lib.dynlib, f"{prefix}openblas_set_num_threads{suffix}", None)
            if function is not None:
                return function
    return lib.set_num_threads


_ONE_THREAD = _OneThread()


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with numpy's and scipy's OpenBLAS on one thread (re-entrant, thread-safe)."""
    _ONE_THREAD.enter()
    try:
        yield
    finally:
        _ONE_THREAD.leave()
