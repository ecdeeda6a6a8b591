"""Shared fixtures: synthetic frames and the grass-mud world are built once per session (seconds each)."""

from __future__ import annotations

# isort: off
import app  # noqa: F401  (before torch loads: OpenMP threads then wait passively, as in `vgnav`; core/threads.py)
import pytest
import torch
# isort: on

from core.synthetic import Scene, make_frame

torch.set_num_threads(2)


@pytest.fixture(scope="session")
def _state_home(tmp_path_factory):
    return tmp_path_factory.mktemp("xdg-state")


@pytest.fixture(autouse=True)
def _own_state_home(_state_home, monkeypatch):
    """No test reads or writes the user's own workbench state (`vgnav run`, `sim` and `export` read the saved
    config there): XDG_STATE_HOME is a folder of this test run; a test may set its own."""
    monkeypatch.setenv("XDG_STATE_HOME", str(_state_home))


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


@pytest.fixture(scope="session")
def world():
    """The grass-mud world of samples/worlds."""
    from core.sim.world import load_world

    return load_world()


@pytest.fixture(scope="session")
def sim_config():
    """The default config with a coarser terrain mesh: quick to build; for simulator checks on flat ground."""
    from core.config import Config, with_changes

    return with_changes(Config(), {"sim.terrain_min_cell_m": 0.125, "sim.terrain_slope_tol_deg": 2.0})
