"""Table I: per-row metrics over trials, the issue's claims checked on them, the table beside the paper's.

Columns as the paper's: Path [m] and avg(v_max) [m/s] as mean +/- standard deviation over the trials that
reached the goal ('-' when none did), Avoid M / Avoid S as the share of all trials that never entered mud /
high-slope ground. We add the reached and stuck counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .trials import TrialResult
from .world import World


def _stats(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    array = np.asarray(values, dtype=float)
    return {"mean": float(array.mean()), "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
            "n": int(array.size)}


def summarize(results: Sequence[TrialResult]) -> dict[str, dict[str, Any]]:
    """{row: metrics} in the order rows first appear."""
    rows: dict[str, list[TrialResult]] = {}
    for result in results:
        rows.setdefault(result.row, []).append(result)
    summary = {}
    for row, trials in rows.items():
        reached = [t for t in trials if t.success]
        n = len(trials)
        summary[row] = {
            "mode": trials[0].mode, "scenario": trials[0].scenario, "trials": n,
            "reached": len(reached), "stuck": sum(t.stuck for t in trials),
            "time_limit": sum(t.outcome == "time limit" for t in trials),
            "path_m": _stats([t.path_m for t in reached]),
            "avg_vmax_mps": _stats([t.max_speed_mps for t in reached]),
            "avoid_mud": sum(not t.mud for t in trials) / n,
            "avoid_slope": sum(not t.high_slope for t in trials) / n,
            "entered_mud": sum(t.mud for t in trials), "entered_high_slope": sum(t.high_slope for t in trials),
            "time_s": _stats([t.time_s for t in trials]),
            "no_lnp_plans": sum(t.no_lnp_plans for t in trials), "plans": sum(t.plans for t in trials),
            "engine_ms": float(np.median([t.engine_ms for t in trials])),
            "render_ms": float(np.median([t.render_ms for t in trials])),
            "settings": dict(trials[0].settings),
        }
    return summary


def claims(summary: dict[str, dict[str, Any]], results: Sequence[TrialResult]) -> list[dict[str, Any]]:
    """The issue's acceptance claims on Table I, each with what was measured and whether it holds: the VG-Nav and
    G-Nav claims on every row of that mode (the paper's 'VG-Nav' and a world's own 'VG-Nav:scenario')."""
    by_row: dict[str, list[TrialResult]] = {}
    for result in results:
        by_row.setdefault(result.row, []).append(result)
    out = []

    def add(text: str, row: str, count: int, need: int, n: int) -> None:
        out.append({"claim": text, "row": row, "count": count, "needed": need, "trials": n,
                    "holds": count >= need})

    for row, trials in by_row.items():
        n, mode = len(trials), row.split(":")[0]
        if mode == "VG-Nav":
            good = sum(t.success and not t.mud and not t.high_slope
                       and t.path_m <= 1.5 * math.dist(t.start[:2], t.goal) for t in trials)
            add("VG-Nav reaches the goal, avoids mud and high slope, path <= 1.5 x straight line", row, good,
                math.ceil(14 / 15 * n), n)
        elif mode == "G-Nav":
            add("G-Nav avoids high slope", row, sum(not t.high_slope for t in trials), math.ceil(14 / 15 * n), n)
            add("G-Nav crosses the mud on its straight path in most trials", row, sum(t.mud for t in trials),
                n // 2 + 1, n)
    if "V-Nav:HSG" in by_row:
        trials = by_row["V-Nav:HSG"]
        n = len(trials)
        add("V-Nav facing the hill enters high-slope ground in most trials", "V-Nav:HSG",
            sum(t.high_slope for t in trials), n // 2 + 1, n)
    return out


def _pm(stats: dict[str, float] | None, digits: int = 2) -> str:
    return "-" if stats is None else f"{stats['mean']:.{digits}f} +/- {stats['std']:.{digits}f}"


def format_table(summary: dict[str, dict[str, Any]], world: World) -> str:
    """Table I as text: our value | the paper's, per row and column; then the scenario settings used."""
    paper = world.spec.paper_table_1.rows if world.spec.paper_table_1 else {}
    head = (f"{'':<12} {'Path [m]':<33} {'avg(v_max) [m/s]':<31} {'Avoid M':<12} {'Avoid S':<12} "
            f"{'reached':>7} {'stuck':>5}")
    lines = ["Table I: ours | paper", head, "-" * len(head)]
    for row, s in summary.items():
        ref = paper.get(row, ["-", "-", "-", "-"])
        path, vmax = f"{_pm(s['path_m'])} | {ref[0]}", f"{_pm(s['avg_vmax_mps'])} | {ref[1]}"
        mud, slope = f"{s['avoid_mud']:.0%} | {ref[2]}", f"{s['avoid_slope']:.0%} | {ref[3]}"
        lines.append(f"{row:<12} {path:<33} {vmax:<31} {mud:<12} {slope:<12} "
                     f"{s['reached']:>3}/{s['trials']:<3} {s['stuck']:>5}")
    used = {(s["scenario"], path, repr(value)) for s in summary.values() for path, value in s["settings"].items()}
    for scenario, path, value in sorted(used):
        source = next(x.source for x in world.scenario(scenario).settings if x.path == path)
        lines.append(f"scenario {scenario}: {path} = {value} ({source})")
    return "\n".join(lines)
