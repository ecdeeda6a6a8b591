"""N-SGP paths against the float64 dense reference: navigable grid cells, strip scores and VG verdicts, per plan.

Runs the traced trials (VG, the given world, trials 0..K-1 as `vgnav sim` numbers them) and the shipped sample's
frames; at every plan it refits the N-SGP on the plan's own camera cloud and navigability values with each path
and judges the plan's own G-LNPs with it:

    reference   float64, every pair kept, the dense factorisation, torch's blocks (the oracle)
    default     the config's path (the engine's float type, compiled kernels where they load)
    torch       the same model on torch's block loop (the path before the compiled kernels)

and prints, per path: plans, max |mean - reference| (of 0..255), grid cells whose navigable flag differs, strip
scores that differ, and VG-LNP verdicts (navigable or not) that differ; with --json one object.

    python benchmarks/nsgp_accuracy.py --world WORLD --trials 3 [--set PATH=VALUE ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # this checkout's core, not an installed one

from core import visual
from core.config import Config, with_changes
from core.grids import GridPrediction, grid_points
from core.sgp import SGPR, banded

PATHS = ("default", "torch")


def _fit(result: Any, cfg: Config, path: str) -> np.ndarray:
    """The N-SGP grid mean (rows, cols) of one plan's camera data by one path."""
    vis = cfg.visual
    k = vis.n_kernel
    x = getattr(result.camera, "n_inputs", None)       # the N-SGP's inputs (camera-link angles where so set)
    x = np.stack([result.camera.azimuth, result.camera.elevation], axis=1) if x is None else x
    axes = (result.n_grid.azimuth, result.n_grid.elevation)      # the plan's own grid
    options = {"noise_variance": k.noise_variance, "white_variance": k.white_variance,
               "num_inducing": vis.n_num_inducing, "inducing": vis.n_inducing, "jitter": cfg.engine.jitter}
    from core.sgp import RQKernel

    kernel = RQKernel((k.lengthscale_azimuth_rad, k.lengthscale_elevation_rad), k.variance, k.alpha)
    if path == "reference":
        saved, banded.BAND_FRACTION = banded.BAND_FRACTION, 0.0
        try:
            gp = SGPR(kernel, dtype="float64", truncation=0.0, compiled=False, **options).fit(x, result.nav_values)
        finally:
            banded.BAND_FRACTION = saved
    else:
        gp = SGPR(kernel, dtype=cfg.engine.dtype, compiled=False if path == "torch" else None,
                  **options).fit(x, result.nav_values)
    return gp.predict_mean(grid_points(*axes)).reshape(axes[1].size, axes[0].size)


def _judge(result: Any, cfg: Config, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(strip scores, verdicts) of the plan's G-LNPs on an N-SGP grid mean: the strips the plan used, and its
    cost case (navigable / non-navigable / outside-fov / undecided) where the engine records one."""
    grid = GridPrediction(result.n_grid.azimuth, result.n_grid.elevation, mean, None)
    lnps, judged = result.g_lnps, result.vg_lnps
    columns = getattr(judged, "strip_columns", None)
    if columns is None:
        score = visual.strip_navigability(lnps.azimuth, grid, cfg.visual.nav_threshold,
                                          cfg.geometry.lnp_grid.azimuth_step_rad)
        return score, visual.judge_lnps(lnps, nav_score=score, params=cfg.visual, point_test=False).navigable
    score = visual.strip_scores(columns, grid, cfg.visual.nav_threshold)
    again = visual.judge_lnps(lnps, nav_score=score, params=cfg.visual, point_test=False, columns=columns)
    return score, again.costed_as


def compare(results: list[tuple[Any, Config]]) -> dict[str, dict[str, float]]:
    """Per path: the largest mean difference and the counts of differing cells, scores and verdicts."""
    out = {p: {"plans": 0, "max_abs_mean": 0.0, "cells": 0, "cells_total": 0, "scores": 0, "verdicts": 0,
               "lnps": 0, "fit_ms": 0.0} for p in PATHS}
    for result, cfg in results:
        ref = _fit(result, cfg, "reference")
        ref_score, ref_verdict = _judge(result, cfg, ref)
        threshold = cfg.visual.nav_threshold
        for path in PATHS:
            started = time.perf_counter()
            mean = _fit(result, cfg, path)
            row = out[path]
            row["fit_ms"] += (time.perf_counter() - started) * 1e3
            score, verdict = _judge(result, cfg, mean)
            row["plans"] += 1
            row["max_abs_mean"] = max(row["max_abs_mean"], float(np.abs(mean - ref).max()))
            row["cells"] += int(((mean > threshold) != (ref > threshold)).sum())
            row["cells_total"] += mean.size
            row["scores"] += int((~np.isclose(score, ref_score, rtol=0, atol=1e-9, equal_nan=True)).sum())
            row["verdicts"] += int((verdict != ref_verdict).sum())
            row["lnps"] += len(verdict)
    for row in out.values():
        row["fit_ms"] /= max(1, row["plans"])
    return out


def _trial_results(world_path: str | None, trials: int, config: Config) -> list[tuple[Any, Config]]:
    from core.sim.trials import run_trial, trial_specs
    from core.sim.world import load_world

    world = load_world(world_path, warn=lambda line: None)
    specs = trial_specs(world, mode="VG", scenario="paper_hsg", trials=trials, seed=config.sim.seed)
    kept: list[tuple[Any, Config]] = []
    for spec in specs:
        run_trial(spec, world, config, on_result=lambda i, r: kept.append((r, r.config)))
    return kept


def _sample_results(config: Config) -> list[tuple[Any, Config]]:
    from core.io import open_source
    from core.pipeline import Pipeline

    source = open_source("sample")
    cfg = with_changes(config, {"planner.mode": "VG"})
    return [(Pipeline(cfg).run(source[i]), cfg) for i in range(len(source)) if source[i].has_camera]


def main() -> None:
    """Run the trials and the sample, print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", help="world file (default: the shipped grass-mud world)")
    parser.add_argument("--trials", type=int, default=3, help="traced VG trials (default 3)")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="config change")
    parser.add_argument("--json", action="store_true", help="one JSON object")
    args = parser.parse_args()
    changes = {}
    for item in args.set:
        path, _, value = item.partition("=")
        changes[path] = yaml.safe_load(value)
    config = with_changes(Config(), changes) if changes else Config()
    report = {"sample": compare(_sample_results(config)),
              "trials": compare(_trial_results(args.world, args.trials, config))}
    if args.json:
        print(json.dumps(report))
        return
    for where, rows in report.items():
        for path, row in rows.items():
            print(f"{where:7s} {path:8s} plans {row['plans']:4d}  max |mean - ref| {row['max_abs_mean']:.3g} (of 255)  "
                  f"cells {row['cells']}/{row['cells_total']}  strip scores {row['scores']}  verdicts "
                  f"{row['verdicts']}/{row['lnps']}  fit {row['fit_ms']:.1f} ms")


if __name__ == "__main__":
    main()
