"""A FrameResult as JSON: LNPs with costs and flags, the selection, the command, timings, warnings; surfaces on request.

Shared by `GET /api/result` and `vgnav run --json`. The pydantic models below are the schema of that JSON (the
API's response model); `result_to_dict` builds the plain dict directly (no validation on the hot path) and a
test checks the two agree. Units: angles rad (LiDAR frame, azimuth a, elevation b), distances m, speeds m/s and
rad/s, times ms. Non-finite numbers (a NaN score, an infinite cost) become null.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import BaseModel, Field

from core.grids import GridPrediction
from core.lnp import Command, LNPSet, Selection
from core.result import FrameResult, GPSummary

Num = float | None


class LNPOut(BaseModel):
    """One local navigation point g_i = (a_i, b_i, rho_i) with its flags and costs."""

    index: int
    azimuth: float = Field(description="a_i, rad, LiDAR frame")
    elevation: float = Field(description="b_i, rad, LiDAR frame")
    rho: float = Field(description="rho_i, m")
    xyz_world: list[float] = Field(description="world position, m")
    in_fov: bool
    navigable: bool
    status: str = Field(description="'navigable', 'non-navigable' or 'outside-fov'")
    nav_score: Num = Field(description="navigable rows of the strip, or the N-SGP mean (point test); null if none")
    strip_columns: list[int] = Field(description="[first, stop) N-SGP grid columns of the strip; [0, 0) for none")
    costed_as: str = Field(description="the C_vg case that costed it: 'navigable', 'non-navigable', 'outside-fov' "
                                       "or 'undecided' (cost 0: the node's score at its threshold)")
    c_g: Num = Field(description="go-to-goal cost C_g")
    cost: Num = Field(description="the mode's cost: C_g, C_v or C_vg")
    term_dst: Num
    term_dir: Num
    term_elv: Num


class LNPSetOut(BaseModel):
    """A set of LNPs of one kind (G, VG or V)."""

    kind: str
    count: int
    lnps: list[LNPOut]


class SelectionOut(BaseModel):
    """What the planner chose: an LNP, the goal itself (goal mode), nothing, or 'reached'."""

    kind: str
    index: int | None
    azimuth: float
    elevation: float
    rho: float
    xyz_world: list[Num]
    cost: Num
    reason: str


class CommandOut(BaseModel):
    """Motion command: v m/s, w rad/s (positive turns left); clipped when a limit changed it."""

    v: float
    w: float
    clipped: bool


class GPOut(BaseModel):
    """A fitted sparse GP: data and inducing counts, its ELBO and hyperparameters."""

    num_data: int
    num_inducing: int
    elbo: Num
    hyperparameters: dict[str, Any]


class GridOut(BaseModel):
    """A GP posterior on an angular grid: rows are elevations (lowest first), columns azimuths."""

    azimuth: list[float]
    elevation: list[float]
    mean: list[list[Num]]
    var: list[list[Num]] | None


class SurfacesOut(BaseModel):
    """The predicted surfaces: S_mu_g / S_sigma_g (surface), the V_th and LNP grids, free cells, N-SGP, D-SGP."""

    surface: GridOut
    threshold_grid: GridOut
    lnp_grid: GridOut
    free: list[list[bool]] = Field(description="LNP grid cells with variance above V_th")
    n_grid: GridOut | None
    d_grid: GridOut | None


class ResultOut(BaseModel):
    """Everything the workbench reports of one frame's run."""

    frame_index: int
    stamp: float = Field(description="frame stamp, s")
    mode: str
    mode_used: str
    selected: SelectionOut | None
    command: CommandOut
    goal_xy: list[float] = Field(description="world goal, m")
    v_th: Num = Field(description="variance threshold V_th")
    timings: dict[str, float] = Field(description="ms spent in each stage this run (0 when cached)")
    total_ms: float
    recomputed: dict[str, bool]
    warnings: list[str]
    g_gp: GPOut
    n_gp: GPOut | None
    d_gp: GPOut | None
    lnps: str | None = Field(description="which set the selection indexes: 'g_lnps', 'vg_lnps' or 'v_lnps'")
    g_lnps: LNPSetOut
    vg_lnps: LNPSetOut | None
    v_lnps: LNPSetOut | None
    surfaces: SurfacesOut | None = None


