"""Typed errors for user-facing problems: bad input, bad parameters, unreadable sources.

Every error here is a *user* error: the CLI prints its message on one line and exits with status 2,
the GUI and the API show it and keep the last good state. Programming errors stay ordinary exceptions.
"""

from __future__ import annotations


class VGNavError(Exception):
    """Base class of every user-facing error of the workbench."""


class ConfigError(VGNavError):
    """A parameter or configuration file is invalid (names the field and the allowed range)."""


class FrameError(VGNavError):
    """A sensor frame is unusable: wrong shapes, missing data, NaN-only clouds, size mismatches."""


class EngineError(VGNavError):
    """The engine cannot produce a result for this frame with these parameters."""


class SourceError(VGNavError):
    """A file, bag or folder cannot be read; the message names the file, topic and frame."""

    def __init__(self, message: str, *, path: str | None = None, topic: str | None = None,
                 frame: int | None = None) -> None:
        where = ", ".join(
            part for part in (
                f"file {path}" if path else "",
                f"topic {topic}" if topic else "",
                f"frame {frame}" if frame is not None else "",
            ) if part
        )
        super().__init__(f"{where}: {message}" if where else message)
        self.path, self.topic, self.frame = path, topic, frame
