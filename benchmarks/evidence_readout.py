"""Mud cells called navigable, by range band: the reference's angular N-SGP against the metric ground memory.

One closed-loop trial of the reference preset's VG-Nav (default: the mud12 SDF world, the reference's sensors, the
paper scenario, trial 0) is run; at every K-th plan frame the ground the camera sees is cut into 0.2 m cells of the
world frame, each labelled by its own camera pixels (the majority class of the N-SGP's training points in it; cells
with at least 2 points). Each cell is then called navigable or not by

- old: the N-SGP mean at its points' angles (bilinear on the N-SGP grid the strip test reads), navigable where the
  mean exceeds visual.nav_threshold for most of them;
- new, one frame: the metric grid of that frame alone (core/evidence/memory.py), navigable = seen and not
  non-navigable;
- new, memory: the memory accumulated along the trajectory up to that frame (the evidence preset's).

Printed per range band (horizontal distance from the robot, m): mud cells, the share the model calls navigable and
the share it leaves unseen (new only); grass cells and the share it calls non-navigable (false alarms).

    python benchmarks/evidence_readout.py                        # 30+ frames of VG trial 0 on mud12
    python benchmarks/evidence_readout.py --every 4 --json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import RegularGridInterpolator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BANDS = ((0.0, 2.0), (2.0, 4.0), (4.0, 6.0), (6.0, 8.0))
MUD12 = ROOT.parent / "shared" / "worlds" / "grass_mud" / "gazebo" / "postoffice_with_mud12.world"
CELL_M = 0.2


def _cells(xy: np.ndarray) -> np.ndarray:
    return np.floor(xy / CELL_M).astype(np.int64)


def frame_rows(result, memory_states, single_states) -> list[dict]:
    """One row per labelled cell of a frame: band, truth, and the three models' calls."""
    cam, frame, cfg = result.camera, result.frame, result.config
    labels = result.nav_values > 0                                            # the pixel's own label: navigable
    world = cam.points.astype(np.float64) @ frame.T_world_lidar[:3, :3].T + frame.T_world_lidar[:3, 3]
    grid = result.n_grid
    interp = RegularGridInterpolator((grid.elevation, grid.azimuth), grid.mean, bounds_error=False, fill_value=None)
    a_in, b_in = cam.n_inputs[:, 0], cam.n_inputs[:, 1]       # the N-SGP's own angles (visual.angle_frame)
    b = np.clip(b_in, grid.elevation[0], grid.elevation[-1])
    a = np.clip(a_in, grid.azimuth[0], grid.azimuth[-1])
    old_nav = interp(np.stack([b, a], axis=1)) > cfg.visual.nav_threshold
    cells = _cells(world[:, :2])
    keys, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    nav_share = np.bincount(inverse, weights=labels) / counts
    old_share = np.bincount(inverse, weights=old_nav) / counts
    robot = frame.pose[:2, 3]
    centres = (keys + 0.5) * CELL_M
    dist = np.hypot(*(centres - robot).T)
    rows = []
    for k in np.flatnonzero(counts >= 2):
        if nav_share[k] == 0.5:
            continue
        row = {"band": _band(dist[k]), "mud": bool(nav_share[k] < 0.5), "old": bool(old_share[k] > 0.5)}
        for name, states in (("single", single_states), ("memory", memory_states)):
            i, j, inside = states.grid.cell_of(np.array([centres[k, 0]]), np.array([centres[k, 1]]))
            seen = bool(inside[0] and states.seen[i[0], j[0]])
            row[name] = None if not seen else bool(not states.non_navigable[i[0], j[0]])
        if row["band"] is not None:
            rows.append(row)
    return rows


def _band(d: float) -> int | None:
    for n, (lo, hi) in enumerate(BANDS):
        if lo <= d < hi:
            return n
    return None


