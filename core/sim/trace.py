"""Why a trial entered mud, and how it met obstacles: one trial rerun as `vgnav sim` runs it, every plan recorded
beside the world's truth.

For every plan the trace keeps the robot's pose and whether it stands in mud (the world's own test), the selected
LNP with the flags, strip score (with the rows of it the camera's data supports), threshold and cost terms the
engine gave it, how many in-FoV LNPs were navigable, and the truth along the selected direction: the world sampled
every `step_m` (m) on a horizontal ray from the LiDAR toward the selected point, out to the farther of its distance
and the camera's range (sim.camera_depth_max_m), as mud intervals (from, to) in m from the LiDAR. The camera's own
view of that strip (|a - a_sel| <= lnp_grid.azimuth_step_rad / 2) is kept too: the nearest and farthest ground it
saw there and where it saw mud. Each mud entry (the base point stepping from grass onto mud) gets a verdict from
the plan whose target the robot was tracking then (`VERDICTS` lists them). The trial's spells of contact with
obstacle faces and a verdict on its end (reached, pressed against the face, shuttles along it) are
core/sim/contact_trace.py's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import Config
from ..errors import ConfigError
from ..line_evidence import Line
from .along import truth_along
from .contact_trace import ContactReport, contact_report, format_contact
from .mesh import WorldScene
from .robot import Jackal
from .trials import TrialResult, TrialSpec, run_trial, trial_threads
from .world import World

if TYPE_CHECKING:
    from ..result import FrameResult

VERDICTS = {
    "no_target": "no target selected yet (the robot stood still or drifted)",
    "goal": "drove straight at the goal (goal selection)",
    "route": "followed a point of the evidence-aware planner's route (or a target it kept)",
    "geometric": "G-Nav: a geometric LNP, no visual test",
    "outside_fov": "selected LNP outside the camera FoV (outside-FoV cost won)",
    "non_navigable": "no navigable LNP: a non-navigable in-FoV LNP (cost 1) won",
    "at_threshold": "a strip scored exactly at the threshold: the node's cost 0 won (visual.score_at_threshold)",
    "unseen_near": "mud nearer than the camera's nearest seen ground",   # and none seen farther in the strip
    "strip_passed": "strip test passed a strip with mud",
    "off_line": "the selected line is mud-free to its LNP; the robot entered mud off it",
}


@dataclass(frozen=True)
class Chosen:
    """The selected target of one plan: angles deg (LiDAR frame), range m, its flags, score and costs."""

    kind: str                       # "lnp" (of the mode's set, VG/V/G), "goal" or "route"
    lnp_kind: str                   # "VG", "V", "G" or "" (goal)
    azimuth_deg: float
    elevation_deg: float
    range_m: float
    distance_m: float               # horizontal, LiDAR to the selected point
    in_fov: bool
    navigable: bool
    nav_score: float | None         # strip score (rows) or N-SGP mean (point test); None outside the FoV
    threshold: float | None         # what the score was judged against
    rows: int | None                # N-SGP grid rows a strip score counts out of (None: point test or none)
    supported_rows: float | None    # of those, rows with camera data (visual.support_radius_rad), strip mean
    supported_nav_rows: float | None    # of the supported rows, navigable ones
    cost: float
    c_g: float | None
    term_dst: float | None
    term_dir: float | None
    term_elv: float | None
    best_in_fov_cost: float | None  # the least cost of a navigable in-FoV LNP, None when there is none
    costed_as: str = ""             # the C_vg case that costed it (LNPSet.costed_as); "" for the goal and G-LNPs


@dataclass(frozen=True)
class PlanRecord:
    """One plan: sim time s, base pose (x m, y m, yaw deg), the truth and what the engine chose."""

    index: int
    time_s: float
    x_m: float
    y_m: float
    yaw_deg: float
    in_mud: bool
    chosen: Chosen | None           # None: no LNP (the last target is kept)
    in_fov_navigable: int
    in_fov_blocked: int
    outside_fov: int
    lidar_xy: tuple[float, float]   # the ray's origin (m, world)
    heading_deg: float | None       # world heading of the ray from the LiDAR toward the chosen point
    reach_m: float                  # the ray was sampled to here
    mud_along_m: list[tuple[float, float]]       # mud intervals on it (m from the LiDAR, horizontal)
    camera_from_m: float | None     # nearest camera ground point in the chosen strip (horizontal m)
    camera_to_m: float | None       # farthest
    camera_mud_m: tuple[float, float] | None     # nearest and farthest non-navigable camera point there


@dataclass(frozen=True)
class MudEntry:
    """The base stepping onto mud: when and where, during which plan, whose target it tracked, and why."""

    time_s: float
    x_m: float
    y_m: float
    plan: int                       # the plan whose period it happened in
    held_plan: int | None           # the plan whose target the robot was tracking
    category: str                   # a key of VERDICTS, for the held plan
    verdict: str                    # one line
    committed_plan: int | None      # the first of the unbroken run of plans before it whose lines crossed mud
    committed_category: str | None
    committed_verdict: str | None


@dataclass
class Trace:
    """A traced trial: its spec and result, one record per plan, the mud entries, its contact with obstacles."""

    spec: TrialSpec
    result: TrialResult
    plans: list[PlanRecord]
    entries: list[MudEntry]
    contact: ContactReport | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the spec, the result (trajectory included), every plan record, the entries, the contact."""
        return {"spec": asdict(self.spec), "result": self.result.to_dict(), "verdicts": VERDICTS,
                "plans": [asdict(p) for p in self.plans], "entries": [asdict(e) for e in self.entries],
                "contact": None if self.contact is None else asdict(self.contact)}


