"""The REST routes' shared state (the session, the encoded-result cache, the fit lock) and the health answer.

Its own module so that every route module reads it without importing app/rest/api.py, which adds them all.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field

from ..results_json import result_to_dict
from ..session import Session


class HealthOut(BaseModel):
    """Server and session state."""

    status: Literal["ok"] = "ok"
    generation: int = Field(description="changes made so far; results carry the generation they show")
    done_generation: int = Field(description="the newest generation whose run has finished")
    busy: bool
    error: str | None = Field(description="why the newest run failed, or null")
    source: str
    frame_index: int
    frames: int
    can_undo: bool
    can_redo: bool
    scene: bool = Field(description="the viser scene is served under /scene/")


class Api:
    """The routes' shared state: the session, the result cache, the fit lock."""

    def __init__(self, session: Session, *, data_dir: Path, upload_limit: int, scene: bool) -> None:
        self.session, self.data_dir, self.upload_limit, self.scene = session, data_dir, upload_limit, scene
        self._cache: tuple[object, bool, bytes] | None = None
        self._cache_lock = threading.Lock()
        self.fit_lock = threading.Lock()

    def result_bytes(self, result: object, surfaces: bool) -> bytes:
        """The JSON of `result`, encoded once per result object and flag (polling clients share it)."""
        with self._cache_lock:
            cached = self._cache
            if cached is not None and cached[0] is result and cached[1] == surfaces:
                return cached[2]
        blob = json.dumps(result_to_dict(result, surfaces=surfaces), allow_nan=False,  # type: ignore[arg-type]
                          separators=(",", ":")).encode()
        with self._cache_lock:
            self._cache = (result, surfaces, blob)
        return blob

    def health(self) -> HealthOut:
        """The server's and session's state now."""
        s = self.session
        update = s.wait(0, timeout=0)
        return HealthOut(generation=s.generation, done_generation=update.generation, busy=s.busy, error=s.error,
                         source=s.source_name, frame_index=s.frame_index, frames=s.num_frames,
                         can_undo=s.can_undo, can_redo=s.can_redo, scene=self.scene)
