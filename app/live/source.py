"""The frames a robot sent, as a session source: indices count up, the last few frames stay loadable."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Any

from core.errors import SourceError
from core.frame import Frame

KEEP_FRAMES = 8     # frames kept (the session shows the newest; a few back stay for the frame slider)


class RobotSource:
    """Live frames of one connection; `describe()` is the link's status (rate, drops, age, errors)."""

    kind = "live-robot"

    def __init__(self, url: str, describe: Callable[[], dict[str, Any]]) -> None:
        self.url = url
        self._describe = describe
        self._frames: deque[tuple[Frame, float]] = deque(maxlen=KEEP_FRAMES)
        self._offset = 0
        self._lock = threading.Lock()

    def append(self, frame: Frame, arrived: float) -> int:
        """Add a frame (`arrived`: perf_counter s of its LiDAR message); returns its index."""
        with self._lock:
            if len(self._frames) == self._frames.maxlen:
                self._offset += 1
            self._frames.append((frame, arrived))
            return self._offset + len(self._frames) - 1

    def __len__(self) -> int:
        with self._lock:
            return self._offset + len(self._frames)

    def _entry(self, index: int) -> tuple[Frame, float]:
        with self._lock:
            position = index - self._offset
            if not 0 <= position < len(self._frames):
                raise SourceError(f"live frame {index} is no longer kept (the last {len(self._frames)} are)",
                                  path=self.url, frame=index)
            return self._frames[position]

    def __getitem__(self, index: int) -> Frame:
        return self._entry(index)[0]

    def arrived(self, index: int) -> float | None:
        """perf_counter s at which frame `index`'s LiDAR message came, None when it is no longer kept."""
        try:
            return self._entry(index)[1]
        except SourceError:
            return None

    def describe(self) -> dict[str, Any]:
        """Kind, URL, frames so far and the link's live status."""
        return {"kind": self.kind, "path": self.url, "frames": len(self), **self._describe()}