def pick_spec(specs: Sequence[TrialSpec], index: int) -> TrialSpec:
    """The trial of `specs` (one row) with this index; ConfigError for an index outside it or several rows."""
    rows = sorted({s.row for s in specs})
    if len(rows) != 1:
        raise ConfigError(f"a trace runs one trial of one row, not of {', '.join(rows)}: choose --mode G, V or VG")
    if not 0 <= index < len(specs):
        raise ConfigError(f"trial index {index} is not one of 0..{len(specs) - 1} (--trials {len(specs)})")
    return specs[index]


def trace_trial(spec: TrialSpec, world: World, config: Config, scene: WorldScene | None = None, *,
                step_m: float = 0.05) -> Trace:
    """Run the trial as `vgnav sim` does (its thread counts included) and record every plan (ray step `step_m`)."""
    results: list[tuple[int, FrameResult]] = []
    with trial_threads(config, config.sim.workers) as cfg:
        trial = run_trial(spec, world, cfg, scene, on_result=lambda i, r: results.append((i, r)))
    plans = [plan_record(i, r, world, step_m=step_m) for i, r in results]
    contact = contact_report(trial, plans, world, Jackal(world, cfg.sim))
    return Trace(spec, trial, plans, mud_entries(trial.trajectory, plans, world), contact)


def mud_intervals(world: World, origin_xy: Sequence[float], heading_rad: float, reach_m: float,
                  step_m: float) -> list[tuple[float, float]]:
    """Mud intervals (from, to) in m along a horizontal ray from origin_xy (m) at heading_rad (world), to reach_m."""
    line = Line((float(origin_xy[0]), float(origin_xy[1])), 0.0, heading_rad, reach_m, step_m)
    return [(a, b) for a, b, _ in truth_along(world, line, high_slope_deg=math.inf).intervals(of="mud")]


def plan_record(index: int, result: FrameResult, world: World, *, step_m: float = 0.05) -> PlanRecord:
    """One plan's record from the engine's result and the world's truth."""
    frame, cfg = result.frame, result.config
    x, y = float(frame.pose[0, 3]), float(frame.pose[1, 3])
    yaw = math.degrees(math.atan2(frame.pose[1, 0], frame.pose[0, 0]))
    lnps = result.lnps
    counts = (0, 0, 0)
    if lnps is not None and lnps.kind != "G":
        counts = (int((lnps.in_fov & lnps.navigable).sum()), int((lnps.in_fov & ~lnps.navigable).sum()),
                  int((~lnps.in_fov).sum()))
    chosen = _chosen(result)
    lidar = frame.T_world_lidar[:3, 3]
    heading, reach, along, camera = math.nan, 0.0, [], (None, None, None)
    if chosen is not None:
        target = result.selected.xyz_world
        heading = math.atan2(target[1] - lidar[1], target[0] - lidar[0])
        reach = max(chosen.distance_m, cfg.sim.camera_depth_max_m)
        along = mud_intervals(world, lidar[:2], heading, reach, step_m)
        camera = _camera_strip(result, math.radians(chosen.azimuth_deg))
    return PlanRecord(index, round(float(frame.stamp), 4), x, y, yaw, bool(world.in_mud(x, y)), chosen, *counts,
                      (float(lidar[0]), float(lidar[1])), None if chosen is None else math.degrees(heading), reach,
                      along, *camera)


