"""G-SGP speed and accuracy on a synthetic 360-degree VLP-16 scan cut at 8 m (issue 3, speed target (a)).

The scan: 16 beams at -15..+15 deg every 2 deg, 0.2 deg azimuth steps, the sensor 0.322 m above flat ground,
a few walls and boxes, 1 cm range noise; returns with r < 8 m and every 3rd azimuth (the reference's pcl_skp)
become (azimuth, elevation) rad -> 8 - r, in the sensor's azimuth-major order. The G-SGP is the reference's
(l = (0.09, 0.11), s2 = 0.7, alpha = 10, white 0.005, noise 1.0, M = 400 by stride); it predicts on 4,095
points: the 126 x 25 display grid over a in [-pi, pi), b in [-0.27, 0.27], plus the 63 x 8 threshold grid and
the 63 x 7 LNP grid.

Prints medians (ms) over --repeats runs after warm-up, per part and for fit + predict (numpy in, numpy out, as
the pipeline calls it), in float32 and float64; the float32 total is measured --runs times (best and spread,
for a shared machine); and the accuracy readout: mean |predicted range - measured range| over the training
points with noise 0.01.

    python benchmarks/bench_sgp.py [--repeats 30] [--runs 3] [--threads 2]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from core.sgp import SGPR, RQKernel, bound

RHO_G = 8.0
SENSOR_HEIGHT = 0.322
# axis-aligned boxes in the LiDAR frame (x, y, z min) - (x, y, z max), metres: walls and obstacles
BOXES = (((5.5, -6.0, -0.4), (6.0, 6.0, 2.5)), ((-3.0, 5.0, -0.4), (3.0, 5.5, 2.5)),
         ((-5.0, -4.0, -0.4), (-3.0, -2.0, 1.5)), ((1.5, -5.0, -0.4), (3.5, -3.5, 0.8)),
         ((-7.0, -1.0, -0.4), (-6.5, 3.0, 2.0)))


def vlp16_scan(*, azimuth_stride: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Training inputs (azimuth, elevation) rad [N, 2] and targets 8 - r m [N] of the synthetic scan."""
    elevation = np.deg2rad(np.arange(-15.0, 16.0, 2.0))  # 16 beams
    azimuth = np.deg2rad(np.arange(0.0, 360.0, 0.2)) - np.pi  # 1800 steps
    a, b = np.meshgrid(azimuth, elevation)  # [16, 1800]
    direction = np.stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)], -1)
    origin = np.array([0.0, 0.0, SENSOR_HEIGHT])  # ground plane z = 0 in the base frame
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(direction[..., 2] < 0, -SENSOR_HEIGHT / direction[..., 2], np.inf)
        for lo, hi in BOXES:
            t1, t2 = (np.array(lo) - origin) / direction, (np.array(hi) - origin) / direction
            near = np.nanmax(np.minimum(t1, t2), -1)
            far = np.nanmin(np.maximum(t1, t2), -1)
            r = np.where((far >= near) & (near > 0), np.minimum(r, near), r)
    r = r + np.random.default_rng(seed).normal(0.0, 0.01, r.shape)
    keep = np.zeros(r.shape, bool)
    keep[:, ::azimuth_stride] = True
    keep &= r < RHO_G
    # azimuth-major, as the sensor (and Gazebo's velodyne plugin) streams its firings; the stride follows it
    a, b, r, keep = a.T, b.T, r.T, keep.T
    return np.stack([a[keep], b[keep]], 1), RHO_G - r[keep]


def prediction_points() -> np.ndarray:
    """The 4,095 query points (azimuth, elevation) rad: display, threshold and LNP grids."""
    display = (np.linspace(-np.pi, np.pi, 126, endpoint=False), np.linspace(-0.27, 0.27, 25))
    steps = np.arange(-np.pi, np.pi, 0.1)[:63]
    threshold = (steps, np.pi / 2 - np.arange(np.pi / 2 - 0.16, np.pi / 2 + 0.2, 0.05)[:8])
    lnp = (steps, np.pi / 2 - np.arange(1.8, 1.15, -0.1))
    grids = [np.stack(np.meshgrid(a, b, indexing="ij"), -1).reshape(-1, 2) for a, b in (display, threshold, lnp)]
    return np.concatenate(grids)


