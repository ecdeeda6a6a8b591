"""The world's truth along a line (simulation only): mud and high slope under each sample of a `Line`.

`core.line_evidence` gives what the camera labelled along the same line; the workbench draws both side by side
and `vgnav sim --trace` lists the mud intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..line_evidence import Line, runs
from .world import World


@dataclass(frozen=True)
class TruthAlong:
    """Per sample of a line: terrain height z (m), mud (bool), slope (deg) and the high-slope limit (deg)."""

    line: Line
    z: np.ndarray
    mud: np.ndarray
    slope_deg: np.ndarray
    high_slope_deg: float

    @property
    def kind(self) -> np.ndarray:
        """(n,) str per sample: 'mud', 'high slope' or 'clear' (mud wins where both hold)."""
        return np.where(self.mud, "mud", np.where(self.slope_deg > self.high_slope_deg, "high slope", "clear"))

    def intervals(self, *, of: str | None = None) -> list[tuple[float, float, str]]:
        """Runs of samples of one kind: (from m, to m, kind), only those of kind `of` when given."""
        s = self.line.s
        return [(round(float(s[a]), 3), round(float(s[b - 1]), 3), str(k)) for a, b, k in runs(self.kind)
                if of is None or k == of]


def truth_along(world: World, line: Line, *, high_slope_deg: float) -> TruthAlong:
    """Mud, slope (deg) and height (m) of the world under every sample of `line`."""
    xy = line.xy()
    x, y = xy[:, 0], xy[:, 1]
    return TruthAlong(line, np.asarray(world.height(x, y), float), np.asarray(world.in_mud(x, y), bool),
                      np.asarray(world.slope_deg(x, y), float), high_slope_deg)
