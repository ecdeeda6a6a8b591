"""Local navigation points (LNPs), the selected one and the motion command: the engine's planning outputs."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np

from .transforms import apply, from_spherical


class StripCounts(Protocol):
    """What a VG strip test leaves for its camera-supported row counts (core.visual.StripSupport)."""

    @property
    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(k,) supported rows and (k,) navigable supported rows per strip (NaN outside the FoV)."""
        ...


@dataclass(frozen=True)
class LNPSet:
    """A set of k LNPs g_i = (a_i, b_i, rho_i) in the LiDAR frame, with the flags and costs of each.

    `in_fov`/`navigable`/`nav_score` are filled by the visual side (VG and V), the strip's supported rows by the
    VG strip test (empty otherwise, NaN outside the FoV), `c_g`, `cost` and the normalised terms by the planner.
    `cost` is the mode's cost (C_g, C_v or C_vg).
    """

    kind: Literal["G", "VG", "V"]
    azimuth: np.ndarray            # (k,) rad
    elevation: np.ndarray          # (k,) rad
    rho: np.ndarray                # (k,) m
    xyz_lidar: np.ndarray          # (k, 3) m, LiDAR frame
    xyz_world: np.ndarray          # (k, 3) m, world frame
    in_fov: np.ndarray             # (k,) bool: inside the camera's field of view
    navigable: np.ndarray          # (k,) bool: visually navigable (True outside the FoV or without camera)
    nav_score: np.ndarray          # (k,) navigable rows of the strip, or N-SGP mean (point test); NaN if none
    # (k, 2) int64 [first, stop): the N-SGP grid columns (indices into FrameResult.n_grid.azimuth) whose navigable
    # row counts make each LNP's strip score; [0, 0) outside the FoV, with the point test, and for G- and V-LNPs
    strip_columns: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    # (k,) str: the C_vg case that costs each VG-LNP ('navigable', 'non-navigable', 'outside-fov' or 'undecided' =
    # cost 0, the node's score at its threshold); empty: taken from in_fov and navigable (see `cost_case`)
    costed_as: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    term_dst: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (k,) normalised d_tg
    term_dir: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (k,) normalised |a|
    term_elv: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (k,) normalised |b|
    c_g: np.ndarray = field(default_factory=lambda: np.zeros(0))        # (k,) go-to-goal cost C_g
    cost: np.ndarray = field(default_factory=lambda: np.zeros(0))       # (k,) the mode's cost
    # what the VG strips' camera-supported row counts are made of (core.visual.StripSupport), None otherwise;
    # `supported_rows` / `supported_nav_rows` count them when first read
    strip_support: StripCounts | None = None

    def __len__(self) -> int:
        return int(self.azimuth.size)

    @property
    def supported_rows(self) -> np.ndarray:
        """(k,) the strip's rows with camera data (strip mean; NaN outside the FoV); empty without a VG strip test."""
        return np.zeros(0) if self.strip_support is None else self.strip_support.counts[0]

    @property
    def supported_nav_rows(self) -> np.ndarray:
        """(k,) of the strip's camera-supported rows, the navigable ones (as `supported_rows`)."""
        return np.zeros(0) if self.strip_support is None else self.strip_support.counts[1]

    def with_(self, **changes: object) -> LNPSet:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    @property
    def cost_case(self) -> np.ndarray:
        """(k,) str: the C_vg case of each LNP: `costed_as` when the visual side set it, else its status."""
        return self.costed_as if self.costed_as.size == len(self) else self.status

    @property
    def status(self) -> np.ndarray:
        """(k,) str: 'navigable', 'non-navigable' or 'outside-fov' for each LNP."""
        return np.where(~self.in_fov, "outside-fov", np.where(self.navigable, "navigable", "non-navigable"))


def make_lnps(kind: Literal["G", "VG", "V"], azimuth: np.ndarray, elevation: np.ndarray, rho: np.ndarray,
              T_world_lidar: np.ndarray) -> LNPSet:
    """An LNPSet from spherical LiDAR-frame coordinates (rad, rad, m), flags at their G-Nav defaults."""
    azimuth, elevation, rho = (np.asarray(v, dtype=np.float64) for v in (azimuth, elevation, rho))
    xyz = from_spherical(azimuth, elevation, rho).reshape(-1, 3)
    k = azimuth.size
    return LNPSet(kind=kind, azimuth=azimuth, elevation=elevation, rho=rho, xyz_lidar=xyz,
                  xyz_world=apply(T_world_lidar, xyz), in_fov=np.zeros(k, bool), navigable=np.ones(k, bool),
                  nav_score=np.full(k, np.nan), strip_columns=np.zeros((k, 2), np.int64))


@dataclass(frozen=True)
class Selection:
    """What the planner chose: an LNP, the goal itself (goal mode), a point of a route (the evidence-aware
    planner's route or a target it keeps), nothing, or 'reached'."""

    kind: Literal["lnp", "goal", "route", "none", "reached"]
    index: int | None          # into the mode's LNPSet when kind == "lnp"
    azimuth: float             # rad, LiDAR frame
    elevation: float           # rad
    rho: float                 # m
    xyz_world: np.ndarray      # (3,) m
    cost: float
    reason: str                # one line: why this was chosen

    @property
    def moves(self) -> bool:
        """True when the selection is a target to drive to (an LNP, the goal or a route point)."""
        return self.kind in ("lnp", "goal", "route")


@dataclass(frozen=True)
class Command:
    """Motion command: linear speed v (m/s) and angular speed w (rad/s, positive turns left)."""

    v: float
    w: float
    clipped: bool = False      # True when a limit changed the paper's law's value
