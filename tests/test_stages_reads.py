"""Every parameter of the config model reruns exactly the stages that read it (and what is downstream).

For each leaf parameter, in each mode, the parameter is moved to another valid value and the pipeline rerun on
a frame it has cached: the stages it recomputes must be those whose READS cover the parameter, their
downstream, and the stages the new value newly needs (a mode or the D-SGP switched on), nothing else. The same
run from an empty cache must give the same result, so a stage reading a parameter its READS miss (served
stale from the cache) fails here too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from core.config import Config, ConfigError, ParamSpec, iter_params, with_changes
from core.modes import MODES, mode_named
from core.pipeline import DEPS, READS, STAGES, Pipeline
from core.result import FrameResult
from core.synthetic import make_frame

# Small inducing counts, coarse display grids and a two-step Adam fit keep the 180 parameters x 3 modes in seconds.
BASE = {"geometry.num_inducing": 16, "visual.n_num_inducing": 16, "visual.d_num_inducing": 16,
        "geometry.fit.iterations": 2, "geometry.fit.optimizer": "adam", "geometry.surface_grid.azimuth_step_rad": 0.2,
        "visual.grid.azimuth_step_rad": 0.04, "visual.grid.elevation_step_rad": 0.04}
NO_OTHER_VALUE = {"version": "one valid value", "engine.device": "cpu is the only device every machine has"}


@pytest.fixture(scope="module")
def small_frame():
    """The synthetic scene with a coarse LiDAR (1 deg azimuth) and a small camera image."""
    return make_frame(azimuth_step_deg=1.0, width=96, height=72)


def _inside(spec: ParamSpec, value: float) -> bool:
    low_ok = spec.ge is None or (value > spec.ge if spec.lower_open else value >= spec.ge)
    high_ok = spec.le is None or (value < spec.le if spec.upper_open else value <= spec.le)
    return low_ok and high_ok


def _candidates(spec: ParamSpec, value: Any) -> list[Any]:
    """Other valid values of the parameter, nearest first."""
    if spec.choices:
        return [c for c in spec.choices if c != value]
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, list):
        return [[*value, "mud"], value[:-1]]
    if isinstance(value, str):
        return [value + "_other"]
    step = spec.step or (abs(value) * 0.1 if value else 1e-3)
    if isinstance(value, int):
        step = max(1, round(step))
    found = [v for v in (value + step, value - step, value * 2, value / 2) if _inside(spec, v) and v != value]
    return [type(value)(v) for v in found]


def _changed(config: Config, spec: ParamSpec) -> Config | None:
    for candidate in _candidates(spec, spec.value):
        try:
            return with_changes(config, {spec.path: candidate})
        except ConfigError:
            continue
    return None


def _covers(reads: tuple[str, ...], path: str) -> bool:
    return any(path == r or path.startswith(r + ".") for r in reads)


def _expected(path: str, before: FrameResult, after: FrameResult) -> set[str]:
    """The stages the change must recompute: readers of `path`, stages not needed before, their downstream."""
    deps = {**DEPS, "plan": mode_named(after.mode_used).plan_deps}
    out: set[str] = set()
    for name in STAGES:          # each stage after its inputs
        if name in after.recomputed and (name not in before.recomputed or _covers(READS[name], path)
                                         or any(d in out for d in deps[name])):
            out.add(name)
    return out


def _outputs(r: FrameResult) -> list[Any]:
    """Every value of the result that a stage computes, flattened for comparison."""
    sel = r.selected
    out: list[Any] = [r.mode_used, r.v_th, r.free, r.occupancy.occupancy, r.g_gp.elbo, r.surface.mean,
                      r.surface.var, r.threshold_grid.var, r.lnp_grid.var, r.goal_xy, r.command, r.warnings,
                      (sel.kind, sel.index, sel.azimuth, sel.rho, sel.cost, sel.reason)]
    for lnps in (r.g_lnps, r.vg_lnps, r.v_lnps, r.lnps):
        out += [None] if lnps is None else [lnps.kind, lnps.azimuth, lnps.elevation, lnps.rho, lnps.c_g,
                                             lnps.cost, lnps.status, lnps.nav_score]
    out += [None if r.nav_image is None else r.nav_image.image, None if r.camera is None else r.camera.azimuth,
            r.nav_values, None if r.n_grid is None else r.n_grid.mean, None if r.n_gp is None else r.n_gp.elbo,
            None if r.d_grid is None else r.d_grid.mean, None if r.d_grid is None else r.d_grid.var]
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize("mode", list(MODES))
def test_each_parameter_reruns_exactly_its_readers(small_frame, mode):
    base = with_changes(Config(), {**BASE, "planner.mode": mode})
    warm = Pipeline(base)
    before = warm.run(small_frame)
    assert all(before.recomputed.values()) and before.mode_used == mode
    problems, checked = [], 0
    for spec in iter_params(base):
        if spec.path in NO_OTHER_VALUE:
            continue
        changed = _changed(base, spec)
        assert changed is not None, f"{spec.path}: no other valid value found; add it to NO_OTHER_VALUE"
        after = Pipeline(changed, cache=warm.cache.copy()).run(small_frame)
        rerun = {name for name, fresh in after.recomputed.items() if fresh}
        expected = _expected(spec.path, before, after)
        if rerun != expected:
            problems.append(f"{spec.path}: reran {sorted(rerun)}, its readers are {sorted(expected)}")
        fresh = Pipeline(changed).run(small_frame)
        differing = [i for i, (a, b) in enumerate(zip(_outputs(after), _outputs(fresh), strict=True))
                     if not _same(a, b)]
        if differing:
            problems.append(f"{spec.path}: the cached run differs from a fresh one (outputs {differing}): "
                            f"a stage reads it without declaring it")
        checked += 1
    assert checked == len(list(iter_params(base))) - len(NO_OTHER_VALUE)
    assert not problems, "\n".join(problems)


def test_the_check_sees_an_undeclared_read(small_frame, monkeypatch):
    """The fresh-run comparison catches a stage whose READS miss a parameter it uses (k_nav here)."""
    monkeypatch.setitem(READS, "plan", tuple(r for r in READS["plan"] if r != "planner") + (
        "planner.mode", "planner.k_dst", "planner.goal_x_m"))
    base = with_changes(Config(), {**BASE, "planner.mode": "VG"})
    warm = Pipeline(base)
    warm.run(small_frame)
    changed = with_changes(base, {"planner.k_nav": 0.9})
    cached = Pipeline(changed, cache=warm.cache.copy()).run(small_frame)
    assert not any(cached.recomputed.values())                   # k_nav undeclared: all served from the cache
    fresh = Pipeline(changed).run(small_frame)
    assert not _same(cached.vg_lnps.cost, fresh.vg_lnps.cost)    # and the comparison shows the stale cost
