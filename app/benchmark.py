"""Engine benchmark: per-stage medians over repeated runs, and the G-SGP accuracy readout.

Measures, on one 16-beam frame (VLP-16 at 0.2 deg azimuth step, 320 x 240 RGB-D):
  g_sgp_fit_predict  the G-SGP fit + prediction on the display, threshold and LNP grids (stages g_sgp + g_predict
                     of a cold G-Nav frame, so with all the threads asked for)
  vg_frame           a full VG-Nav frame from a cold cache (every stage recomputed; the G-SGP and N-SGP fit side
                     by side, one thread each)
  g_frame            a full G-Nav frame from a cold cache
  cost_update        a cost-only update (k_nav changed): the planner stage alone
plus the median of each stage of the cold VG-Nav frame, and the accuracy readout: with noise variance 0.01 and
M = 400, the mean |predicted range - measured range| over the G-SGP's training points.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np
import torch

from core.config import Config, with_changes
from core.frame import Frame
from core.pipeline import Pipeline
from core.sgp import SGPR


def _median_ms(samples: list[float]) -> float:
    return float(statistics.median(samples))


def bench_frame(frame: Frame, config: Config, *, repeats: int = 20, warmup: int = 3) -> dict[str, Any]:
    """Per-stage and whole-frame medians (ms) for `frame` under `config` on this machine."""
    vg = with_changes(config, {"planner.mode": "VG"})
    g = with_changes(config, {"planner.mode": "G"})
    stage_samples: dict[str, list[float]] = {}
    vg_total, g_total, gsgp, cost = [], [], [], []
    for i in range(warmup + repeats):
        pipeline = Pipeline(vg)
        start = time.perf_counter()
        result = pipeline.run(frame)
        vg_ms = (time.perf_counter() - start) * 1e3
        assert abs(result.wall_ms - vg_ms) < 5.0
        k_nav = 0.6 if i % 2 else 0.7
        start = time.perf_counter()
        pipeline.run(frame, with_changes(vg, {"planner.k_nav": k_nav}))
        cost_ms = (time.perf_counter() - start) * 1e3
        start = time.perf_counter()
        g_result = Pipeline(g).run(frame)
        g_ms = (time.perf_counter() - start) * 1e3
        if i < warmup:
            continue
        vg_total.append(vg_ms)
        cost.append(cost_ms)
        g_total.append(g_ms)
        gsgp.append(g_result.timings["g_sgp"] + g_result.timings["g_predict"])   # alone, with all threads
        for name, ms in result.timings.items():
            stage_samples.setdefault(name, []).append(ms)
    return {
        "g_sgp_fit_predict": _median_ms(gsgp),
        "vg_frame": _median_ms(vg_total),
        "g_frame": _median_ms(g_total),
        "cost_update": _median_ms(cost),
        "stages": {name: _median_ms(v) for name, v in stage_samples.items()},
        "n_g": int(result.occupancy.occupancy.size),
        "n_visual": int(result.camera.azimuth.size) if result.camera is not None else 0,
        "spread_vg_frame": [float(np.percentile(vg_total, 10)), float(np.percentile(vg_total, 90))],
    }


def accuracy(frame: Frame, config: Config, *, noise_variance: float = 0.01) -> dict[str, float]:
    """Mean |predicted - measured| range (m) over the G-SGP training points, with the given noise variance."""
    cfg = with_changes(config, {"geometry.kernel.noise_variance": noise_variance})
    occ = Pipeline(cfg).run(frame).occupancy
    geo, engine = cfg.geometry, cfg.engine
    gp = SGPR.from_params(geo.kernel, num_inducing=geo.num_inducing, inducing=geo.inducing, device=engine.device,
                          dtype=getattr(torch, engine.dtype), jitter=engine.jitter).fit(occ.inputs, occ.occupancy)
    error = np.abs(gp.predict_mean(occ.inputs) - occ.occupancy)     # Omega = rho_g - r, so range error = Omega error
    return {"mean_abs_range_error_m": float(error.mean()), "p95_abs_range_error_m": float(np.percentile(error, 95)),
            "n": int(error.size), "num_inducing": int(gp.num_inducing_used)}


def default_frame() -> Frame:
    """The benchmark frame: the shipped sample's first frame if present, else the synthetic scene."""
    try:
        from core.io import open_source
        source = open_source("sample")
        if len(source) and source[0].has_camera:
            return source[0]
    except Exception:   # no sample shipped (fresh checkout before samples exist): fall back to synthetic
        pass
    from core.synthetic import make_frame
    return make_frame()


def run(*, repeats: int = 20, threads: int = 2, device: str = "cpu", dtype: str = "float32",
        frame: Frame | None = None) -> dict[str, Any]:
    """The whole benchmark as one dict: timings (ms medians), accuracy, and the machine it ran on."""
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    frame = frame if frame is not None else default_frame()
    config = with_changes(Config(), {"engine.device": device, "engine.dtype": dtype, "engine.threads": threads})
    timings = bench_frame(frame, config, repeats=repeats)
    return {**timings, "accuracy": accuracy(frame, config),
            "machine": {"cpu": platform.processor() or platform.machine(), "threads": threads, "device": device,
                        "dtype": dtype, "torch": torch.__version__, "frame": frame.source or "synthetic"}}


def format_report(report: dict[str, Any]) -> str:
    """Human-readable table of a run() report."""
    lines = [f"engine benchmark ({report['machine']['device']}, {report['machine']['dtype']}, "
             f"{report['machine']['threads']} threads, torch {report['machine']['torch']}, "
             f"frame: {report['machine']['frame']}; n_G = {report['n_g']}, n_visual = {report['n_visual']})",
             f"  {'measure':<24}{'median ms':>10}   target"]
    targets = {"g_sgp_fit_predict": "<= 15", "vg_frame": "<= 40", "cost_update": "<= 2"}
    for key in ("g_sgp_fit_predict", "vg_frame", "g_frame", "cost_update"):
        lines.append(f"  {key:<24}{report[key]:>10.2f}   {targets.get(key, '')}")
    lines.append("  stages of a cold VG-Nav frame (G and visual chains side by side):")
    for name, ms in report["stages"].items():
        lines.append(f"    {name:<22}{ms:>10.2f}")
    acc = report["accuracy"]
    lines.append(f"  accuracy (noise 0.01, M = {acc['num_inducing']}, n = {acc['n']}): mean |range error| = "
                 f"{acc['mean_abs_range_error_m']:.3f} m (paper: 0.12 m), p95 = {acc['p95_abs_range_error_m']:.3f} m")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: `python benchmarks/bench_engine.py [--repeats N] [--threads T] [--json]`."""
    from app.commands.bench_cmd import add_arguments

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return execute(parser.parse_args(argv))


def execute(args: argparse.Namespace) -> int:
    """Run the benchmark from parsed arguments and print the report."""
    report = run(repeats=args.repeats, threads=args.threads, device=args.device, dtype=args.dtype)
    if args.json:
        flat = {k: v for k, v in report.items() if isinstance(v, float)}
        flat.update({f"stage.{k}": v for k, v in report["stages"].items()})
        flat["accuracy_mean_abs_range_error_m"] = report["accuracy"]["mean_abs_range_error_m"]
        print(json.dumps(flat))
    else:
        print(format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
