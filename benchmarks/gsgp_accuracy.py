"""G-SGP paths against the float64 dense reference: relative error, V_th and the G-LNPs, per plan.

Runs the traced VG trials (the given world, trials 0..K-1 as `vgnav sim` numbers them) and the shipped sample's
frames (benchmarks/nsgp_accuracy.py's runners); at every plan it refits the G-SGP on the plan's own occupancy
surface with each path, predicts on the surface, threshold and LNP grids, and finds the plan's G-LNPs with it:

    reference   float64, every pair kept, the dense factorisation (the oracle; its sums by the compiled kernels,
                within 1e-12 of torch's float64 blocks, tests/test_sgp_compiled.py: ten times faster at n 18k)
    default     the engine's path (its float type, geometry.truncation for float32, compiled kernels where they load)
    candidate   the same with --truncation (kernel values below it, times s2, taken as zero)

and prints, per path: plans, the largest relative error of the mean and of the variance against the reference
(|d| / max |reference|, the oracle tests' measure), the largest relative V_th difference, grid cells whose free flag
differs,
and plans whose G-LNPs (azimuth, elevation, range) differ; with --json one object.

    python benchmarks/gsgp_accuracy.py --world WORLD --trials 3 [--truncation 1e-6] [--set PATH=VALUE ...] [--json]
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

from nsgp_accuracy import _sample_results, _trial_results

from core import geometry
from core.config import Config, with_changes
from core.grids import grid_axes, grid_points, split_predictions
from core.sgp import SGPR, RQKernel, banded


def _fit(result: Any, cfg: Config, path: str, truncation: float) -> tuple[np.ndarray, np.ndarray, list]:
    """(mean, var) on the three grids stacked, and the GridPredictions, of one plan's G-SGP by one path."""
    geo, occ = cfg.geometry, result.occupancy
    k = geo.kernel
    kernel = RQKernel((k.lengthscale_azimuth_rad, k.lengthscale_elevation_rad), k.variance, k.alpha)
    options = {"noise_variance": k.noise_variance, "white_variance": k.white_variance,
               "num_inducing": geo.num_inducing, "inducing": geo.inducing, "jitter": cfg.engine.jitter}
    z = np.asarray(result.g_gp.inducing_points)           # the plan's own inducing points, for every path
    if path == "reference":
        saved, banded.BAND_FRACTION = banded.BAND_FRACTION, 0.0
        try:
            gp = SGPR(kernel, dtype="float64", truncation=0.0, **options).fit(
                occ.inputs, occ.occupancy, z)
        finally:
            banded.BAND_FRACTION = saved
    else:
        engine = geo.truncation if cfg.engine.dtype == "float32" else None
        gp = SGPR(kernel, dtype=cfg.engine.dtype, truncation=truncation if path == "candidate" else engine,
                  **options).fit(occ.inputs, occ.occupancy, z)
    axes = [grid_axes(g) for g in (geo.surface_grid, geo.threshold_grid, geo.lnp_grid)]
    mean, var = gp.predict(np.concatenate([grid_points(*a) for a in axes]))
    return np.asarray(mean, np.float64), np.asarray(var, np.float64), split_predictions(axes, mean, var)


def _lnps(result: Any, cfg: Config, grids: list) -> tuple[float, np.ndarray, np.ndarray]:
    """(V_th, free mask, G-LNPs as rows (azimuth, elevation, rho)) from one path's grids."""
    v_th = geometry.variance_threshold(grids[1], cfg.geometry)
    lnps, free, _ = geometry.find_g_lnps(grids[2], v_th, cfg.geometry, result.frame.T_world_lidar)
    return v_th, free, np.stack([lnps.azimuth, lnps.elevation, lnps.rho], axis=1)


def compare(results: list[tuple[Any, Config]], truncation: float) -> dict[str, dict[str, float]]:
    """Per path: the largest relative errors and the counts of differing V_th, free cells and LNP sets."""
    paths = ("default", "candidate")
    out = {p: {"plans": 0, "rel_mean": 0.0, "rel_var": 0.0, "max_abs_mean_m": 0.0, "v_th": 0.0, "cells": 0,
               "cells_total": 0, "lnp_plans": 0, "lnps": 0, "fit_ms": 0.0} for p in paths}
    for result, cfg in results:
        ref_mean, ref_var, ref_grids = _fit(result, cfg, "reference", truncation)
        ref_vth, ref_free, ref_lnps = _lnps(result, cfg, ref_grids)
        for path in paths:
            started = time.perf_counter()
            mean, var, grids = _fit(result, cfg, path, truncation)
            row = out[path]
            row["fit_ms"] += (time.perf_counter() - started) * 1e3
            v_th, free, lnps = _lnps(result, cfg, grids)
            row["plans"] += 1
            row["rel_mean"] = max(row["rel_mean"], float(np.abs(mean - ref_mean).max() / np.abs(ref_mean).max()))
            row["rel_var"] = max(row["rel_var"], float(np.abs(var - ref_var).max() / np.abs(ref_var).max()))
            row["max_abs_mean_m"] = max(row["max_abs_mean_m"], float(np.abs(mean - ref_mean).max()))
            row["v_th"] = max(row["v_th"], abs(v_th - ref_vth) / abs(ref_vth))
            row["cells"] += int((free != ref_free).sum())
            row["cells_total"] += free.size
            same = lnps.shape == ref_lnps.shape and np.allclose(lnps, ref_lnps, rtol=0, atol=1e-9)
            row["lnp_plans"] += int(not same)
            row["lnps"] += len(ref_lnps)
    for row in out.values():
        row["fit_ms"] /= max(1, row["plans"])
    return out


def main() -> None:
    """Run the trials and the sample, print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", help="world file (default: the shipped grass-mud world)")
    parser.add_argument("--trials", type=int, default=3, help="traced VG trials (default 3)")
    parser.add_argument("--truncation", type=float, default=1e-6, help="the candidate path's truncation")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="config change")
    parser.add_argument("--json", action="store_true", help="one JSON object")
    args = parser.parse_args()
    changes = {path: yaml.safe_load(value) for path, _, value in (item.partition("=") for item in args.set)}
    config = with_changes(Config(), changes) if changes else Config()
    report = {"sample": compare(_sample_results(config), args.truncation),
              "trials": compare(_trial_results(args.world, args.trials, config), args.truncation)}
    if args.json:
        print(json.dumps(report))
        return
    for where, rows in report.items():
        for path, row in rows.items():
            print(f"{where:7s} {path:9s} plans {row['plans']:4d}  rel error mean {row['rel_mean']:.2e} var "
                  f"{row['rel_var']:.2e} (max |mean - ref| {row['max_abs_mean_m']:.2e} m)  V_th {row['v_th']:.1e}  "
                  f"free cells {row['cells']}/{row['cells_total']}  plans with other G-LNPs {row['lnp_plans']} "
                  f"({row['lnps']} LNPs)  fit {row['fit_ms']:.1f} ms")


if __name__ == "__main__":
    main()
