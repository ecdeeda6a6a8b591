"""Table I diagnostic: rerun trials with the mud shown where the ORIGINAL world would show it.

    .venv/bin/python scripts/table1_mud_check.py [--mode VG] [--trials 15] [--plane 0.01] [--set PATH=VALUE]
    .venv/bin/python scripts/table1_mud_check.py --compare-masks     # our mud against the heightmap's

Our world shows a mud patch where the parametric terrain is at most the patch's top (`top_m`) above 0.
The hills are a fit to the Gazebo heightmap with a mean error of 0.047 m, so for a low mud surface which part
of a patch shows is decided by the fit's error: around patch 7, next to the paper's
start, the fit is flat (0.00-0.01 m) where the heightmap is raised (0.02-0.03 m) and raised (0.05-0.30 m, hill
5's tail) where the heightmap is flat (0.00 m). This script reads the heightmap kept beside world.json in
shared/ (a file for checking only: it never enters the project or its defaults) and shows mud inside a patch
where that heightmap (bilinear) is at most --plane; terrain, sensors and engine are unchanged. See
docs/table1.md for what it showed.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.ndimage import map_coordinates

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from core.config import Config, with_changes  # noqa: E402
from core.sim import trials as T  # noqa: E402
from core.sim.world import World, load_world  # noqa: E402

HEIGHTMAP = ROOT.parent / "shared" / "worlds" / "grass_mud" / "heightmap.png"


def original_height(heightmap_m: np.ndarray, world: World, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The heightmap's ground (m) at world (x, y) (m), bilinear; pixel (r, c) at x0 + c step, y1 - r step."""
    x0, x1, _, y1 = world.bounds
    step = (x1 - x0) / (heightmap_m.shape[1] - 1)
    rows, cols = (y1 - y) / step, (x - x0) / step
    return map_coordinates(heightmap_m, [rows.ravel(), cols.ravel()], order=1, mode="nearest").reshape(x.shape)


class HeightmapMudWorld(World):
    """The world with mud inside a patch where the original heightmap is at most `plane_m` (m)."""

    def __init__(self, base: World, heightmap_m: np.ndarray, plane_m: float) -> None:
        super().__init__(base.spec, path=base.path)
        self._hm, self._plane = heightmap_m, plane_m

    def in_mud(self, x: np.ndarray | float, y: np.ndarray | float, z: np.ndarray | None = None) -> np.ndarray:
        """True where (x, y) lies in a patch and the original ground there is at most the plane."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        xf, yf = x.ravel(), y.ravel()
        result = np.zeros(xf.shape, dtype=bool)
        inside = np.flatnonzero(np.isfinite(xf) & np.isfinite(yf))
        inside = inside[self.in_patch(xf[inside], yf[inside])]
        result[inside] = original_height(self._hm, self, xf[inside], yf[inside]) <= self._plane
        return result.reshape(x.shape)


def compare_masks(base: World, heightmap_m: np.ndarray, scenario: str, planes: list[float],
                  cell_m: float = 0.1) -> None:
    """Print, per surface height (m), the mud our fit shows and the heightmap shows: areas, IoU, start distance."""
    x0, x1, y0, y1 = base.bounds
    xs, ys = np.meshgrid(np.arange(x0, x1, cell_m), np.arange(y0, y1, cell_m))
    inside = base.in_patch(xs, ys)
    fit, original = base.height(xs, ys), original_height(heightmap_m, base, xs, ys)
    start = base.scenario(scenario).start
    sx, sy = start.x_m, start.y_m
    print(f"the patches cover {inside.sum() * cell_m ** 2:.0f} m2 (overlaps once); start of {scenario} at ({sx}, {sy})")
    print("surface   fit's mud   heightmap's mud   IoU    nearest mud to the start: fit | heightmap")
    for plane in planes:
        a, b = inside & (fit <= plane), inside & (original <= plane)
        near = [float(np.hypot(xs[m] - sx, ys[m] - sy).min()) if m.any() else float("nan") for m in (a, b)]
        print(f"{plane:5.2f} m   {a.sum() * cell_m ** 2:6.0f} m2   {b.sum() * cell_m ** 2:10.0f} m2   "
              f"{(a & b).sum() / max(1, (a | b).sum()):.2f}   {near[0]:5.2f} m | {near[1]:5.2f} m")


_RUN: dict[str, object] = {}


def _run(spec: T.TrialSpec) -> T.TrialResult:
    return T.run_trial(spec, _RUN["world"], _RUN["config"])


def main() -> int:
    """Run the trials and print one line per trial and the counts per Table I row; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", default="VG", help="G, V, VG or all (default VG)")
    ap.add_argument("--scenario", default="paper_hsg")
    ap.add_argument("--trials", type=int, default=15)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plane", type=float, default=0.01, help="mud plane height over the heightmap's 0 (m)")
    ap.add_argument("--heightmap", type=Path, default=HEIGHTMAP)
    ap.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    ap.add_argument("--compare-masks", action="store_true",
                    help="only print our fit's mud against the heightmap's at several surface heights")
    args = ap.parse_args()
    if not args.heightmap.is_file():
        print(f"table1_mud_check: no heightmap at {args.heightmap} (it lives in shared/, beside world.json)")
        return 2
    grey = np.asarray(Image.open(args.heightmap).convert("L"), dtype=float)
    if args.compare_masks:
        compare_masks(load_world(), grey * 2.0 / 255.0, args.scenario, [0.01, 0.02, 0.03, 0.05, 0.10, 0.15])
        return 0
    changes = dict(s.split("=", 1) for s in args.set)
    config = with_changes(Config(), changes) if changes else Config()
    world = HeightmapMudWorld(load_world(), grey * 2.0 / 255.0, args.plane)   # grey 0..255 -> 0..2 m
    specs = T.trial_specs(world, mode=args.mode, scenario=args.scenario, trials=args.trials, seed=0,
                          keep=changes.keys())
    _RUN.update(world=world, config=config)
    with ProcessPoolExecutor(args.workers, mp_context=get_context("fork")) as pool:
        results = list(pool.map(_run, specs))
    for r in results:
        print(f"{r.row:11s} #{r.index:2d} {r.outcome:10s} path {r.path_m:5.1f} m  mud {'yes' if r.mud else 'no ':3s}"
              f"  high slope {'yes' if r.high_slope else 'no'}")
    for row in dict.fromkeys(r.row for r in results):
        rs = [r for r in results if r.row == row]
        ok = [r for r in rs if r.success and not r.mud and not r.high_slope]
        print(f"{row}: reached {sum(r.success for r in rs)}/{len(rs)}, entered mud {sum(r.mud for r in rs)}, "
              f"entered high slope {sum(r.high_slope for r in rs)}, stuck {sum(r.stuck for r in rs)}, "
              f"reached avoiding both {len(ok)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
