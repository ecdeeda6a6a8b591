"""Presets by name: a method's procedure as dotted-path changes over the reference defaults (`Config()`).

    reference       the node's procedure (vg_nav_node.py as it runs): the defaults, no changes
    before_issue22  the workbench's readings before issue 22 (main 9e5ba7e), to reproduce the tables made then
    evidence        the evidence-aware planner (ours, issue 23): ground memory, LNPs judged along their corridor,
                    route and commitment, turn in place beyond 0.5 rad (docs/evidence_nav.md)

A preset names *how* the method is computed (which strip, which angle frame, ...), not tuned values. Applying
one (`apply_preset`) sets every procedure path, i.e. `PROCEDURE` and every path some preset changes, to that
preset's value and keeps every other value of the config it is applied to: `--preset reference` returns a tuned
config to the node's procedure and keeps its k_nav. The CLI (`--preset NAME`), the workbench's Presets panel
and the REST API (`GET /api/presets`, `POST /api/presets/{name}`) all read `PRESETS`.

To add one, add an entry to `PRESETS`: a name (letters, digits, _), one line of help and its changes; a test
builds every preset and checks that it differs from `reference` only where it says. This module imports no
engine code (it is read for `vgnav --help`); the functions import the config model when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .errors import ConfigError

if TYPE_CHECKING:
    from .config import Config


@dataclass(frozen=True)
class Preset:
    """A named procedure: one line of help and the dotted-path changes it makes over `Config()`."""

    name: str
    help: str
    changes: dict[str, Any] = field(default_factory=dict)


# Where our reading of the method can differ from the node's (docs/node_exact.md names each one's source line).
# Their defaults are the node's; `before_issue22` holds the readings the workbench had before.
PROCEDURE: tuple[str, ...] = (
    "geometry.far_points", "geometry.r_min_m", "geometry.azimuth_stride", "geometry.seam_margin_rad",
    "geometry.input_decimals", "geometry.threshold_grid.azimuth_end_rad", "geometry.lnp_rule", "geometry.lnp_range",
    "geometry.inducing", "geometry.fit_every_frame", "geometry.var_threshold_mode",
    "visual.segmenter.red_blue_swapped", "visual.image_downsample", "visual.angle_frame", "visual.cloud_range_origin",
    "visual.cloud_r_min_m", "visual.cloud_r_max_m", "visual.cloud_stride", "visual.n_inducing",
    "visual.grid.azimuth_end",
    "visual.lnp_navigability", "visual.strip_columns", "visual.strip_width_columns",
    "visual.full_strip_as_outside_fov", "visual.score_at_threshold",
    "planner.distance_term", "planner.planar_pose", "planner.scale_by_weight_sum", "planner.tie_break",
    "planner.normalisation", "planner.goal_mode_camera_check", "planner.goal_mode_needs_lnp", "planner.goal_free_range",
)

_BEFORE_ISSUE22: dict[str, Any] = {
    "geometry.far_points": "free", "geometry.r_min_m": 0.3, "geometry.azimuth_stride": 3,
    "geometry.seam_margin_rad": 0.3, "geometry.input_decimals": 16, "geometry.threshold_grid.azimuth_end_rad": math.pi,
    "geometry.lnp_rule": "lowest_free",
    "visual.segmenter.red_blue_swapped": False, "visual.image_downsample": 1, "visual.angle_frame": "lidar",
    "visual.cloud_range_origin": "lidar", "visual.cloud_r_max_m": 8.0, "visual.grid.azimuth_end": "inclusive",
    "visual.strip_columns": "own_azimuth", "visual.full_strip_as_outside_fov": False,
    "visual.score_at_threshold": "non_navigable",
    "planner.distance_term": "rho_plus_distance", "planner.planar_pose": False, "planner.scale_by_weight_sum": True,
    "planner.tie_break": "c_g", "planner.goal_mode_camera_check": True, "planner.goal_mode_needs_lnp": False,
    "planner.goal_free_range": "surface_grid",
}

# The evidence-aware planner (core/evidence) over the node's procedure; its own values (evidence.memory, .judge,
# .route) are tuned values, kept by every preset; these two switch it on and set the motion law it drives with.
_EVIDENCE: dict[str, Any] = {"evidence.enabled": True, "motion.turn_in_place_rad": 0.5}

PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("reference", "the node's procedure, as vg_nav_node.py runs it (the defaults)"),
    Preset("before_issue22", "the workbench's readings before issue 22 (main 9e5ba7e), for the tables made then",
           _BEFORE_ISSUE22),
    Preset("evidence", "ours (issue 23): ground memory of labels and heights, LNPs judged along their corridor, "
                       "a route round mud and obstacles, turn in place beyond 0.5 rad (docs/evidence_nav.md)",
           _EVIDENCE),
)}
DEFAULT_PRESET = "reference"


def preset_names() -> tuple[str, ...]:
    """The presets' names, the default first."""
    return tuple(PRESETS)


def preset_help() -> str:
    """'NAME: line; NAME: line' of every preset, for a command's --help."""
    return "; ".join(f"{p.name}: {p.help}" for p in PRESETS.values())


def get_preset(name: str) -> Preset:
    """The preset called `name`; ConfigError naming the known ones."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name]


def procedure_paths() -> tuple[str, ...]:
    """The paths a preset sets: PROCEDURE and every path some preset changes, in that order."""
    extra = [path for p in PRESETS.values() for path in p.changes if path not in PROCEDURE]
    return (*PROCEDURE, *dict.fromkeys(extra))


def preset_config(name: str) -> Config:
    """The reference defaults with preset `name`'s changes."""
    from .config import Config, with_changes

    changes = get_preset(name).changes
    return with_changes(Config(), changes) if changes else Config()


def apply_preset(config: Config, name: str) -> Config:
    """`config` with every procedure path (see `procedure_paths`) set to preset `name`'s value; every other value
    kept. ConfigError when the result is not valid (e.g. the node's G-LNP patterns on a config's own LNP grid)."""
    from .config import get_path, with_changes

    target = preset_config(name)
    return with_changes(config, {path: get_path(target, path) for path in procedure_paths()})


def procedure_diff(config: Config, name: str = DEFAULT_PRESET) -> dict[str, tuple[Any, Any]]:
    """{path: (preset's value, config's value)} for each procedure path where `config` differs from preset `name`."""
    from .config import get_path

    target = preset_config(name)
    return {path: (get_path(target, path), get_path(config, path)) for path in procedure_paths()
            if get_path(config, path) != get_path(target, path)}


def matching_preset(config: Config) -> str | None:
    """The name of the first preset whose procedure `config` follows in every procedure path, or None."""
    return next((name for name in PRESETS if not procedure_diff(config, name)), None)
