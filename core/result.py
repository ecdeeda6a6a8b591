"""What one run of the pipeline hands out: every intermediate of a frame, for drawing, and its timings.

This is the contract `app/` reads: the scene layers, the panels, the JSON results and the CLI all take a
`FrameResult`, and the fitted SGPs appear in it only as a `GPSummary`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from . import geometry, planner, visual
from .config import Config
from .frame import Frame
from .grids import GridPrediction
from .lnp import Command, LNPSet, Selection

if TYPE_CHECKING:
    from .evidence import EvidencePlan, PlannerState
    from .sgp import SGPR


@dataclass(frozen=True)
class GPSummary:
    """What the workbench shows of a fitted SGP; its ELBO is evaluated when first read (the drawing, the panels and
    the JSON read it, a trial's plans do not)."""

    num_data: int
    num_inducing: int
    inducing_points: np.ndarray   # (M, 2) [a, b] rad
    hyperparameters: dict[str, Any]
    gp: SGPR | None = field(default=None, repr=False, compare=False)   # the fitted model the ELBO is read from

    @cached_property
    def elbo(self) -> float:
        """The collapsed evidence lower bound (nats) of the fitted model."""
        if self.gp is None:
            raise ValueError("GPSummary: no fitted model to evaluate the ELBO of")
        return float(self.gp.elbo())

    @classmethod
    def of(cls, gp: SGPR, num_data: int) -> GPSummary:
        """The summary of a fitted `gp` trained on `num_data` points (its ELBO in nats, when first read)."""
        return cls(num_data=num_data, num_inducing=int(gp.num_inducing_used), inducing_points=gp.inducing_points,
                   hyperparameters=dict(gp.hyperparameters), gp=gp)


@dataclass
class FrameResult:
    """Every intermediate of one run, for drawing, plus per-stage wall times (ms) and recompute flags."""

    frame: Frame
    config: Config
    mode: str                                  # the mode asked for
    mode_used: str                             # the mode that ran (VG/V fall back to G without a camera)
    occupancy: geometry.OccupancySurface
    g_gp: GPSummary
    surface: GridPrediction                    # S_mu_g (mean) and S_sigma_g (var) on the display grid
    threshold_grid: GridPrediction             # the grid whose variance statistics set V_th
    lnp_grid: GridPrediction                   # candidate cells of G-LNPs
    v_th: float                                # variance threshold V_th
    free: np.ndarray                           # (rows, cols) bool on the LNP grid: var > V_th
    g_lnps: LNPSet                             # costed as G-LNPs (C_g) whatever the mode
    nav_image: visual.NavImage | None = None
    camera: visual.CameraCloud | None = None
    nav_values: np.ndarray | None = None       # (n,) iota of each camera point
    n_gp: GPSummary | None = None
    n_grid: GridPrediction | None = None       # N-SGP mean on the visual grid (var None)
    n_support: visual.CameraSupport | None = None   # the N-SGP inputs' angular support on that grid
    d_gp: GPSummary | None = None
    d_grid: GridPrediction | None = None       # D-SGP on the visual grid: mean rho_v - r, var
    vg_lnps: LNPSet | None = None              # the G-LNPs judged by the N-SGP, costed with C_vg
    v_lnps: LNPSet | None = None               # V-Nav candidates, costed with C_v
    lnps: LNPSet | None = None                 # the set the selection indexes (the mode's)
    selected: Selection | None = None
    command: Command = field(default_factory=planner.stop)
    goal_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    evidence: EvidencePlan | None = None       # the evidence-aware plan (memory cells, costs, judged LNPs, route)
    state: PlannerState | None = None          # what the next frame's run starts from (None: stateless)
    timings: dict[str, float] = field(default_factory=dict)       # ms spent in each stage this run
    recomputed: dict[str, bool] = field(default_factory=dict)     # False: served from the cache
    warnings: list[str] = field(default_factory=list)
    wall_ms: float = 0.0                                          # wall time of the whole run (ms)

    @property
    def total_ms(self) -> float:
        """Sum of this run's stage times (ms); more than wall_ms when the two chains ran side by side."""
        return float(sum(self.timings.values()))
