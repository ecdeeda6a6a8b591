"""Which CPU kernels the SGPR uses: the compiled ones (`compiled.py`, numba) where they load, else torch's blocks.

`get()` imports and loads them on first use (from numba's on-disk cache: well under a second; a fresh install
compiles once, seconds). A server that must answer its first frame at once calls `defer()` before it and
`warm_up_in_background()` once it serves: until the kernels are ready, `get()` answers None without waiting and
the fit runs on torch's block loop (the same sums, float32 kernel values), so nothing waits on the compiler, and
the first frame does not share the cores with it.
"""

from __future__ import annotations

import threading
from types import ModuleType

_lock = threading.Lock()
_ready = threading.Event()
_state: dict[str, object] = {"module": None, "failed": False, "background": False, "load_s": None}


def _load() -> ModuleType | None:
    with _lock:
        if _ready.is_set() or _state["failed"]:
            return _state["module"]  # type: ignore[return-value]
        try:
            from . import compiled
        except ImportError:                 # numba missing: the torch path serves
            _state["failed"] = True
            return None
        _state["load_s"] = compiled.warm_up()
        _state["module"] = compiled
        _ready.set()
        return compiled


def get() -> ModuleType | None:
    """The compiled kernels module, or None where numba is missing (or still compiling in the background)."""
    if _ready.is_set():
        return _state["module"]  # type: ignore[return-value]
    if _state["background"]:
        return None
    return _load()


def defer() -> None:
    """From now on `get()` never waits: it serves None until `warm_up_in_background()` has loaded the kernels."""
    _state["background"] = True


def warm_up_in_background() -> threading.Thread:
    """Load (or compile) the kernels in a daemon thread; `get()` serves None until they are ready."""
    defer()
    thread = threading.Thread(target=_load, name="vgnav-kernels", daemon=True)
    thread.start()
    return thread


def load_seconds() -> float | None:
    """Seconds the kernels took to load or compile in this process (None: not loaded)."""
    return _state["load_s"]  # type: ignore[return-value]
