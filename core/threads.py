"""CPU thread policy: how many threads the engine computes with, and how they wait, on a machine shared with others.

A workbench user's machine is never idle (a browser painting with software WebGL, a simulator, another job).
OpenMP's default wait policy spins a thread at every barrier until its partners arrive; when a partner has been
descheduled by another process the spinning thread burns its time slice waiting, and a 20 ms fit became 1-2 s on
two shared cores (measured, `vgnav bench --loaded`). So:

- `prefer_passive_wait()` sets `OMP_WAIT_POLICY=PASSIVE` (idle threads sleep instead of spinning) unless the user
  chose a policy. OpenMP reads it once, when torch loads, so the CLI and the server call it first (`app/__init__`).
- `usable_cores()` counts the cores this process may run on (its CPU affinity, e.g. under `taskset` or a cgroup
  cpuset), not the machine's; `resolve_threads(0)` uses it for `engine.threads = 0` (automatic).
- `lower_priority(nice)` lowers the calling thread's scheduling priority, for the server's compute thread: the
  threads it then creates (torch's OpenMP team, the visual-chain pool) inherit it, so the event loop that serves
  the browser, and the browser itself, are never starved by the engine.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from typing import Any

WAIT_POLICY_ENV = "OMP_WAIT_POLICY"


def usable_cores() -> int:
    """Number of CPU cores this process may run on (its affinity mask; os.cpu_count() where that is unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_threads(requested: int) -> int:
    """Torch CPU threads for a run: `requested` when > 0, else the usable cores."""
    return int(requested) if requested > 0 else usable_cores()


def prefer_passive_wait() -> bool:
    """Make OpenMP threads sleep rather than spin while waiting, unless the user set a policy; True if in effect.

    Has an effect only before torch (or anything else that loads OpenMP) is imported; returns False when torch
    was already loaded with another policy.
    """
    if WAIT_POLICY_ENV in os.environ:
        return os.environ[WAIT_POLICY_ENV].strip().upper() == "PASSIVE"
    if "torch" in sys.modules:
        return False
    os.environ[WAIT_POLICY_ENV] = "PASSIVE"
    return True


def lower_priority(nice: int) -> int:
    """Raise the calling thread's nice value by `nice` (Linux: per thread); returns the nice value now in effect."""
    if nice <= 0 or not hasattr(os, "setpriority"):
        return _thread_nice()
    tid = threading.get_native_id()
    with contextlib.suppress(OSError):   # not permitted (a sandbox): the thread keeps its priority
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    return _thread_nice()


def _thread_nice() -> int:
    try:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    except (AttributeError, OSError):
        return 0


def conditions() -> dict[str, Any]:
    """What a timing ran under: load average, usable cores, torch threads, OpenMP wait policy, thread nice."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    torch = sys.modules.get("torch")
    return {"load_average": load, "usable_cores": usable_cores(), "cpu_count": os.cpu_count(),
            "torch_threads": torch.get_num_threads() if torch is not None else None,
            "omp_wait_policy": os.environ.get(WAIT_POLICY_ENV, "default (spins)"), "nice": _thread_nice()}


def exit_with_parent(poll_s: float = 0.5) -> None:
    """In a worker process: end it within `poll_s` s once its parent is gone (e.g. killed with kill -9).

    A pool's workers otherwise finish the job in hand, minutes of sim trials whose result nobody reads."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os.kill(os.getpid(), signal.SIGKILL)     # at once: the job in hand has nobody to report to

    threading.Thread(target=watch, name="vgnav-parent-watch", daemon=True).start()

