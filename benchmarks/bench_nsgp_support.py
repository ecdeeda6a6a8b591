"""Which marks the N-SGP grid cells without camera data better: the N-SGP's own variance or the data's angular
support (the angle to the nearest camera point, `core.visual.camera_support`: of the points before the stride, as
the engine takes it, or of the N-SGP's strided inputs)? And what the variance costs.

The truth per grid cell: whether any camera point of the whole valid cloud (the range filter at full image size, no
stride) falls inside the cell's box (a +- step / 2, b +- step / 2), in the N-SGP's angles (visual.angle_frame).
Each measure is scored by its ROC AUC and its best balanced accuracy over thresholds, pooled over every frame of
each source; the errors of visual.support_radius_rad are printed beside. Timings: the N-SGP's predict on the grid
with and without the variance, on a fresh fit each time (the variance's M x M matrix is built on its first call,
as in a run), medians of A B B A per frame.

    python benchmarks/bench_nsgp_support.py                                   # the shipped sample
    python benchmarks/bench_nsgp_support.py --source sample --source frames/  # also a frame folder
    python benchmarks/bench_nsgp_support.py --record-world ../shared/worlds/grass_mud/gazebo/postoffice_with_mud12.world
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import rankdata

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))            # this checkout's engine, not an installed one

from core import geometry, visual  # noqa: E402
from core.config import Config, with_changes  # noqa: E402
from core.grids import grid_axes, grid_points  # noqa: E402

MEASURES = {"distance": "support (rad to the nearest point)", "strided": "support of the strided inputs (rad)",
            "variance": "N-SGP variance"}


def no_data_cells(frame, params) -> np.ndarray:
    """(rows, cols) bool: no camera point of the whole valid cloud lies in the cell's angular box."""
    full = visual.camera_cloud(frame, params.model_copy(update={"cloud_stride": 1, "image_downsample": 1}))
    azimuth, elevation = grid_axes(params.grid)
    step_a, step_b = params.grid.azimuth_step_rad, params.grid.elevation_step_rad
    col = np.floor((full.n_inputs[:, 0] - azimuth[0] + step_a / 2) / step_a).astype(int)
    row = np.floor((full.n_inputs[:, 1] - elevation[0] + step_b / 2) / step_b).astype(int)
    inside = (col >= 0) & (col < azimuth.size) & (row >= 0) & (row < elevation.size)
    seen = np.zeros((elevation.size, azimuth.size), bool)
    seen[row[inside], col[inside]] = True
    return ~seen


def auc(score: np.ndarray, positive: np.ndarray) -> float:
    """ROC AUC of `score` (higher = more likely positive), ties averaged."""
    ranks = rankdata(score)
    npos, nneg = int(positive.sum()), int((~positive).sum())
    return float((ranks[positive].sum() - npos * (npos + 1) / 2) / (npos * nneg))


def best_balanced(score: np.ndarray, positive: np.ndarray) -> tuple[float, float]:
    """The best balanced accuracy of `score > t` over thresholds t, and that t."""
    best = (0.0, float("nan"))
    for t in np.unique(np.quantile(score[np.isfinite(score)], np.linspace(0, 1, 401))):
        flagged = score > t
        value = 0.5 * ((flagged & positive).sum() / positive.sum() + (~flagged & ~positive).sum() / (~positive).sum())
        best = max(best, (float(value), float(t)))
    return best


