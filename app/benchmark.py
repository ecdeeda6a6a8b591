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

Every report records the conditions it ran under (load average, usable cores, torch threads, OpenMP wait policy).
`loaded=True` measures everything a second time with one busy process spinning beside the benchmark (a user's
browser or simulator) and reports each loaded median and its ratio to the quiet one of the same run. `gpflow=PYTHON`
times GPflow's SGPR (the reference engine) on the same scan, inducing points and prediction points, in that
interpreter (benchmarks/gpflow_sgpr.py), and reports the speed-up and how far its predictions are from ours.
"""

from __future__ import annotations

import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core.config import Config, with_changes
from core.errors import VGNavError
from core.frame import Frame
from core.geometry import OccupancySurface, fit_g_sgp
from core.grids import grid_axes, grid_points
from core.pipeline import Pipeline
from core.presets import DEFAULT_PRESET, apply_preset
from core.sgp import SGPR
from core.threads import conditions, resolve_threads

MEASURES = ("g_sgp_fit_predict", "vg_frame", "g_frame", "cost_update")
GPFLOW_SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "gpflow_sgpr.py"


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


def _fit_g_sgp(frame: Frame, config: Config) -> tuple[SGPR, OccupancySurface]:
    """The frame's occupancy surface S_g and a G-SGP fitted on it as the config says (outside the pipeline)."""
    occ = Pipeline(config).run(frame).occupancy
    return fit_g_sgp(occ, config, tune=False), occ


def accuracy(frame: Frame, config: Config, *, noise_variance: float = 0.01) -> dict[str, float]:
    """Mean |predicted - measured| range (m) over the G-SGP training points, with the given noise variance."""
    gp, occ = _fit_g_sgp(frame, with_changes(config, {"geometry.kernel.noise_variance": noise_variance}))
    error = np.abs(gp.predict_mean(occ.inputs) - occ.occupancy)     # Omega = rho_g - r, so range error = Omega error
    return {"mean_abs_range_error_m": float(error.mean()), "p95_abs_range_error_m": float(np.percentile(error, 95)),
            "n": int(error.size), "num_inducing": int(gp.num_inducing_used)}


def default_frame() -> Frame:
    """The benchmark frame: the shipped sample's first frame if present, else the synthetic scene."""
    from core.io import open_source, sample_path
    from core.synthetic import make_frame

    if sample_path().exists():          # absent in a fresh checkout before samples/make_samples.py has run
        source = open_source("sample")
        if len(source) and source[0].has_camera:
            return source[0]
    return make_frame()


@contextmanager
def busy_neighbour() -> Iterator[subprocess.Popen]:
    """One other process spinning on a core for the duration of the block (what a browser or a sim does)."""
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


def _g_scan(frame: Frame, config: Config) -> tuple[SGPR, dict[str, np.ndarray]]:
    """Our fitted G-SGP of the frame and the scan it was fitted on, with its inducing and prediction points."""
    geo = config.geometry
    gp, occ = _fit_g_sgp(frame, config)
    xs = np.concatenate([grid_points(*grid_axes(g)) for g in (geo.surface_grid, geo.threshold_grid, geo.lnp_grid)])
    k = geo.kernel
    return gp, {"X": occ.inputs, "y": occ.occupancy, "Z": np.asarray(gp.inducing_points), "Xs": xs,
                "lengthscales": np.array([k.lengthscale_azimuth_rad, k.lengthscale_elevation_rad]),
                "variance": k.variance, "alpha": k.alpha, "white": k.white_variance, "noise": k.noise_variance}