def summary(rows: list[dict]) -> list[dict]:
    """Per band: mud cells and the share each model calls navigable (and leaves unseen); grass false alarms."""
    out = []
    for n, (lo, hi) in enumerate(BANDS):
        mud = [r for r in rows if r["band"] == n and r["mud"]]
        grass = [r for r in rows if r["band"] == n and not r["mud"]]
        item = {"band": f"{lo:.0f}-{hi:.0f} m", "mud_cells": len(mud), "grass_cells": len(grass)}
        for name in ("old", "single", "memory"):
            item[f"{name}_mud_navigable"] = _share(mud, lambda r, k=name: r[k] is True)
            item[f"{name}_mud_unseen"] = _share(mud, lambda r, k=name: r[k] is None)
            item[f"{name}_grass_not_navigable"] = _share(grass, lambda r, k=name: r[k] is False)
        out.append(item)
    return out


def _share(rows: list[dict], test) -> float | None:
    return None if not rows else sum(1 for r in rows if test(r)) / len(rows)


def main() -> None:
    """Run the trial, print the readout."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--world", default=str(MUD12))
    parser.add_argument("--scenario", default="paper_hsg")
    parser.add_argument("--sensors", default="reference_gazebo")
    parser.add_argument("--trial", type=int, default=0)
    parser.add_argument("--every", type=int, default=4, help="read every K-th plan frame")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from core import visual
    from core.config import Config, with_changes
    from core.evidence import cell_states, observe, remember
    from core.sim.profiles import sensor_profile
    from core.sim.trials import run_trial, trial_specs
    from core.sim.world import load_world

    world = load_world(args.world)
    config = with_changes(Config(), sensor_profile(args.sensors))
    spec = trial_specs(world, mode="VG", scenario=args.scenario, trials=args.trial + 1, seed=0,
                       keep=set(sensor_profile(args.sensors)))[args.trial]
    params = with_changes(Config(), {"evidence.enabled": True}).evidence.memory
    carried = {"memory": None}
    rows: list[dict] = []
    frames = []

    def on_result(i: int, result) -> None:
        nav = visual.navigability_image(result.frame, config.visual.segmenter).image   # full size, as its ground stage
        obs = observe(result.frame, nav, params)
        carried["memory"] = remember(carried["memory"], obs, result.frame, params)
        if i % args.every == 0 and result.n_grid is not None and result.camera is not None:
            single = cell_states(remember(None, obs, result.frame, params).cells, params)
            rows.extend(frame_rows(result, cell_states(carried["memory"].cells, params), single))
            frames.append(i)

    trial = run_trial(spec, world, config, on_result=on_result)
    table = summary(rows)
    if args.json:
        print(json.dumps({"frames": frames, "trial": trial.to_dict(trajectory=False), "bands": table}))
        return
    print(f"{Path(args.world).name}, {args.scenario}, {args.sensors} sensors, reference VG-Nav trial {args.trial} "
          f"({trial.outcome}, mud {'yes' if trial.mud else 'no'}): {len(frames)} frames (every {args.every}th plan)")
    print("mud cells called navigable (unseen) by range | grass cells called non-navigable")
    print(f"{'band':8} {'mud':>5} {'old N-SGP':>10} {'new 1 frame':>16} {'new memory':>16} | {'grass':>6} "
          f"{'old':>6} {'1 frame':>8} {'memory':>7}")
    for t in table:
        def pct(v):
            return "   -" if v is None else f"{100 * v:3.0f}%"
        print(f"{t['band']:8} {t['mud_cells']:5d} {pct(t['old_mud_navigable']):>10} "
              f"{pct(t['single_mud_navigable'])} ({pct(t['single_mud_unseen'])}) "
              f"{pct(t['memory_mud_navigable'])} ({pct(t['memory_mud_unseen'])}) | {t['grass_cells']:6d} "
              f"{pct(t['old_grass_not_navigable']):>6} {pct(t['single_grass_not_navigable']):>8} "
              f"{pct(t['memory_grass_not_navigable']):>7}")


if __name__ == "__main__":
    main()
