"""How a traced trial met what blocks it: its spells of contact with obstacle faces, and a verdict on the end.

A control period is in contact when the robot's clearance (core/sim/robot.py `Jackal.clearance`: to the
nearest obstacle footprint or the map edge, less its clearance radius) is under `CONTACT_TOL_M`; runs of such
periods less than `GAP_S` apart make one spell. Per spell: the obstacle (the nearest footprint, or the map
edge), the outward normal of its face where the spell began (world deg), the path slid, the span of positions
along the face and the reversals of the motion along it (each a turn back by more than `REVERSAL_M`), and how
often the selected target (the plans' ray from the LiDAR, core/sim/trace.py) switched from one end of the face
to the other. The verdict (`CONTACT_VERDICTS`) is on the trial's end: reached, pressed against the face (stuck
or creeping there at the time limit), shuttles along the face (time limit, reversing along it), or ended away
from any obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .contact import clearance_normal
from .robot import Jackal
from .world import World

if TYPE_CHECKING:
    from .trials import TrialResult


class Plan(Protocol):
    """What the verdict reads of a plan (core/sim/trace.py `PlanRecord`): when, where, and the selected ray."""

    time_s: float
    x_m: float
    y_m: float
    heading_deg: float | None       # world heading from the LiDAR toward the selected point; None: no selection

CONTACT_TOL_M = 0.03       # a substep (2 cm) and a little: the robot is at its clearance
GAP_S = 1.0                # contact periods this close together are one spell
REVERSAL_M = 0.05          # a turn back along the face larger than this is a reversal

CONTACT_VERDICTS = {
    "reached": "reached the goal",
    "pressed": "pressed against the face",
    "shuttles": "shuttles along the face",
    "stuck_free": "stuck away from any obstacle",
    "time_limit_free": "time limit away from any obstacle",
}


@dataclass(frozen=True)
class ContactSpell:
    """One spell of contact: times s, the obstacle and its face's outward normal (world deg), motion along it m."""

    start_s: float
    end_s: float
    obstacle: str                   # its name (core/sim/world.py `obstacle_names`), or "map edge"
    face_deg: float                 # outward normal of the face where the spell began
    slid_m: float                   # path driven during the spell
    span_m: float                   # extent of the positions along the face
    reversals: int                  # turns back along the face by more than REVERSAL_M
    plans: int                      # plans made during the spell
    target_switches: int            # times the selected target moved from one end of the face to the other


@dataclass(frozen=True)
class ContactReport:
    """The trial's contact spells and the verdict on its end."""

    spells: list[ContactSpell]
    category: str                   # a key of CONTACT_VERDICTS
    verdict: str                    # one line with its figures


def _along(normal: tuple[float, float] | None) -> np.ndarray:
    """The face's tangent (the normal turned +90 deg), zero where there is no normal."""
    return np.zeros(2) if normal is None else np.array([-normal[1], normal[0]])


def _reversals(positions: np.ndarray) -> int:
    """Turns back by more than REVERSAL_M in a 1-D sequence of positions along a face (m)."""
    count, direction, extreme = 0, 0, float(positions[0])
    for p in positions[1:]:
        if direction == 0:
            if abs(p - extreme) > REVERSAL_M:                 # the first definite direction
                direction, extreme = (1 if p > extreme else -1), p
        elif (p - extreme) * direction > 0:                   # farther the same way
            extreme = p
        elif abs(p - extreme) > REVERSAL_M:                   # back by more than REVERSAL_M
            count, direction, extreme = count + 1, -direction, p
    return count


def _nearest(world: World, jackal: Jackal, x: float, y: float) -> str:
    x0, x1, y0, y1 = world.bounds
    edge = min(x - x0, x1 - x, y - y0, y1 - y)
    names = world.obstacle_names()
    if not names:
        return "map edge"
    clearances = np.asarray(world.obstacle_clearances(x, y))
    k = int(np.argmin(clearances))
    return names[k] if clearances[k] <= edge else "map edge"


