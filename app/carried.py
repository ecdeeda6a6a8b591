"""The planner state each frame of a session starts from (the evidence-aware planner's memory and commitment)."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from core.config import Config, section_hash
from core.result import FrameResult

MAX_STATES = 64      # states kept, for the frames after the ones computed


class CarriedStates:
    """The planner state each frame starts from: the one the previous frame's result handed on, kept only while
    the parameters that made it are unchanged. A frame reached out of order (no state for it) starts afresh,
    so the evidence-aware memory holds the frames computed in order up to it; the reference keeps none."""

    def __init__(self) -> None:
        self._states: OrderedDict[int, Any] = OrderedDict()
        self._key = ""

    def clear(self) -> None:
        """Forget every state (a new source)."""
        self._states.clear()

    def _check(self, config: Config) -> None:
        key = section_hash(config, "evidence", "planner.mode")
        if key != self._key:
            self._states.clear()
            self._key = key

    def before(self, index: int, config: Config) -> Any:
        """The state frame `index` starts from under `config`, or None."""
        self._check(config)
        return self._states.get(index)

    def after(self, index: int, config: Config, result: FrameResult) -> None:
        """Keep what frame `index`'s result hands to frame index + 1."""
        self._check(config)
        if result.state is not None:
            self._states[index + 1] = result.state
            self._states.move_to_end(index + 1)
            while len(self._states) > MAX_STATES:
                self._states.popitem(last=False)
