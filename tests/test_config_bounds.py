"""Every numeric parameter the frame pipeline reads, at each bound the config model declares, one at a time:
`Pipeline(config).run(frame)` returns a finite result or raises a VGNavError with a one-line message, never
an OverflowError, ZeroDivisionError, IndexError, ... The bounds are read from the model (`iter_params`), never
written here, so a range widened past what the engine runs fails this test. An open bound (gt / lt) is run at the
nearest float inside it.

A parameter that only matters in some setting is run in it (`SETTINGS`): the D-SGP's in V-Nav, the colour range
segmenter's with that segmenter, the ELBO fit's with fitting on, var_abs with the absolute threshold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import Config, ConfigError, iter_params, with_changes
from core.errors import VGNavError
from core.pipeline import Pipeline
from core.result import FrameResult
from core.synthetic import make_frame

SECTIONS = ("geometry", "visual", "planner", "motion", "engine")
"""The config sections the frame pipeline reads (sensors, display, sim and ros do not reach it)."""

SETTINGS: dict[str, dict[str, object]] = {   # path prefix -> the other values that make the parameter matter
    "visual.d_": {"planner.mode": "V"},
    "visual.rho_": {"planner.mode": "V"},
    "geometry.fit.": {"geometry.fit_every_frame": True, "geometry.fit.optimizer": "adam"},
    "geometry.fit.iterations": {"geometry.num_inducing": 16},   # 5,000 Adam steps: on a small model (CI time)
    "geometry.var_abs": {"geometry.var_threshold_mode": "absolute"},
    "visual.segmenter.min_red": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.max_red": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.min_green": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.max_green": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.min_blue": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.max_blue": {"visual.segmenter.method": "rgb_range"},
    "visual.segmenter.min_hue": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.max_hue": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.min_saturation": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.max_saturation": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.min_value": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.max_value": {"visual.segmenter.method": "hsv_range"},
    "visual.segmenter.close_px": {"visual.segmenter.method": "rgb_range"},
}
SLOW = {  # (path, bound) taking seconds each on 2 cores: run with -m slow
    ("geometry.fit.iterations", "upper"),        # 5,000 Adam steps on the ELBO (M = 16)
}


def _inside(bound: float, is_open: bool, towards: float, integer: bool) -> float | int:
    """The bound itself, or for an open bound the nearest value inside it."""
    if not is_open:
        return int(bound) if integer else float(bound)
    return int(bound) + (1 if towards > bound else -1) if integer else math.nextafter(bound, towards)


def _cases() -> list:
    cases = []
    for spec in iter_params(Config()):
        if spec.section not in SECTIONS or spec.annotation not in (int, float):
            continue
        integer = spec.annotation is int
        for side, bound, is_open, towards in (("lower", spec.ge, spec.lower_open, math.inf),
                                              ("upper", spec.le, spec.upper_open, -math.inf)):
            if bound is None:
                continue
            value = _inside(bound, is_open, towards, integer)
            marks = [pytest.mark.slow] if (spec.path, side) in SLOW else []
            cases.append(pytest.param(spec.path, value, marks=marks, id=f"{spec.path}={value!r}"))
    return cases


CASES = _cases()


@pytest.fixture(scope="module")
def frame():
    """A small synthetic frame (LiDAR every 2 deg, a 40 x 30 camera) with a goal."""
    return make_frame(width=40, height=30, azimuth_step_deg=2.0)


@pytest.fixture(scope="module")
def pipeline():
    """One pipeline for the module: its stage cache reruns only what a parameter reaches (as in the workbench)."""
    return Pipeline(Config())


def _changes(path: str, value: float) -> dict[str, object]:
    changes: dict[str, object] = {}
    for prefix, setting in SETTINGS.items():
        if path.startswith(prefix):
            changes.update(setting)
    return {**changes, path: value}


def _assert_finite(result: FrameResult) -> None:
    assert math.isfinite(result.command.v) and math.isfinite(result.command.w), result.command
    assert math.isfinite(result.v_th), result.v_th
    for name in ("surface", "threshold_grid", "lnp_grid", "n_grid", "d_grid"):
        grid = getattr(result, name)
        if grid is not None:
            assert np.isfinite(grid.mean).all(), f"{name}: non-finite mean"
            assert grid.var is None or np.isfinite(grid.var).all(), f"{name}: non-finite variance"
    for gp in (result.g_gp, result.n_gp, result.d_gp):
        assert gp is None or not math.isnan(gp.elbo), "ELBO is NaN"
    chosen = result.selected
    if chosen is not None and chosen.kind in ("lnp", "goal"):
        assert math.isfinite(chosen.cost) and np.isfinite(chosen.xyz_world).all(), chosen


def test_every_pipeline_section_has_bounded_numeric_parameters() -> None:
    """The walk finds the parameters (a refactor of the model that hid them would make this file vacuous)."""
    paths = {case.values[0] for case in CASES}
    assert {"geometry.rho_g_m", "geometry.kernel.alpha", "visual.grid.azimuth_step_rad", "planner.k_nav",
            "motion.k_a", "engine.jitter"} <= paths
    assert len(CASES) > 150


@pytest.mark.parametrize(("path", "value"), CASES)
def test_the_pipeline_runs_at_each_bound(frame, pipeline: Pipeline, path: str, value: float) -> None:
    try:
        config = with_changes(Config(), _changes(path, value))
    except ConfigError as exc:                  # refused by a rule across fields (e.g. min <= max): named
        assert path.rsplit(".", 1)[-1] in str(exc) and "\n" not in str(exc), exc
        return
    try:
        result = pipeline.run(frame, config)
    except VGNavError as exc:                   # the engine declines with a user error: one clear line
        message = str(exc)
        assert message and "\n" not in message and len(message) < 400, message
        return
    _assert_finite(result)


def test_the_default_run_is_unchanged_by_the_bounds_runs(frame, pipeline: Pipeline) -> None:
    """After all bound runs the shared pipeline still gives what a fresh one gives on the defaults."""
    again, fresh = pipeline.run(frame, Config()), Pipeline(Config()).run(frame)
    assert again.command == fresh.command and again.v_th == fresh.v_th