def reference_gp(dtype: torch.dtype, *, noise: float = 1.0) -> SGPR:
    """The reference G-SGP: RQ l = (0.09, 0.11) rad, s2 = 0.7, alpha = 10, white 0.005, M = 400 by stride."""
    return SGPR(RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0), noise_variance=noise,
                white_variance=0.005, num_inducing=400, inducing="stride", dtype=dtype)


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 3) -> float:
    """Median wall time of fn() in ms over `repeats` runs after `warmup` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def parts(gp: SGPR, x: torch.Tensor, y: torch.Tensor, xs: torch.Tensor, repeats: int) -> dict[str, float]:
    """Median ms of each part of fit + predict, timed separately on the fitted model's internals."""
    post = gp._fitted()
    cross, factors, stats = post.cross, post.factors, post.stats
    p = bound.variance_matrix(factors) if post.p is None else post.p
    u, order = cross._sorted(x)
    us, _ = cross._sorted(xs)
    y_sorted = y[order].double()
    fit_blocks = [(rows, cols, kb.clone()) for rows, cols, kb in cross._blocks(u, torch.float64)]
    predict_blocks = [(rows, cols, kb.clone()) for rows, cols, kb in cross._blocks(us, torch.float64)]

    out = {"kernel blocks Kuf (fit)": median_ms(lambda: list(cross._blocks(u, torch.float64)), repeats),
           "Kuf Kfu, Kuf y products": median_ms(lambda: cross.products(fit_blocks, y_sorted), repeats),
           f"Kuu, factors, P ({gp.factorization})": median_ms(
               lambda: gp._factorize(cross, stats, factors.noise), repeats),
           "kernel blocks Ksu (predict)": median_ms(lambda: list(cross._blocks(us, torch.float64)), repeats),
           "predict mean sums": median_ms(
               lambda: cross.predictive_sums(predict_blocks, len(xs), factors.w, None), repeats),
           "predict mean + variance sums": median_ms(
               lambda: cross.predictive_sums(predict_blocks, len(xs), factors.w, p), repeats),
           "predict_mean() whole": median_ms(lambda: gp.predict_mean(xs), repeats),
           "predict() whole": median_ms(lambda: gp.predict(xs), repeats)}
    return out


def accuracy(x: np.ndarray, y: np.ndarray) -> float:
    """Mean |predicted range - measured range| (m) over the training points with noise 0.01, M = 400."""
    gp = reference_gp(torch.float32, noise=0.01).fit(x, y)
    return float(np.abs(gp.predict_mean(x) - y).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="timed runs per figure (after 3 warm-up runs)")
    parser.add_argument("--runs", type=int, default=3, help="times the float32 fit + predict median is measured")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    x_np, y_np = vlp16_scan()
    xs_np = prediction_points()
    print(f"scan: N = {len(x_np)} points, {len(xs_np)} prediction points, torch threads = {args.threads}")
    for dtype in (torch.float32, torch.float64):
        gp = reference_gp(dtype)

        def fit_predict(gp: SGPR = gp) -> None:
            gp.fit(x_np, y_np)
            gp.predict(xs_np)

        runs = args.runs if dtype == torch.float32 else 1
        totals = [median_ms(fit_predict, args.repeats) for _ in range(runs)]
        spread = f" (runs: {', '.join(f'{t:.2f}' for t in totals)}; spread {max(totals) - min(totals):.2f})" \
            if runs > 1 else ""
        print(f"\n{str(dtype).removeprefix('torch.')}: M = {gp.num_inducing_used}, "
              f"fit + predict median {min(totals):.2f} ms{spread}")
        x, y, xs = (torch.as_tensor(a, dtype=dtype) for a in (x_np, y_np, xs_np))
        for name, ms in parts(gp, x, y, xs, args.repeats).items():
            print(f"  {name:30s} {ms:7.2f} ms")
    print(f"\naccuracy (noise 0.01, M = 400): mean |predicted - measured range| = {accuracy(x_np, y_np):.4f} m "
          "(paper: <= 0.12 m)")


if __name__ == "__main__":
    main()
