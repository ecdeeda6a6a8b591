"""A tiny progress line on stderr for long passes (bag indexing); silent when disabled."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """`label: 42% (420/1000 messages)`, redrawn at most 5 times a second on a terminal, once at the end otherwise."""

    def __init__(self, total: int, label: str, *, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.total, self.label, self.done = max(int(total), 0), label, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.interactive = enabled and self.stream.isatty()
        self._last = 0.0

    def _line(self) -> str:
        percent = 100 * self.done // self.total if self.total else 100
        return f"{self.label}: {percent:3d}% ({self.done}/{self.total} messages)"

    def update(self, count: int = 1) -> None:
        """Count `count` more items done."""
        self.done += count
        now = time.monotonic()
        if self.interactive and now - self._last >= 0.2:
            self._last = now
            self.stream.write("\r" + self._line())
            self.stream.flush()

    def close(self) -> None:
        """Finish the line."""
        if self.enabled:
            self.stream.write(("\r" if self.interactive else "") + self._line() + "\n")
            self.stream.flush()
