"""Clicking an LNP: which one the click ray meant, and its numbers (a, b, rho, each cost term, navigability, the
strip's row counts, what lay along its line)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from core.lnp import LNPSet

from .line_layers import runs_text

if TYPE_CHECKING:
    from core.result import FrameResult

    from .line_layers import LineEvidence
    from .strip_layers import StripCounts

PICK_RADIUS_M = 0.6   # a click ray passing farther than this from every LNP picks none


def nearest_on_ray(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> int | None:
    """Index of the point (world, m) nearest to the ray origin + t direction (t > 0), or None if none is close."""
    if points.shape[0] == 0:
        return None
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    rel = points - np.asarray(origin, np.float64)
    t = rel @ d
    dist = np.linalg.norm(rel - t[:, None] * d, axis=1)
    dist[t <= 0] = np.inf
    best = int(np.argmin(dist))
    return best if dist[best] <= PICK_RADIUS_M else None


def evidence_rows(strip: StripCounts | None, evidence: LineEvidence | None,
                  result: FrameResult) -> list[tuple[str, str]]:
    """Inspector rows of a strip's counts (columns, navigable and camera-supported rows against the threshold) and
    of what the camera (and the world) showed along the LNP's line."""
    rows: list[tuple[str, str]] = []
    if strip is not None:
        grid = result.n_grid
        a0, a1 = grid.azimuth[strip.columns[[0, -1]]]
        rel = ">" if strip.navigable_rows > strip.threshold else "<="
        rows += [("strip columns", f"{strip.columns.size} of {grid.azimuth.size}: a {a0:+.2f} .. {a1:+.2f} rad"),
                 ("navigable rows (score)", f"{strip.navigable_rows:.2f} of {strip.rows} {rel} {strip.threshold:g}"),
                 ("rows with camera data", f"{strip.supported_rows:.2f} (within "
                                           f"{result.config.visual.support_radius_rad:g} rad)"),
                 ("navigable rows with data", f"{strip.supported_nav_rows:.2f}")]
    if evidence is not None and evidence.camera is not None:
        rows.append(("camera along the line", runs_text(evidence.camera.intervals())))
    if evidence is not None and evidence.truth is not None:
        rows.append(("world along the line", runs_text(evidence.truth.intervals())))
    return rows


def describe_lnp(lnps: LNPSet, index: int, *, selected: bool, mode: str,
                 extra: Sequence[tuple[str, str]] = ()) -> str:
    """A markdown table of one LNP's numbers: position, the normalised cost terms, C_g, the mode's cost, and the
    `extra` rows (label, text) after them."""
    i = index
    status = str(lnps.status[i]) if lnps.kind != "G" else "geometry only"
    score = lnps.nav_score[i]
    rows = [
        ("a (azimuth)", f"{lnps.azimuth[i]:+.3f} rad"),
        ("b (elevation)", f"{lnps.elevation[i]:+.3f} rad"),
        ("rho", f"{lnps.rho[i]:.2f} m"),
        ("world x, y, z", ", ".join(f"{v:.2f}" for v in lnps.xyz_world[i]) + " m"),
        ("status", status),
        ("navigability score", "-" if not np.isfinite(score) else f"{score:.2f}"),
    ]
    if lnps.c_g.size:
        rows += [("d_tg term (norm.)", f"{lnps.term_dst[i]:.3f}"), ("\\|a\\| term (norm.)", f"{lnps.term_dir[i]:.3f}"),
                 ("\\|b\\| term (norm.)", f"{lnps.term_elv[i]:.3f}"), ("C_g", f"{lnps.c_g[i]:.3f}"),
                 (f"cost ({'C_' + lnps.kind.lower() if lnps.kind != 'G' else 'C_g'})", f"{lnps.cost[i]:.3f}")]
        rank = int((lnps.cost < lnps.cost[i]).sum()) + 1
        rows.append(("rank", f"{rank} of {len(lnps)}"))
    rows += list(extra)
    head = f"**{lnps.kind}-LNP {i}**" + (" - selected" if selected else "") + f" ({mode}-Nav)"
    return head + "\n\n| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
