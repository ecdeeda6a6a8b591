"""Shared fixtures: synthetic frames are ray-cast once per session (they take a second or two each)."""

from __future__ import annotations

import pytest
import torch

from core.synthetic import Scene, make_frame

torch.set_num_threads(2)


@pytest.fixture(autouse=True)
def _restore_subnormals():
    """The engine turns on flush-to-zero (per thread) for float32 speed; give the next test a normal FPU."""
    yield
    torch.set_flush_denormal(False)


@pytest.fixture(scope="session")
def frame():
    """The default synthetic frame: flat ahead with mud, wall right, slope left, ditch behind."""
    return make_frame()


@pytest.fixture(scope="session")
def frame_no_mud():
    """The same scene without the mud strip: all ground is grass."""
    return make_frame(Scene(mud_ahead=False))
