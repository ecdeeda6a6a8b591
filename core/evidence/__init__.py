"""The evidence-aware planner (ours): a metric ground memory, LNPs judged along their path, a route, commitment.

memory.py  labelled ground and heights in x-y cells of the odometry frame, remembered across frames
route.py   closed cells, per-metre costs, the cost-to-go (Dijkstra) and the route
judge.py   each LNP judged by the corridor the robot drives along to reach it
plan.py    the choice of a target and the commitment rule; the planner state carried between frames
"""

from .judge import BLOCKED, CLEAN, UNKNOWN, JudgedPaths, judge_paths
from .memory import CellGrid, CellStates, GroundMemory, cell_states, observe, remember
from .plan import Commitment, EvidencePlan, PlannerState, commitment_of, plan_evidence
from .route import CostMap, cost_map, route_from

__all__ = ["BLOCKED", "CLEAN", "UNKNOWN", "CellGrid", "CellStates", "Commitment", "CostMap", "EvidencePlan",
           "GroundMemory", "JudgedPaths", "PlannerState", "cell_states", "commitment_of", "cost_map", "judge_paths",
           "observe", "plan_evidence", "remember", "route_from"]
