"""The engine's calls into numpy's and scipy's BLAS (OpenBLAS) run on one thread.

OpenBLAS keeps its own pool of worker threads, which spin after each call like OpenMP's do (core/threads.py). On
two shared cores, with torch's team beside them, a 2-thread OpenBLAS made the G-SGP fit + predict take 1.5 s
instead of 76 ms under load (issue 13, measured), and the engine's matrices are small enough that a second BLAS
thread gained nothing when quiet. `one_blas_thread()` limits OpenBLAS to one thread while the engine's host
linear algebra runs; it is re-entrant and counted, so that the G and visual chains, which run side by side,
restore the user's setting only when the last of them leaves.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy  # noqa: F401  (both OpenBLAS copies loaded before the controller looks for them)
import scipy.linalg  # noqa: F401
from threadpoolctl import ThreadpoolController


class _OneThread:
    """A counted limit: the first holder sets OpenBLAS to one thread, the last one restores it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holders = 0
        self._limit: Any = None
        self._controller: Any = None
        self._modules_seen = -1

    def _openblas(self) -> Any:
        """Every OpenBLAS loaded now; scanned again (7-11 ms) only after a new module was imported (opencv
        brings a third copy of its own)."""
        if len(sys.modules) != self._modules_seen:
            self._modules_seen = len(sys.modules)
            self._controller = ThreadpoolController().select(internal_api="openblas")
        return self._controller

    def enter(self) -> None:
        with self._lock:
            if self._holders == 0:
                self._limit = self._openblas().limit(limits=1)
            self._holders += 1

    def leave(self) -> None:
        with self._lock:
            self._holders -= 1
            if self._holders == 0:
                self._limit.restore_original_limits()
                self._limit = None


_ONE_THREAD = _OneThread()


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with numpy's and scipy's OpenBLAS on one thread (re-entrant, thread-safe)."""
    _ONE_THREAD.enter()
    try:
        yield
    finally:
        _ONE_THREAD.leave()
