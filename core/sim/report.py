"""A run's report: `report.json` (trials with trajectories, Table I, claims, the config) and `map.png`."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config, atomic_write_text, diff_from_defaults
from .trials import TrialResult
from .world import World

# Colours of the paper's Fig. 5: G-Nav red, V-Nav black (HSG) and blue (flat), VG-Nav cyan.
ROW_COLOURS = {"G-Nav": "#d62728", "V-Nav:HSG": "#111111", "V-Nav:Flat": "#1f5fd6", "VG-Nav": "#17becf"}
_OTHER_COLOURS = ("#ff7f0e", "#2ca02c", "#9467bd", "#8c564b")


def row_colour(row: str, index: int = 0) -> str:
    """The map colour of a Table I row."""
    return ROW_COLOURS.get(row, _OTHER_COLOURS[index % len(_OTHER_COLOURS)])


def report_data(results: Sequence[TrialResult], summary: dict[str, Any], claims: list[dict[str, Any]],
                world: World, config: Config, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Everything of a run as one JSON-ready mapping."""
    return {
        "world": {"name": world.spec.name, "file": world.path},
        "trials": [r.to_dict() for r in results],
        "summary": summary,
        "claims": claims,
        "paper_table_1": world.spec.paper_table_1.rows if world.spec.paper_table_1 else None,
        "config_changes": {k: list(v) for k, v in diff_from_defaults(config).items()},
        "scenario_settings": _settings_used(results, world),
        "config": config.model_dump(mode="json"),
        **(extra or {}),
    }


def _settings_used(results: Sequence[TrialResult], world: World) -> dict[str, list[dict[str, Any]]]:
    """{scenario: [{path, value, source}]} of the documented scenario settings the trials ran with."""
    used: dict[str, list[dict[str, Any]]] = {}
    for result in results:
        if result.scenario in used or not result.settings:
            continue
        spec = world.scenario(result.scenario)
        sources = {s.path: s.source for s in spec.settings}
        used[result.scenario] = [{"path": path, "value": value,
                                  "source": sources.get(path, f"sensor profile {spec.sensors}")}
                                 for path, value in result.settings.items()]
    return used


def write_json(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write the report mapping as JSON (atomically)."""
    atomic_write_text(path, json.dumps(data, indent=1, default=float))
    return Path(path)


def draw_footprints(ax: Any, world: World) -> None:
    """Fill each obstacle's footprint (a trunk's disc, a box's oriented rectangle) on a matplotlib Axes (m)."""
    from matplotlib.patches import Polygon

    for outline in world.obstacle_outlines():
        ax.add_patch(Polygon(outline, closed=True, color="#3b2a1a"))


def write_map(world: World, results: Sequence[TrialResult], path: str | os.PathLike[str], *,
              cell_m: float = 0.15, extent: tuple[float, float, float, float] | None = None) -> Path:
    """A top view: terrain shading, mud, obstacle footprints, every trajectory coloured by row, starts and goals;
    of the whole world, or of `extent` (x_min, x_max, y_min, y_max, m)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource

    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1 + cell_m / 2, cell_m), np.arange(y0, y1 + cell_m / 2, cell_m)
    gx, gy = np.meshgrid(xs, ys)
    height = world.height(gx, gy)
    shade = LightSource(azdeg=315, altdeg=35).shade(height, cmap=plt.get_cmap("summer"), vert_exag=3,
                                                    blend_mode="soft", dx=cell_m, dy=cell_m)
    mud = world.in_mud(gx, gy)
    shade[mud, :3] = np.array([0.48, 0.37, 0.25])
    fig, ax = plt.subplots(figsize=(8, 8), dpi=120)
    ax.imshow(shade, origin="lower", extent=(x0, x1, y0, y1), interpolation="bilinear")
    ax.contour(gx, gy, world.slope_deg(gx, gy), levels=[15.0], colors="#7a0000", linewidths=0.6)
    draw_footprints(ax, world)
    seen: dict[str, int] = {}
    for result in results:
        label = None if result.row in seen else result.row
        colour = row_colour(result.row, seen.setdefault(result.row, len(seen)))
        t = result.trajectory
        if len(t):
            ax.plot(t[:, 1], t[:, 2], color=colour, linewidth=1.0, alpha=0.8, label=label)
            if result.stuck:
                ax.plot(t[-1, 1], t[-1, 2], "x", color=colour, markersize=5)
    for start, goal in {(r.start[:2], r.goal) for r in results}:
        ax.plot(*start, "o", color="white", markeredgecolor="black", markersize=5)
        ax.plot(*goal, "*", color="gold", markeredgecolor="black", markersize=14)
    shown = (x0, x1, y0, y1) if extent is None else extent
    ax.set(xlim=shown[:2], ylim=shown[2:], xlabel="x [m]", ylabel="y [m]",
           title=f"{world.spec.name}: trajectories (mud brown, slope > 15 deg outlined, x = stuck)")
    if results:
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
