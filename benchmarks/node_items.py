"""What each node-procedure option changes on given frames: each switched alone from the reference preset (the node)
to its before_issue22 value (the previous reading), then all of them (the before_issue22 preset).

    python benchmarks/node_items.py [SOURCE ...] [--mode VG]      # default: the shipped sample's frames

Per option: the frames whose selection changed (kind or azimuth), the largest change of an in-FoV LNP's strip
score (rows, LNPs of the same azimuth in both runs), the mean change of the number of G-LNPs and of N-SGP
training points. docs/node_exact.md quotes its output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))            # this checkout's engine, not an installed one


def _summary(result) -> dict:
    """The numbers compared: selection, in-FoV strip scores by azimuth, G-LNP and N-SGP point counts."""
    import numpy as np

    sel = result.selected
    lnps = result.vg_lnps
    scores = {} if lnps is None else {round(float(a), 3): float(s) for a, s, f in
                                      zip(lnps.azimuth, lnps.nav_score, lnps.in_fov, strict=True) if f}
    return {"choice": (sel.kind, round(sel.azimuth, 3)), "scores": scores, "g_lnps": len(result.g_lnps),
            "n_points": 0 if result.n_gp is None else result.n_gp.num_data,
            "nan": {a for a, s in scores.items() if np.isnan(s)}}


def compare(frames, mode: str) -> list[tuple[str, int, float, float, float]]:
    """(option, frames with another choice, max |d score|, mean d G-LNPs, mean d N-SGP points) per option."""
    from core.config import Config, with_changes
    from core.pipeline import Pipeline
    from core.presets import PRESETS, preset_config

    base = with_changes(Config(), {"planner.mode": mode})
    runs = {"(reference)": base, **{path: with_changes(base, {path: value})
                                   for path, value in PRESETS["before_issue22"].changes.items()},
            "(before_issue22)": with_changes(preset_config("before_issue22"), {"planner.mode": mode})}
    out = {name: [_summary(Pipeline(cfg).run(f)) for f in frames] for name, cfg in runs.items()}
    ref = out["(reference)"]
    rows = []
    for name, got in out.items():
        if name == "(reference)":
            continue
        changed = sum(a["choice"] != b["choice"] for a, b in zip(ref, got, strict=True))
        moves = [abs(b["scores"][k] - a["scores"][k]) for a, b in zip(ref, got, strict=True)
                 for k in set(a["scores"]) & set(b["scores"]) if k not in a["nan"] | b["nan"]]
        n = len(frames)
        rows.append((name, changed, max(moves, default=0.0),
                     sum(b["g_lnps"] - a["g_lnps"] for a, b in zip(ref, got, strict=True)) / n,
                     sum(b["n_points"] - a["n_points"] for a, b in zip(ref, got, strict=True)) / n))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Load the frames, run every switch, print one line per option."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sources", nargs="*", default=["sample"], help="sources (default: the shipped sample)")
    parser.add_argument("--mode", default="VG", choices=("G", "VG", "V"), help="navigation mode (default: VG)")
    args = parser.parse_args(argv)

    from core.io import open_source

    frames = [src[i] for name in args.sources for src in [open_source(name, progress=False)] for i in range(len(src))]
    print(f"{len(frames)} frames of {', '.join(args.sources)}, {args.mode}-Nav; each option alone at its "
          "before_issue22 value")
    print(f"{'option':<42} {'choice changed':>14} {'max |d score|':>13} {'d G-LNPs':>9} {'d N-SGP n':>10}")
    for name, changed, move, lnps, points in compare(frames, args.mode):
        print(f"{name:<42} {changed:>8} of {len(frames):<3} {move:>13.2f} {lnps:>+9.1f} {points:>+10.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