def _num(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _nums(values: np.ndarray) -> list[Any]:
    """An array (any shape) as nested lists of floats, non-finite values as None."""
    values = np.asarray(values, dtype=np.float64)
    out = values.astype(object)
    out[~np.isfinite(values)] = None
    return out.tolist()


def _column(values: np.ndarray, i: int) -> float | None:
    return _num(values[i]) if i < values.size else None


def lnps_to_dict(lnps: LNPSet) -> dict[str, Any]:
    """An LNPSet as {"kind", "count", "lnps": [...]}, one object per LNP."""
    status, case = lnps.status, lnps.cost_case
    columns = lnps.strip_columns if lnps.strip_columns.shape == (len(lnps), 2) else np.zeros((len(lnps), 2), int)
    items = []
    for i in range(len(lnps)):
        items.append({
            "index": i, "azimuth": float(lnps.azimuth[i]), "elevation": float(lnps.elevation[i]),
            "rho": float(lnps.rho[i]), "xyz_world": [float(v) for v in lnps.xyz_world[i]],
            "in_fov": bool(lnps.in_fov[i]), "navigable": bool(lnps.navigable[i]), "status": str(status[i]),
            "nav_score": _column(lnps.nav_score, i), "strip_columns": [int(c) for c in columns[i]],
            "costed_as": str(case[i]), "c_g": _column(lnps.c_g, i), "cost": _column(lnps.cost, i),
            "term_dst": _column(lnps.term_dst, i), "term_dir": _column(lnps.term_dir, i),
            "term_elv": _column(lnps.term_elv, i),
        })
    return {"kind": lnps.kind, "count": len(lnps), "lnps": items}


def selection_to_dict(selection: Selection | None) -> dict[str, Any] | None:
    """The selection as a dict (None stays None)."""
    if selection is None:
        return None
    return {"kind": selection.kind, "index": selection.index, "azimuth": float(selection.azimuth),
            "elevation": float(selection.elevation), "rho": float(selection.rho),
            "xyz_world": _nums(selection.xyz_world), "cost": _num(selection.cost), "reason": selection.reason}


def command_to_dict(command: Command) -> dict[str, Any]:
    """The command as {"v": m/s, "w": rad/s, "clipped"}."""
    return {"v": float(command.v), "w": float(command.w), "clipped": bool(command.clipped)}


def _gp(summary: GPSummary | None) -> dict[str, Any] | None:
    if summary is None:
        return None
    hyper = {k: list(v) if isinstance(v, tuple) else v for k, v in summary.hyperparameters.items()}
    return {"num_data": int(summary.num_data), "num_inducing": int(summary.num_inducing),
            "elbo": _num(summary.elbo), "hyperparameters": hyper}


def grid_to_dict(grid: GridPrediction | None) -> dict[str, Any] | None:
    """A grid prediction as axes and (rows, cols) nested lists."""
    if grid is None:
        return None
    return {"azimuth": _nums(grid.azimuth), "elevation": _nums(grid.elevation), "mean": _nums(grid.mean),
            "var": None if grid.var is None else _nums(grid.var)}


def _which_set(result: FrameResult) -> str | None:
    for name in ("vg_lnps", "v_lnps", "g_lnps"):
        if result.lnps is not None and getattr(result, name) is result.lnps:
            return name
    return None


def result_to_dict(result: FrameResult, *, surfaces: bool = False) -> dict[str, Any]:
    """The JSON-safe dict of one result (schema: ResultOut); `surfaces` adds the grids as arrays."""
    out: dict[str, Any] = {
        "frame_index": int(result.frame.index), "stamp": float(result.frame.stamp), "mode": result.mode,
        "mode_used": result.mode_used, "selected": selection_to_dict(result.selected),
        "command": command_to_dict(result.command), "goal_xy": [float(v) for v in result.goal_xy],
        "v_th": _num(result.v_th), "timings": {k: float(v) for k, v in result.timings.items()},
        "total_ms": float(result.total_ms), "recomputed": dict(result.recomputed),
        "warnings": list(result.warnings), "g_gp": _gp(result.g_gp), "n_gp": _gp(result.n_gp),
        "d_gp": _gp(result.d_gp), "lnps": _which_set(result), "g_lnps": lnps_to_dict(result.g_lnps),
        "vg_lnps": None if result.vg_lnps is None else lnps_to_dict(result.vg_lnps),
        "v_lnps": None if result.v_lnps is None else lnps_to_dict(result.v_lnps),
        "surfaces": None,
    }
    if surfaces:
        out["surfaces"] = {
            "surface": grid_to_dict(result.surface), "threshold_grid": grid_to_dict(result.threshold_grid),
            "lnp_grid": grid_to_dict(result.lnp_grid), "free": np.asarray(result.free, bool).tolist(),
            "n_grid": grid_to_dict(result.n_grid), "d_grid": grid_to_dict(result.d_grid),
        }
    return out


def frame_summary(result: FrameResult) -> dict[str, Any]:
    """The per-frame line of `vgnav run --json`: index, selection, command, timings (and warnings)."""
    return {"index": int(result.frame.index), "stamp": float(result.frame.stamp), "mode_used": result.mode_used,
            "selected": selection_to_dict(result.selected), "command": command_to_dict(result.command),
            "timings": {k: float(v) for k, v in result.timings.items()}, "total_ms": float(result.total_ms),
            "lnps": len(result.lnps) if result.lnps is not None else 0, "warnings": list(result.warnings)}