def _chosen(result: FrameResult) -> Chosen | None:
    sel, lnps, cfg = result.selected, result.lnps, result.config
    if sel is None or not sel.moves:
        return None
    lidar = result.frame.T_world_lidar[:3, 3]
    distance = float(math.hypot(sel.xyz_world[0] - lidar[0], sel.xyz_world[1] - lidar[1]))
    angles = dict(azimuth_deg=math.degrees(sel.azimuth), elevation_deg=math.degrees(sel.elevation),
                  range_m=sel.rho, distance_m=distance, cost=sel.cost)
    if sel.kind != "lnp" or lnps is None or sel.index is None:
        kind = "route" if sel.kind == "route" else "goal"
        return Chosen(kind, "", **angles, in_fov=False, navigable=True, nav_score=None, threshold=None, rows=None,
                      supported_rows=None, supported_nav_rows=None, c_g=None, term_dst=None, term_dir=None,
                      term_elv=None, best_in_fov_cost=None)
    i = sel.index
    usable = lnps.in_fov & lnps.navigable
    point = cfg.visual.lnp_navigability == "point" or lnps.kind == "V"
    score = float(lnps.nav_score[i])
    return Chosen("lnp", lnps.kind, **angles, in_fov=bool(lnps.in_fov[i]), navigable=bool(lnps.navigable[i]),
                  nav_score=None if math.isnan(score) else score,
                  threshold=None if lnps.kind == "G" else
                  cfg.visual.nav_threshold if point else cfg.visual.nav_rows_threshold,
                  rows=None if point or result.n_grid is None else int(result.n_grid.mean.shape[0]),
                  supported_rows=_finite(lnps.supported_rows, i),
                  supported_nav_rows=_finite(lnps.supported_nav_rows, i),
                  c_g=float(lnps.c_g[i]), term_dst=float(lnps.term_dst[i]), term_dir=float(lnps.term_dir[i]),
                  term_elv=float(lnps.term_elv[i]),
                  best_in_fov_cost=float(lnps.cost[usable].min()) if usable.any() else None,
                  costed_as=str(lnps.costed_as[i]) if lnps.costed_as.size == len(lnps) else "")


def _finite(values: np.ndarray, i: int) -> float | None:
    """values[i] as a float, None where the set has no such column or the value is NaN."""
    return float(values[i]) if values.size > i and np.isfinite(values[i]) else None


def _camera_strip(result: FrameResult, azimuth: float) -> tuple[float | None, float | None,
                                                                tuple[float, float] | None]:
    """Nearest and farthest camera ground (horizontal m) in the strip round `azimuth` (rad), and its mud span."""
    cam = result.camera
    if cam is None or result.nav_values is None:
        return None, None, None
    half = result.config.geometry.lnp_grid.azimuth_step_rad / 2
    strip = np.abs(np.angle(np.exp(1j * (cam.azimuth - azimuth)))) <= half + 1e-9
    if not strip.any():
        return None, None, None
    dist = np.hypot(cam.points[strip, 0], cam.points[strip, 1])
    mud = dist[result.nav_values[strip] < 255]
    span = (round(float(mud.min()), 3), round(float(mud.max()), 3)) if mud.size else None
    return round(float(dist.min()), 3), round(float(dist.max()), 3), span


