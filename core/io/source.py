"""The contract every loader meets: a sized, randomly indexable sequence of Frames that describes itself."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from typing import Any

import numpy as np

from ..errors import FrameError, SourceError
from ..frame import Frame


class FrameIndexError(SourceError, IndexError):
    """A frame index outside the source (a user error that also ends `for` loops over the source)."""


class Source(ABC):
    """Frames from one place (a bag, a folder, a file). `len(src)`, `src[i]`, `src.stamps`, `src.describe()`."""

    kind: str = "source"

    def __init__(self, path: str) -> None:
        self.path = path
        self.closed = False

    @abstractmethod
    def __len__(self) -> int:
        """Number of frames."""

    @abstractmethod
    def _load(self, index: int) -> Frame:
        """Frame `index` (already checked to be in range)."""

    @property
    @abstractmethod
    def stamps(self) -> np.ndarray:
        """(len,) float64 stamps of the frames, s."""

    def describe(self) -> dict[str, Any]:
        """What was found: {"kind", "path", "frames", "streams", ...}; JSON-serialisable."""
        return {"kind": self.kind, "path": self.path, "frames": len(self), "streams": {}}

    def __getitem__(self, index: int) -> Frame:
        """Frame `index` (negative counts from the end)."""
        count = len(self)
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"frame index must be an int, not {type(index).__name__}")
        position = int(index) + count if index < 0 else int(index)
        if not 0 <= position < count:
            raise FrameIndexError(f"no frame {index}: the source has {count} frame(s)", path=self.path,
                                  frame=int(index))
        try:
            return self._load(position)
        except FrameError as exc:
            raise SourceError(str(exc), path=self.path, frame=position) from None
        except OSError as exc:
            raise unreadable(exc, self.path, frame=position) from None

    def __iter__(self) -> Iterator[Frame]:
        """Every frame, in order (one in memory at a time)."""
        for index in range(len(self)):
            yield self[index]

    def close(self) -> None:
        """Release open files (subclasses holding files extend this)."""
        self.closed = True

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FrameList(Source):
    """Frames held in memory (e.g. a simulated trial's, for the workbench session) as a source."""

    kind = "frames"

    def __init__(self, frames: list[Frame], name: str = "frames in memory") -> None:
        super().__init__(name)
        self.frames = list(frames)

    def __len__(self) -> int:
        """Number of frames."""
        return len(self.frames)

    def _load(self, index: int) -> Frame:
        return self.frames[index]

    @property
    def stamps(self) -> np.ndarray:
        """(len,) float64 stamps of the frames, s."""
        return np.array([f.stamp for f in self.frames], np.float64)


def unreadable(exc: OSError, path: str, *, frame: int | None = None) -> SourceError:
    """The SourceError for an OS error met while reading `path` (names the file the OS refused, if it says)."""
    why = exc.strerror or type(exc).__name__
    return SourceError(f"cannot read: {why}", path=str(exc.filename or path), frame=frame)


def stamp_summary(stamps: np.ndarray) -> dict[str, float | None]:
    """First/last stamp (s), duration (s) and mean rate (Hz) of a stamp sequence."""
    stamps = np.asarray(stamps, dtype=np.float64)
    if stamps.size == 0:
        return {"start_s": None, "end_s": None, "duration_s": 0.0, "rate_hz": None}
    duration = float(stamps.max() - stamps.min())
    rate = (stamps.size - 1) / duration if stamps.size > 1 and duration > 0 else None
    return {"start_s": float(stamps.min()), "end_s": float(stamps.max()), "duration_s": duration,
            "rate_hz": None if rate is None else round(rate, 3)}
