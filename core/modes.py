"""The three navigation modes (paper II-D) as strategies: what each computes, selects from and costs with.

G-Nav selects among G-LNPs by C_g and never reads the camera; VG-Nav among the G-LNPs judged by the N-SGP,
by C_vg; V-Nav among the V-LNPs found on the D-SGP, by C_v (it also judges the G-LNPs, to show them). The
pipeline and the planner look the mode up here instead of testing its name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import planner
from .config import PlannerParams
from .errors import ConfigError
from .lnp import LNPSet


@dataclass(frozen=True)
class Mode:
    """One navigation mode: its stages, the planner's inputs, the LNP set it selects from and its cost."""

    name: str                                            # "G", "VG" or "V" (also the kind of its LNPs)
    stages: tuple[str, ...]                              # the stages it computes (their inputs follow)
    plan_deps: tuple[str, ...]                           # the stages the planner reads in this mode
    lnps: str                                            # the stage (and FrameResult field) it selects from
    cost: Callable[[LNPSet, PlannerParams], LNPSet]      # its cost on top of C_g: C_g, C_vg or C_v
    needs_camera: bool                                   # without camera data it runs as G-Nav
    goal_by_depth: bool                                  # goal mode: clear when in view and nearer than rho_d
    evidence: bool = False                               # plans over the ground memory (core/evidence)


G = Mode("G", stages=("g_lnps",), plan_deps=("g_lnps", "g_predict"), lnps="g_lnps", cost=planner.cost_g,
         needs_camera=False, goal_by_depth=False)
VG = Mode("VG", stages=("vg_lnps",), plan_deps=("vg_lnps", "g_predict", "n_sgp"), lnps="vg_lnps",
          cost=planner.cost_vg, needs_camera=True, goal_by_depth=False)
V = Mode("V", stages=("vg_lnps", "v_lnps"), plan_deps=("v_lnps", "vg_lnps", "g_predict", "n_sgp"), lnps="v_lnps",
         cost=planner.cost_v, needs_camera=True, goal_by_depth=True)
MODES: dict[str, Mode] = {m.name: m for m in (G, VG, V)}
WITHOUT_CAMERA = G   # what a mode that needs the camera runs as on a frame without camera data

# With evidence.enabled, G- and VG-Nav plan over the ground memory (heights; VG also the camera's labels): the
# G-LNPs judged along their corridors, the route and commitment (core/evidence). V-Nav stays the reference's.
_EVIDENCE_PLAN = ("evidence", "g_lnps", "g_predict")
EVIDENCE_MODES: dict[str, Mode] = {
    "G": Mode("G", stages=("g_lnps", "evidence"), plan_deps=_EVIDENCE_PLAN, lnps="g_lnps", cost=planner.cost_g,
              needs_camera=False, goal_by_depth=False, evidence=True),
    "VG": Mode("VG", stages=("g_lnps", "evidence"), plan_deps=_EVIDENCE_PLAN, lnps="vg_lnps", cost=planner.cost_vg,
               needs_camera=True, goal_by_depth=False, evidence=True),
}


def mode_for(name: str, evidence: bool) -> Mode:
    """The mode called `name`, planning over the ground memory when `evidence` (G and VG only)."""
    mode = mode_named(name)
    return EVIDENCE_MODES.get(mode.name, mode) if evidence else mode


def without_camera(mode: Mode) -> Mode:
    """What `mode` runs as on a frame without camera data."""
    return EVIDENCE_MODES["G"] if mode.evidence else WITHOUT_CAMERA


def mode_named(name: str) -> Mode:
    """The mode called `name` (also an LNP set's kind); ConfigError for an unknown one."""
    try:
        return MODES[name]
    except KeyError:
        raise ConfigError(f"unknown mode {name!r}: one of {', '.join(MODES)}") from None
