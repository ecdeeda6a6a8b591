"""The evidence-aware choice of a target: the judged LNPs, the goal, the route, and the commitment rule.

Over the memory's cost map (core/evidence/route.py) each candidate is costed as the goal reached through it
(core/evidence/judge.py). With ctg_0 the robot's own cost-to-go:

1. the goal itself and every LNP that is not blocked are candidates; the cheapest is taken when its cost exceeds
   ctg_0 by at most lnp_slack_m (the straight way to it is about as good as the best way round);
2. otherwise the route: the farthest route point within lookahead_m whose straight line is open;
3. commitment: the previous target (world point) is kept while it is farther than release_m, its corridor is not
   blocked and the new choice does not cost commit_ratio less than it.

G-Nav plans the same way over geometry alone (no labels: nothing is unseen, mud is not known).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..config import EvidenceParams
from .judge import BLOCKED, JudgedPaths, judge_paths
from .memory import CellStates, GroundMemory, cell_states
from .route import CostMap, cost_map, route_from, route_target


@dataclass(frozen=True)
class Commitment:
    """The target the robot is held to: a world point, what it was, and its cost when chosen."""

    xy: np.ndarray                   # (2,) m
    kind: str                        # "lnp", "route" or "goal"
    cost: float


@dataclass(frozen=True)
class PlannerState:
    """What the evidence planner carries from one frame to the next; `token` names it for the stage cache."""

    memory: GroundMemory | None = None
    commitment: Commitment | None = None
    token: str = ""

    @staticmethod
    def derived(*parts: object) -> str:
        """A token for a state made from these parts (stage keys): the same inputs give the same token."""
        return hashlib.blake2b("|".join(map(str, parts)).encode(), digest_size=8).hexdigest()


@dataclass(frozen=True)
class EvidencePlan:
    """One evidence-aware plan: the cell states, cost map, judged LNPs, route and the chosen target."""

    states: CellStates
    costs: CostMap
    judged: JudgedPaths              # the LNPs' corridors, in the LNP set's order
    route: np.ndarray                # (k, 2) m: the route from the robot (empty when cut off)
    kind: str                        # "lnp", "route", "goal" or "none"
    index: int | None                # the LNP's index when kind == "lnp"
    target_xy: np.ndarray | None     # (2,) m
    cost: float                      # the target's cost (goal through it)
    ctg_robot: float                 # the robot's own cost-to-go
    committed: bool                  # the previous target was kept
    reason: str


def plan_evidence(memory: GroundMemory, lnp_xy: np.ndarray, robot_xy: np.ndarray, goal_xy: np.ndarray,
                  previous: Commitment | None, params: EvidenceParams, *, labels: bool) -> EvidencePlan:
    """Judge the LNPs at `lnp_xy` (k, 2) m, cost the goal, route round what blocks them, apply commitment."""
    r = params.route
    states = cell_states(memory.cells, params.memory)
    costs = cost_map(states, robot_xy, goal_xy, params, labels=labels)
    judged = judge_paths(costs, robot_xy, lnp_xy, params)
    route = route_from(costs, robot_xy)
    ctg0 = float(costs.at(robot_xy[None])[0])
    goal = judge_paths(costs, robot_xy, np.asarray(goal_xy, float)[None], params)
    goal_cost = float(goal.cost[0]) if goal.status[0] != BLOCKED and _inside(costs, goal_xy) else math.inf
    kind, index, target, cost, reason = "none", None, None, math.inf, "no way to the goal over the memory"
    best = int(np.argmin(judged.cost)) if len(judged) else -1
    lnp_cost = float(judged.cost[best]) if best >= 0 else math.inf
    if min(goal_cost, lnp_cost) <= ctg0 + r.lnp_slack_m and math.isfinite(min(goal_cost, lnp_cost)):
        if goal_cost <= lnp_cost:
            kind, target, cost = "goal", np.asarray(goal_xy, float), goal_cost
            reason = f"goal straight ahead costs {goal_cost:.1f} (best way {ctg0:.1f})"
        else:
            kind, index, target, cost = "lnp", best, lnp_xy[best], lnp_cost
            reason = (f"LNP {best} ({judged.status[best]}, {100 * judged.unseen_share[best]:.0f}% unseen) costs "
                      f"{lnp_cost:.1f} (best way {ctg0:.1f})")
    elif len(route) > 1:
        k = route_target(costs, route, robot_xy, r.lookahead_m)
        if k is not None and k > 0:
            kind, target = "route", route[k]
            cost = float(np.hypot(*(target - robot_xy))) + float(costs.at(target[None])[0])
            shown = f"{lnp_cost:.1f}" if math.isfinite(lnp_cost) else "inf"
            reason = f"route round: no LNP within {r.lnp_slack_m:.1f} of the best way {ctg0:.1f} (best LNP {shown})"
    committed = False
    if previous is not None and target is not None and kind != "goal":
        kept = _keep(costs, previous, robot_xy, cost, params)
        if kept is not None:
            kind, index, target, committed = previous.kind, None, previous.xy, True
            reason = f"kept the previous {previous.kind} target (costs {kept:.1f}; the new one {cost:.1f})"
            cost = kept
    return EvidencePlan(states, costs, judged, route, kind, index if not committed else None, target, cost, ctg0,
                        committed, reason)


def _inside(costs: CostMap, xy: np.ndarray) -> bool:
    return bool(costs.grid.cell_of(np.array([xy[0]]), np.array([xy[1]]))[2][0])


def _keep(costs: CostMap, previous: Commitment, robot_xy: np.ndarray, new_cost: float,
          params: EvidenceParams) -> float | None:
    """The previous target's cost now when it is to be kept (see the module's rule 3), else None."""
    r = params.route
    if previous.kind == "goal" or float(np.hypot(*(previous.xy - robot_xy))) <= r.release_m:
        return None
    if not _inside(costs, previous.xy):
        return None
    now = judge_paths(costs, robot_xy, previous.xy[None], params)
    cost = float(now.cost[0])
    if not math.isfinite(cost) or new_cost < (1.0 - r.commit_ratio) * cost:
        return None
    return cost


def commitment_of(plan: EvidencePlan) -> Commitment | None:
    """The commitment the next plan starts from."""
    if plan.target_xy is None or plan.kind == "none":
        return None
    return Commitment(np.asarray(plan.target_xy, float), plan.kind, plan.cost)