def measure(frames, config: Config, times: dict[str, list[float]]) -> dict[str, np.ndarray]:
    """Per grid cell of every frame: the truth and each of MEASURES; timings appended."""
    vis = config.visual
    points = grid_points(*grid_axes(vis.grid))
    out: dict[str, list[np.ndarray]] = {key: [] for key in ("no_data", *MEASURES)}
    for frame in frames:
        cam = visual.camera_cloud(frame, vis)
        values = visual.navigability_values(cam, visual.navigability_image(frame, vis.segmenter,
                                                                             downsample=vis.image_downsample))
        inputs = cam.n_inputs

        for kind in ("mean", "variance", "variance", "mean"):
            gp = geometry.fit_sgp(vis.n_kernel, inputs, values, num_inducing=vis.n_num_inducing,
                                  inducing=vis.n_inducing, engine=config.engine)
            started = time.perf_counter()
            gp.predict_mean(points) if kind == "mean" else gp.predict(points)
            times[kind].append((time.perf_counter() - started) * 1e3)
        out["variance"].append(gp.predict(points)[1])
        out["distance"].append(visual.camera_support(cam.support_inputs, *grid_axes(vis.grid)).distance.ravel())
        out["strided"].append(visual.camera_support(inputs, *grid_axes(vis.grid)).distance.ravel())
        out["no_data"].append(no_data_cells(frame, vis).ravel())
    return {key: np.concatenate(value) for key, value in out.items()}


def record(world_path: str, every: int, count: int) -> list:
    """Planning frames of VG-Nav trial 0 (paper_hsg) on a world with the reference's sensors: every `every`-th."""
    from core.sim import load_world, recorded_trial, trial_specs
    from core.sim.profiles import sensor_profile

    world = load_world(world_path)
    config = with_changes(Config(), {**sensor_profile("reference_gazebo"), "planner.k_nav": 0.7})
    spec = trial_specs(world, mode="VG", scenario="paper_hsg", trials=1, seed=0, settings=False)[0]
    return recorded_trial(spec, world, config, every=every)[1][:count]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", action="append", help="a source open_source reads (default: sample); repeat")
    parser.add_argument("--record-world", help="also record VG-Nav frames on this world (reference sensors)")
    parser.add_argument("--every", type=int, default=6, help="recorded: every k-th planning frame (default 6)")
    parser.add_argument("--count", type=int, default=12, help="recorded: at most this many frames (default 12)")
    parser.add_argument("--radii", type=lambda text: [float(v) for v in text.split(",")], default=[0.015, 0.03, 0.04],
                        help="support radii (rad, comma-separated) whose errors to print beside the config's")
    args = parser.parse_args()
    import torch

    from core.io import open_source

    torch.set_flush_denormal(True)
    torch.set_num_threads(1)
    config = Config()
    sets = {name: [src[i] for i in range(len(src))] for name in args.source or ["sample"]
            for src in [open_source(name, progress=False)]}
    if args.record_world:
        sets["recorded on " + args.record_world.rsplit("/", 1)[-1]] = record(args.record_world, args.every, args.count)
    times: dict[str, list[float]] = {"mean": [], "variance": []}
    cells = {name: measure(frames, config, times) for name, frames in sets.items()}
    if len(cells) > 1:
        cells["pooled"] = {key: np.concatenate([c[key] for c in cells.values()]) for key in ("no_data", *MEASURES)}
    radius = config.visual.support_radius_rad
    for name, c in cells.items():
        truth = c["no_data"]
        print(f"{name}: {truth.size} cells, {int(truth.sum())} without camera data")
        for key, label in MEASURES.items():
            score = np.where(np.isinf(c[key]), 1e9, c[key])
            balanced, threshold = best_balanced(score, truth)
            print(f"  {label:37s} AUC {auc(score, truth):.4f}, best balanced accuracy {balanced:.4f} at > "
                  f"{threshold:.4f}")
        for r in sorted({radius, *args.radii}):
            flagged = c["distance"] > r
            mark = " (visual.support_radius_rad)" if r == radius else ""
            print(f"  support radius {r:g} rad{mark}: {int((flagged & truth).sum())} of {int(truth.sum())} flagged, "
                  f"{int((flagged & ~truth).sum())} of {int((~truth).sum())} cells with data flagged")
    print(f"N-SGP predict on the {grid_points(*grid_axes(config.visual.grid)).shape[0]}-cell grid, median of "
          f"{len(times['mean'])}: mean only {statistics.median(times['mean']):.1f} ms, with variance "
          f"{statistics.median(times['variance']):.1f} ms")


if __name__ == "__main__":
    main()