def mud_entries(trajectory: np.ndarray, plans: Sequence[PlanRecord], world: World) -> list[MudEntry]:
    """Every step of the base (trajectory rows t, x, y, yaw) from grass onto mud, with its verdict."""
    mud = np.asarray(world.in_mud(trajectory[:, 1], trajectory[:, 2]))
    rows = np.flatnonzero(mud & ~np.concatenate([[False], mud[:-1]]))
    times = np.array([p.time_s for p in plans])
    out = []
    for r in rows:
        t, x, y = (float(v) for v in trajectory[r, :3])
        plan = max(0, int(np.searchsorted(times, t - 1e-9)) - 1)      # the last plan made before t
        held = next((p.index for p in reversed(plans[:plan + 1]) if p.chosen is not None), None)
        category, line = verdict(plans[held] if held is not None else None, (x, y))
        first = _committed(plans, held)
        early = verdict(plans[first], (x, y)) if first is not None and first != held else (None, None)
        out.append(MudEntry(round(t, 4), x, y, plan, held, category, line,
                            first if early[0] is not None else None, *early))
    return out


def _committed(plans: Sequence[PlanRecord], held: int | None) -> int | None:
    """The earliest plan of the unbroken run ending at `held` whose chosen lines all crossed mud before their point
    (plans without a choice keep the run going), None when the held plan's own line is mud-free."""
    first = None
    for plan in reversed(plans[:held + 1] if held is not None else []):
        if plan.chosen is None:
            continue
        if not any(a <= plan.chosen.distance_m for a, _ in plan.mud_along_m):
            break
        first = plan.index
    return first


def verdict(plan: PlanRecord | None, entry_xy: Sequence[float]) -> tuple[str, str]:
    """The reason (a key of VERDICTS and one line with its figures) the tracked plan led onto mud at entry_xy."""
    if plan is None or plan.chosen is None:
        return "no_target", VERDICTS["no_target"]
    c = plan.chosen
    on_line = [(a, b) for a, b in plan.mud_along_m if a <= c.distance_m]
    mud_text = ", ".join(f"{a:.1f}-{b:.1f} m" for a, b in on_line) or "none"
    if c.kind in ("goal", "route"):
        return c.kind, f"{VERDICTS[c.kind]}: mud on the line {mud_text}"
    if c.lnp_kind == "G":
        return "geometric", f"{VERDICTS['geometric']}: mud on the line {mud_text}"
    if not c.in_fov:
        rival = "no navigable in-FoV LNP" if c.best_in_fov_cost is None else \
            f"best navigable in-FoV LNP cost {c.best_in_fov_cost:.3f}"
        return "outside_fov", (f"{VERDICTS['outside_fov']}: a = {c.azimuth_deg:.1f} deg, cost {c.cost:.3f} vs "
                               f"{rival}; mud on its line {mud_text}")
    if c.costed_as == "undecided":
        return "at_threshold", f"{VERDICTS['at_threshold']}: score {_score_of(c)}, mud on its line {mud_text}"
    if not c.navigable:
        return "non_navigable", f"{VERDICTS['non_navigable']}: score {_score_of(c)}"
    if not on_line:
        off = _off_line_m(plan, entry_xy)
        return "off_line", (f"{VERDICTS['off_line']} ({off:.2f} m beside it, the line {c.distance_m:.1f} m long, "
                            f"score {_score_of(c)})")
    if plan.camera_mud_m is None and (plan.camera_from_m is None or on_line[0][0] < plan.camera_from_m):
        seen = "none" if plan.camera_from_m is None else f"{plan.camera_from_m:.1f} m"
        return "unseen_near", (f"{VERDICTS['unseen_near']} ({seen}) and no mud seen in the strip: mud "
                               f"{mud_text}, score {_score_of(c)}")
    camera = "camera saw no mud there" if plan.camera_mud_m is None else \
        f"camera saw mud {plan.camera_mud_m[0]:.1f}-{plan.camera_mud_m[1]:.1f} m"
    return "strip_passed", f"{VERDICTS['strip_passed']} {mud_text} (score {_score_of(c)}; {camera})"


def _flags(c: Chosen) -> str:
    if c.kind in ("goal", "route"):
        return " -   - "
    return f"{'in ' if c.in_fov else 'out'} {'yes' if c.navigable else 'no ':>3}"


