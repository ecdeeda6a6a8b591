"""A staged, keyed cache of computations on one frame, generic over a table of stages.

The table says, per stage, the config parts it reads (dotted paths) and the stages it consumes. A stage's
cache key is (frame uid, hash of the parts it reads, its inputs' keys, and for a stage that reads state carried
from an earlier frame that state's token), so a config change re-runs exactly the stages that read it and what
is downstream of them. `StageRun` plans every needed stage's key up front, serves
unchanged stages from a `StageCache` and times the rest (ms). Beside it, the two runtime helpers of a staged
run: a scope with a given torch thread count and the one worker thread a side chain runs on.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any

import torch

from .config import Config, section_hasher

Table = Mapping[str, tuple[str, ...]]


def closure(wanted: Iterable[str], deps: Table) -> tuple[str, ...]:
    """The `wanted` stages and every stage they consume, in the table's order (each after its inputs)."""
    needed: set[str] = set()
    stack = list(wanted)
    while stack:
        name = stack.pop()
        if name not in needed:
            needed.add(name)
            stack.extend(deps[name])
    return tuple(name for name in deps if name in needed)


class StageCache:
    """The last value of every stage, under the key it was computed with."""

    def __init__(self) -> None:
        self._entries: dict[str, tuple[str, Any]] = {}

    def clear(self) -> None:
        """Forget every stage."""
        self._entries.clear()

    def copy(self) -> StageCache:
        """A cache holding the same stages (values shared), that then fills apart from this one."""
        other = StageCache()
        other._entries = dict(self._entries)
        return other

    def holds(self, name: str, key: str) -> bool:
        """True when `name` was last computed under `key`."""
        entry = self._entries.get(name)
        return entry is not None and entry[0] == key

    def value(self, name: str) -> Any:
        """The last value of `name`."""
        return self._entries[name][1]

    def put(self, name: str, key: str, value: Any) -> None:
        """Keep `value` as `name`'s result under `key`."""
        self._entries[name] = (key, value)


class StageRun:
    """One run over a frame: every needed stage's key, planned up front, and the timings (ms) and flags."""

    def __init__(self, cache: StageCache, uid: object, config: Config, needed: Iterable[str], *,
                 reads: Table, deps: Table, extra: Mapping[str, str] | None = None) -> None:
        self.cache = cache
        self.keys: dict[str, str] = {}
        digest = section_hasher(config)
        extra = extra or {}
        for name in needed:   # `needed` lists every stage after its inputs
            parts = [str(uid), digest(*reads[name]) if reads[name] else "",
                     *(self.keys[d] for d in deps[name]), *((extra[name],) if name in extra else ())]
            self.keys[name] = hashlib.blake2b("|".join(parts).encode(), digest_size=8).hexdigest()
        self.timings: dict[str, float] = {}
        self.recomputed: dict[str, bool] = {}

    def dirty(self, name: str) -> bool:
        """True when `name` must be computed (its cached key differs)."""
        return not self.cache.holds(name, self.keys[name])

    def stage(self, name: str, compute: Callable[[], Any]) -> Any:
        """Serve `name` from the cache when its key is unchanged, else compute it and time it (ms)."""
        if not self.dirty(name):
            self.timings[name], self.recomputed[name] = 0.0, False
            return self.cache.value(name)
        start = time.perf_counter()
        value = compute()
        self.timings[name] = (time.perf_counter() - start) * 1e3
        self.recomputed[name] = True
        self.cache.put(name, self.keys[name], value)
        return value


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with `count` torch threads (0: leave as is), restoring the previous count."""
    before = torch.get_num_threads()
    if count > 0 and count != before:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def side_pool() -> ThreadPoolExecutor:
    """One worker thread, shared by all runs, that runs a side chain beside the main one."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vgnav-visual")
        return _pool
