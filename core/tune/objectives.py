"""What a configuration scores over its trials: success, mud and slope rates, path length; the study's objectives.

Over the n trials of one configuration (every scenario x every seed):

    success_rate = #(reached the goal and never entered mud or high slope) / n
    mud_rate     = #(entered mud) / n
    slope_rate   = #(entered ground steeper than sim.high_slope_deg) / n
    path_m       = mean horizontal path length (m) of the successful trials; None when none succeeded

A single-objective study maximises success first and breaks ties by the shorter path:

    score = success_rate - s / (n + 1),   s = path_m / (path_m + PATH_SCALE_M) in [0, 1) (1 when none succeeded)

where one more success (+1/n) always outweighs any path difference (< 1/(n + 1)). A Pareto study keeps four
objectives: success_rate (max), mud_rate (min), slope_rate (min), path_m (min; a configuration none of whose
trials succeeded scores NO_PATH_M, longer than any path, so it is dominated on path by every successful one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

Objectives = Literal["success", "pareto"]
OBJECTIVES: tuple[str, ...] = ("success", "pareto")
PATH_SCALE_M = 100.0      # m: the path length that maps to s = 0.5 in the tie break
NO_PATH_M = 1e6           # m: the path objective of a configuration without a successful trial (Pareto studies)


@dataclass(frozen=True)
class TrialOutcome:
    """What one sim trial of a configuration did: its outcome, the events, its path (m) and time (s, simulated)."""

    scenario: str
    index: int
    seed: int
    outcome: str              # "goal", "stuck" or "time limit" (core/sim/loop.py)
    mud: bool
    high_slope: bool
    path_m: float
    time_s: float
    profile: dict[str, float] | None = field(default=None, compare=False)   # s by part (core/sim/profile.py)

    @property
    def success(self) -> bool:
        """Reached the goal without entering mud or high slope."""
        return self.outcome == "goal" and not self.mud and not self.high_slope

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields, without the profile (a configuration keeps its trials' total)."""
        data = asdict(self)
        del data["profile"]
        return data


@dataclass(frozen=True)
class Metrics:
    """A configuration's rates (0..1) over its trials and the mean path (m) of its successful trials."""

    trials: int
    success_rate: float
    mud_rate: float
    slope_rate: float
    path_m: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self)


def metrics(outcomes: Sequence[TrialOutcome]) -> Metrics:
    """The metrics of one configuration's trials (at least one)."""
    n = len(outcomes)
    if n == 0:
        raise ValueError("metrics of no trials")
    good = [o.path_m for o in outcomes if o.success]
    return Metrics(trials=n, success_rate=len(good) / n, mud_rate=sum(o.mud for o in outcomes) / n,
                   slope_rate=sum(o.high_slope for o in outcomes) / n,
                   path_m=sum(good) / len(good) if good else None)


def directions(objectives: str) -> list[str]:
    """Optuna's directions of a study's objectives ('success' or 'pareto')."""
    if objectives == "success":
        return ["maximize"]
    if objectives == "pareto":
        return ["maximize", "minimize", "minimize", "minimize"]
    raise ValueError(f"unknown objectives {objectives!r}")


def score(m: Metrics) -> float:
    """The single-objective value: success rate, less a tie break by path below one success's worth."""
    share = 1.0 if m.path_m is None else m.path_m / (m.path_m + PATH_SCALE_M)
    return m.success_rate - share / (m.trials + 1)


def values(m: Metrics, objectives: str) -> list[float]:
    """The values Optuna is told for a configuration, in the order of `directions(objectives)`."""
    if objectives == "success":
        return [score(m)]
    return [m.success_rate, m.mud_rate, m.slope_rate, NO_PATH_M if m.path_m is None else m.path_m]


def rank_key(m: Metrics) -> tuple[float, float, float, float]:
    """Sort key, best first: the higher success rate, then the shorter path, then less mud, then less slope.

    The first configuration in this order is on the Pareto front too: nothing is better on every objective."""
    return -m.success_rate, math.inf if m.path_m is None else m.path_m, m.mud_rate, m.slope_rate