def _score(c: Chosen) -> str:
    if c.nav_score is None or c.threshold is None:
        return "none"
    return f"{c.nav_score:.1f} {'>' if c.nav_score > c.threshold else '<='} {c.threshold:.1f}"


def _score_of(c: Chosen) -> str:
    text = _score(c) + ("" if c.rows is None or c.nav_score is None else f" of {c.rows} rows")
    return text if c.supported_rows is None else f"{text}, {_supported(c)}"


def _supported(c: Chosen) -> str:
    """'12.0 supported (4.0 navigable)': the strip's rows with camera data and the navigable ones among them."""
    return f"{c.supported_rows:.1f} supported ({c.supported_nav_rows:.1f} navigable)"


def _supported_column(c: Chosen) -> str:
    return "-" if c.supported_rows is None else f"{c.supported_rows:4.1f} {c.supported_nav_rows:4.1f}"


def _off_line_m(plan: PlanRecord, entry_xy: Sequence[float]) -> float:
    """Horizontal distance (m) of entry_xy from the line through the plan's base position along its ray."""
    heading = math.radians(plan.heading_deg)
    dx, dy = entry_xy[0] - plan.x_m, entry_xy[1] - plan.y_m
    return abs(-math.sin(heading) * dx + math.cos(heading) * dy)


def format_trace(trace: Trace, *, last: int = 5) -> str:
    """The human report: the trial, then per mud entry its last `last` plans one line each and the verdict."""
    r = trace.result
    lines = [f"{r.row} #{r.index} (seed {r.seed}) from ({r.start[0]:.2f}, {r.start[1]:.2f}): {r.outcome} after "
             f"{r.time_s:.1f} s, path {r.path_m:.1f} m, {len(trace.plans)} plans, "
             f"{len(trace.entries)} mud entr{'y' if len(trace.entries) == 1 else 'ies'}"]
    for n, entry in enumerate(trace.entries, start=1):
        lines.append(f"mud entry {n} at t = {entry.time_s:.2f} s, ({entry.x_m:.2f}, {entry.y_m:.2f}), during plan "
                     f"{entry.plan} (tracking plan {entry.held_plan}'s target):")
        lines.append("  plan  t s    x      y     yaw  mud | sel  a deg  b deg  r m  fov nav  score/thr   sup  snav"
                     "   cost   nav/not/out | mud on the ray (m)      cam sees (m)")
        for plan in trace.plans[max(0, entry.plan - last + 1):entry.plan + 1]:
            lines.append("  " + format_plan(plan))
        lines.append(f"  verdict: {entry.verdict}")
        if entry.committed_plan is not None:
            lines.append(f"  from plan {entry.committed_plan} on every selected line crossed mud; there: "
                         f"{entry.committed_verdict}")
            lines.append("  " + format_plan(trace.plans[entry.committed_plan]))
    if trace.contact is not None:
        lines += format_contact(trace.contact)
    return "\n".join(lines)


def format_plan(plan: PlanRecord) -> str:
    """One line of a plan record."""
    head = (f"{plan.index:4d} {plan.time_s:5.1f} {plan.x_m:6.2f} {plan.y_m:6.2f} {plan.yaw_deg:5.0f} "
            f"{'yes' if plan.in_mud else 'no ':>3} | ")
    c = plan.chosen
    if c is None:
        return head + "no LNP (keeps the last target)"
    mud = ", ".join(f"{a:.1f}-{b:.1f}" for a, b in plan.mud_along_m) or "none"
    seen = "-" if plan.camera_from_m is None else f"{plan.camera_from_m:.1f}-{plan.camera_to_m:.1f}"
    if plan.camera_mud_m is not None:
        seen += f" mud {plan.camera_mud_m[0]:.1f}-{plan.camera_mud_m[1]:.1f}"
    return head + (f"{c.lnp_kind or c.kind:<4} {c.azimuth_deg:5.1f} {c.elevation_deg:6.1f} {c.range_m:4.1f} "
                   f"{_flags(c)} {_score(c):<11} {_supported_column(c):<9} "
                   f"{c.cost:6.3f}  {plan.in_fov_navigable:3d}/{plan.in_fov_blocked:3d}/{plan.outside_fov:3d} | "
                   f"{mud:<22} {seen}")