def contact_spells(result: TrialResult, plans: Sequence[Plan], world: World, jackal: Jackal) -> list[ContactSpell]:
    """The contact spells of a trial (its trajectory rows t, x, y, yaw) with the plans made during each."""
    t, xy = result.trajectory[:, 0], result.trajectory[:, 1:3]
    touching = np.flatnonzero(np.asarray(jackal.clearance(xy[:, 0], xy[:, 1])) < CONTACT_TOL_M)
    if touching.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t[touching]) > GAP_S)
    spells = []
    for rows in np.split(touching, breaks + 1):
        a, b = int(rows[0]), int(rows[-1])
        span = slice(a, b + 1)
        tangents = np.array([_along(clearance_normal(jackal, *p)) for p in xy[span]])
        steps = np.diff(xy[span], axis=0)
        along = np.concatenate([[0.0], np.cumsum((steps * tangents[:-1]).sum(-1))])
        names = [_nearest(world, jackal, *p) for p in xy[rows]]
        normal = clearance_normal(jackal, *xy[a])
        during = [p for p in plans if t[a] <= p.time_s <= t[b] and p.heading_deg is not None]
        sides = [np.sign(_along(clearance_normal(jackal, p.x_m, p.y_m))
                         @ (math.cos(math.radians(p.heading_deg)), math.sin(math.radians(p.heading_deg))))
                 for p in during]
        sides = [s for s in sides if s != 0]
        spells.append(ContactSpell(
            start_s=round(float(t[a]), 4), end_s=round(float(t[b]), 4), obstacle=max(set(names), key=names.count),
            face_deg=round(math.degrees(math.atan2(normal[1], normal[0])), 1) if normal else math.nan,
            slid_m=round(float(np.hypot(*steps.T).sum()), 3), span_m=round(float(np.ptp(along)), 3),
            reversals=_reversals(along), plans=len(during),
            target_switches=int(sum(s != r for s, r in pairwise(sides)))))
    return spells


def contact_report(result: TrialResult, plans: Sequence[Plan], world: World, jackal: Jackal) -> ContactReport:
    """The spells of a trial and the verdict on how it ended (see the module docstring)."""
    spells = contact_spells(result, plans, world, jackal)
    end = float(result.trajectory[-1, 0])
    last = spells[-1] if spells and spells[-1].end_s >= end - GAP_S else None
    touched = f"{len(spells)} contact spell{'' if len(spells) == 1 else 's'}"
    if result.outcome == "goal":
        slid = sum(s.slid_m for s in spells)
        how = f"after {touched}, {slid:.1f} m slid along faces" if spells else "without touching anything"
        return ContactReport(spells, "reached", f"{CONTACT_VERDICTS['reached']} {how}")
    if last is None:
        key = "stuck_free" if result.outcome == "stuck" else "time_limit_free"
        return ContactReport(spells, key, f"{CONTACT_VERDICTS[key]} ({touched} before)")
    face = f" of {last.obstacle} (normal {last.face_deg:.0f} deg)"
    targets = f"the selected target switched ends {last.target_switches} times in {last.plans} plans"
    if result.outcome == "time limit" and last.reversals >= 2:
        return ContactReport(spells, "shuttles", (
            f"{CONTACT_VERDICTS['shuttles']}{face}: {last.reversals} reversals over {last.span_m:.1f} m in "
            f"{last.end_s - last.start_s:.0f} s of contact, to the time limit; {targets}"))
    ending = "until the stuck rule held" if result.outcome == "stuck" else "to the time limit"
    return ContactReport(spells, "pressed", (
        f"{CONTACT_VERDICTS['pressed']}{face} for the last {last.end_s - last.start_s:.1f} s, moving "
        f"{last.span_m:.2f} m along it, {ending}; {targets}"))


def format_contact(report: ContactReport) -> list[str]:
    """The human lines: one per spell, then the verdict."""
    lines = []
    if report.spells:
        lines.append("contact: spell  from s   to s  obstacle             face deg  slid m  span m  reversals  "
                     "plans  target switches")
        for n, s in enumerate(report.spells, start=1):
            lines.append(f"         {n:5d} {s.start_s:7.1f} {s.end_s:6.1f}  {s.obstacle[:20]:<20} {s.face_deg:8.0f} "
                         f"{s.slid_m:7.2f} {s.span_m:7.2f} {s.reversals:10d} {s.plans:6d} {s.target_switches:16d}")
    lines.append(f"contact verdict: {report.verdict}")
    return lines