def gpflow_compare(python: str, frame: Frame, config: Config, *, repeats: int = 10) -> dict[str, Any]:
    """GPflow SGPR build + predict_f (ms median) on our scan in `python`, and its largest differences from ours."""
    gp, scan = _g_scan(frame, config)
    mean, var = gp.predict(scan["Xs"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scan.npz"
        np.savez(path, **scan)
        try:
            out = subprocess.run([python, str(GPFLOW_SCRIPT), str(path), "--repeats", str(repeats),
                                  "--dtype", config.engine.dtype], capture_output=True, text=True, timeout=1800)
        except OSError as exc:
            raise VGNavError(f"--gpflow {python}: cannot run it ({exc.strerror}); "
                             f"bash scripts/install_gpflow.sh makes .venv-gpflow/bin/python") from None
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise VGNavError(f"--gpflow {python}: GPflow run failed: {last}")
    got = json.loads(out.stdout)
    return {"gpflow_sgpr_ms": got["gpflow_sgpr_ms"], "gpflow": got["gpflow"], "tensorflow": got["tensorflow"],
            "n": got["n"], "m": got["m"], "s": got["s"],
            "max_abs_mean_diff_m": float(np.max(np.abs(np.asarray(got["mean"]) - mean))),
            "max_abs_var_diff": float(np.max(np.abs(np.asarray(got["var"]) - var)))}


def run(*, repeats: int = 20, threads: int | None = None, device: str = "cpu", dtype: str = "float32",
        frame: Frame | None = None, loaded: bool = False, gpflow: str | None = None,
        preset: str | None = None) -> dict[str, Any]:
    """The whole benchmark as one dict: timings (ms medians), accuracy, conditions, and the machine it ran on.

    threads: torch threads (None: the config's engine.threads; 0: the cores this process may use). `loaded`:
    also every measure beside one busy process, with the loaded / quiet ratios. `gpflow`: a Python with GPflow,
    to time the reference engine on the same scan. `preset`: the procedure measured (None: the defaults, the
    reference preset)."""
    threads = resolve_threads(Config().engine.threads if threads is None else threads)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    try:
        return _measure(frame, threads=threads, repeats=repeats, device=device, dtype=dtype, loaded=loaded,
                        gpflow=gpflow, preset=preset)
    finally:
        torch.set_num_threads(before)


def _measure(frame: Frame | None, *, threads: int, repeats: int, device: str, dtype: str, loaded: bool,
             gpflow: str | None, preset: str | None) -> dict[str, Any]:
    frame = frame if frame is not None else default_frame()
    base = Config() if preset is None else apply_preset(Config(), preset)
    config = with_changes(base, {"engine.device": device, "engine.dtype": dtype, "engine.threads": threads})
    quiet_conditions = conditions()
    timings = bench_frame(frame, config, repeats=repeats)
    report = {**timings, "accuracy": accuracy(frame, config), "conditions": quiet_conditions,
              "machine": {"cpu": platform.processor() or platform.machine(), "threads": threads, "device": device,
                          "dtype": dtype, "torch": torch.__version__, "frame": frame.source or "synthetic",
                          "kernels": _kernels(), "preset": preset or DEFAULT_PRESET}}
    if loaded:
        with busy_neighbour():
            report["loaded_conditions"] = conditions()
            busy = bench_frame(frame, config, repeats=repeats)
        report["loaded"] = {k: busy[k] for k in MEASURES}
        report["loaded_ratio"] = {k: busy[k] / timings[k] for k in MEASURES}
    if gpflow:
        report["gpflow"] = cmp = gpflow_compare(gpflow, frame, config, repeats=max(3, repeats // 2))
        cmp["speedup"] = cmp["gpflow_sgpr_ms"] / timings["g_sgp_fit_predict"]
    return report


def _kernels() -> str:
    """Which CPU kernels the SGPs ran on, and how long the compiled ones took to load in this process."""
    from core.sgp import kernels_cpu

    module, seconds = kernels_cpu.get(), kernels_cpu.load_seconds()
    if module is None:
        return "torch blocks (numba not available)"
    import numba

    return f"compiled (numba {numba.__version__}, loaded in {seconds:.2f} s)"


def format_report(report: dict[str, Any]) -> str:
    """Human-readable table of a run() report."""
    cond = report["conditions"]
    lines = [f"engine benchmark ({report['machine']['device']}, {report['machine']['dtype']}, "
             f"{report['machine']['threads']} threads, torch {report['machine']['torch']}, "
             f"frame: {report['machine']['frame']}; preset {report['machine'].get('preset', DEFAULT_PRESET)}; "
             f"n_G = {report['n_g']}, n_visual = {report['n_visual']})",
             f"  conditions: load average {cond['load_average']}, usable cores {cond['usable_cores']} of "
             f"{cond['cpu_count']}, OpenMP wait policy {cond['omp_wait_policy']}; SGP kernels: "
             f"{report['machine'].get('kernels', '?')}",
             f"  {'measure':<24}{'median ms':>10}" + (f"{'loaded ms':>11}{'ratio':>7}" if "loaded" in report else "")
             + "   target"]
    targets = {"g_sgp_fit_predict": "<= 10", "vg_frame": "<= 25", "cost_update": "<= 2"}
    for key in MEASURES:
        busy = f"{report['loaded'][key]:>11.2f}{report['loaded_ratio'][key]:>7.2f}" if "loaded" in report else ""
        lines.append(f"  {key:<24}{report[key]:>10.2f}{busy}   {targets.get(key, '')}")
    if "loaded" in report:
        lines.append(f"  loaded: one busy process beside the benchmark (load average then "
                     f"{report['loaded_conditions']['load_average']}); target: every ratio <= 2.5")
    lines.append("  stages of a cold VG-Nav frame (G and visual chains side by side):")
    for name, ms in report["stages"].items():
        lines.append(f"    {name:<22}{ms:>10.2f}")
    acc = report["accuracy"]
    lines.append(f"  accuracy (noise 0.01, M = {acc['num_inducing']}, n = {acc['n']}): mean |range error| = "
                 f"{acc['mean_abs_range_error_m']:.3f} m (paper: 0.12 m), p95 = {acc['p95_abs_range_error_m']:.3f} m")
    if "gpflow" in report:
        g = report["gpflow"]
        lines.append(f"  GPflow {g['gpflow']} SGPR (TensorFlow {g['tensorflow']}) on the same scan (n = {g['n']}, "
                     f"M = {g['m']}, {g['s']} predictions): {g['gpflow_sgpr_ms']:.1f} ms -> ours is "
                     f"{g['speedup']:.1f}x faster (target >= 20); max |mean diff| {g['max_abs_mean_diff_m']:.2e} m, "
                     f"max |var diff| {g['max_abs_var_diff']:.2e}")
    return "\n".join(lines)


def flat_report(report: dict[str, Any]) -> dict[str, Any]:
    """A run() report as one flat JSON-ready object {measure: median_ms, "stage.NAME": ms, ..., conditions}."""
    flat: dict[str, Any] = {k: v for k, v in report.items() if isinstance(v, float)}
    flat.update({f"stage.{k}": v for k, v in report["stages"].items()})
    flat["accuracy_mean_abs_range_error_m"] = report["accuracy"]["mean_abs_range_error_m"]
    for part in ("loaded", "loaded_ratio"):
        flat.update({f"{part}.{k}": v for k, v in report.get(part, {}).items()})
    if "gpflow" in report:
        flat.update({f"gpflow.{k}": v for k, v in report["gpflow"].items()})
    flat["conditions"] = report["conditions"]
    if "loaded_conditions" in report:
        flat["loaded_conditions"] = report["loaded_conditions"]
    return flat


def compare_vg_frames(frame: Frame, configs: dict[str, Config], *, repeats: int = 20, warmup: int = 3
                      ) -> dict[str, Any]:
    """The VG-Nav frame time (ms medians) of each named config, measured alternately in one run (A B, B A, ...).

    Each measurement is a cold pipeline on `frame` (every stage recomputed); a config that carries a planner state
    (the evidence-aware memory) gets the state its own warm-up run of the frame handed on, so its memory is not
    empty. Returns {name: {"vg_frame": median, "spread": [p10, p90], "stages": {...}}, "ratios": {name: x first}}.
    """
    names = list(configs)
    vg = {name: with_changes(config, {"planner.mode": "VG"}) for name, config in configs.items()}
    states = {name: Pipeline(cfg).run(frame).state for name, cfg in vg.items()}
    totals: dict[str, list[float]] = {name: [] for name in names}
    stages: dict[str, dict[str, list[float]]] = {name: {} for name in names}
    for i in range(warmup + repeats):
        for name in (names if i % 2 == 0 else names[::-1]):
            pipeline = Pipeline(vg[name])
            start = time.perf_counter()
            result = pipeline.run(frame, state=states[name])
            ms = (time.perf_counter() - start) * 1e3
            if i >= warmup:
                totals[name].append(ms)
                for stage, value in result.timings.items():
                    stages[name].setdefault(stage, []).append(value)
    out: dict[str, Any] = {name: {"vg_frame": _median_ms(totals[name]),
                                  "spread": [float(np.percentile(totals[name], 10)),
                                             float(np.percentile(totals[name], 90))],
                                  "stages": {s: _median_ms(v) for s, v in stages[name].items()}} for name in names}
    out["ratios"] = {name: out[name]["vg_frame"] / out[names[0]]["vg_frame"] for name in names}
    return out
