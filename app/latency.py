"""Input-to-scene latency as the server sees it: from a GUI change's arrival to the scene messages of the result
that reflects it being handed to the websocket (ms), grouped by what the change made the pipeline recompute."""

from __future__ import annotations

import statistics
import threading
import time
from collections import deque
from collections.abc import Callable

from core.result import FrameResult

KEEP = 200         # samples kept per kind
KEEP_DRAWN = 64    # drawn generations remembered while their input stamp may still arrive


def change_kind(result: FrameResult) -> str:
    """What a result recomputed, as a latency class: G-SGP refit, N-SGP refit, cost only, frame, other."""
    ran = {stage for stage, fresh in result.recomputed.items() if fresh}
    if "occupancy" in ran:
        return "new frame"
    if "g_sgp" in ran:
        return "G-SGP refit"
    if "n_sgp" in ran:
        return "N-SGP refit"
    if ran <= {"plan"}:
        return "cost only"
    return "other"


class LatencyMeter:
    """Pairs input stamps with the generation they produced and the moment that generation was drawn.

    The two events come from different threads in either order (a fast result can be drawn before the call
    that scheduled it has returned), so whichever comes second completes the sample.
    """

    def __init__(self, on_sample: Callable[[str, float], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._inputs: dict[int, float] = {}                      # generation -> input time (perf_counter s)
        self._drawn: dict[int, tuple[float, str]] = {}           # generation -> (drawn time, kind)
        self._newest_drawn = 0
        self.samples: dict[str, deque[float]] = {}
        self.last: tuple[str, float] | None = None
        self.last_stamps: tuple[int, float, float] | None = None   # (generation, input s, drawn s) perf_counter
        self._on_sample = on_sample

    def input(self, generation: int, stamp: float) -> None:
        """A change that arrived at `stamp` (time.perf_counter()) was scheduled as `generation`."""
        with self._lock:
            if generation in self._drawn:
                drawn, kind = self._drawn.pop(generation)
                sample = self._record(kind, generation, stamp, drawn)
            elif generation < self._newest_drawn:
                return                                          # overtaken by a newer change: not measured
            else:
                self._inputs[generation] = min(stamp, self._inputs.get(generation, stamp))
                return
        self._notify(sample)

    def drawn(self, result: FrameResult, generation: int) -> None:
        """The result of `generation` has just been handed to the websocket."""
        now = time.perf_counter()
        kind = change_kind(result)
        sample = None
        with self._lock:
            self._newest_drawn = max(self._newest_drawn, generation)
            for gen in [g for g in self._inputs if g < generation]:
                del self._inputs[gen]                           # overtaken inputs
            if generation in self._inputs:
                sample = self._record(kind, generation, self._inputs.pop(generation), now)
            else:
                self._drawn[generation] = (now, kind)
                for gen in sorted(self._drawn)[:-KEEP_DRAWN]:
                    del self._drawn[gen]
        if sample is not None:
            self._notify(sample)

    def _record(self, kind: str, generation: int, stamp: float, drawn: float) -> tuple[str, float]:
        ms = (drawn - stamp) * 1e3
        self.samples.setdefault(kind, deque(maxlen=KEEP)).append(ms)
        self.last = (kind, ms)
        self.last_stamps = (generation, stamp, drawn)
        return kind, ms

    def _notify(self, sample: tuple[str, float]) -> None:
        if self._on_sample is not None:
            self._on_sample(*sample)

    def medians(self) -> dict[str, tuple[float, int]]:
        """{kind: (median ms, samples)}."""
        with self._lock:
            return {kind: (statistics.median(values), len(values)) for kind, values in self.samples.items() if values}
