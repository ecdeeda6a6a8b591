"""Polling helper for tests that wait on a background worker or a server."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def until(condition: Callable[[], T], seconds: float = 60.0, poll_s: float = 0.02) -> T:
    """The first truthy value of condition(), polled every poll_s; AssertionError after `seconds`."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"condition not met in {seconds:g} s")
