"""Where a closed-loop trial's wall time goes: start-up, sensor rendering, physics, the engine's stages.

A `Profile` sums seconds by part over one trial (or over the trials of a configuration or a run):

    process_startup  the process's age when it began building its scene (interpreter, imports, a pool worker's
                     spawn, `vgnav sim`'s world file); only the first trial a process runs carries it
    world_scene      building the ray-casting scene (and a worker's world from its spec), where the process or
                     the trial did it; a scene reused from an earlier trial costs nothing
    trial_setup      the trial's simulator (robot, sensors, start) and pipeline
    render_lidar     LiDAR ray casting and its points
    render_camera    camera ray casting and the images the engine reads
    physics          the robot's control periods and the loop's rules (goal, stuck, mud, slope)
    engine           the engine's wall time (Pipeline.run), whose stages follow as engine.STAGE: the G chain and
                     the visual chain run side by side, so the stages sum to more than `engine` when both fit
    other            the trial's wall time not in any part above (its own bookkeeping)

`wall` is the trial's wall time, start-up included; every part is in seconds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping

PARTS = ("process_startup", "world_scene", "trial_setup", "render_lidar", "render_camera", "physics", "engine",
         "other")
# Engine stages grouped as the issue asks for them (G-SGP, N-SGP, D-SGP, LNPs and cost, camera inputs).
STAGE_GROUPS: dict[str, tuple[str, ...]] = {
    "G-SGP (fit + predict)": ("g_sgp", "g_predict"),
    "N-SGP (fit + grid)": ("n_sgp",),
    "D-SGP": ("d_sgp",),
    "occupancy surface": ("occupancy",),
    "camera cloud, nav image": ("camera_cloud", "nav_image", "nav_cloud"),
    "LNPs, judge, cost, command": ("g_lnps", "vg_lnps", "v_lnps", "plan"),
}
LABELS = {"process_startup": "process start-up", "world_scene": "world + ray-casting scene",
          "trial_setup": "trial set-up", "render_lidar": "LiDAR rendering", "render_camera": "camera rendering",
          "physics": "physics and loop rules", "engine": "engine (wall)", "other": "other"}


class Profile:
    """Seconds by part (see the module doc); parts add up, profiles merge."""

    def __init__(self, parts: Mapping[str, float] | None = None) -> None:
        self.parts: dict[str, float] = dict(parts or {})

    def add(self, part: str, seconds: float) -> None:
        """Add `seconds` (s) to `part`."""
        self.parts[part] = self.parts.get(part, 0.0) + float(seconds)

    def add_stages(self, timings_ms: Mapping[str, float]) -> None:
        """Add one engine run's per-stage timings (ms, as FrameResult.timings) as engine.STAGE parts."""
        for name, ms in timings_ms.items():
            self.add(f"engine.{name}", ms / 1e3)

    def merge(self, other: Profile | Mapping[str, float]) -> Profile:
        """Add every part of `other` to this one; self."""
        for part, seconds in (other.parts if isinstance(other, Profile) else other).items():
            self.add(part, seconds)
        return self

    def close(self, wall_s: float) -> Profile:
        """Set `wall` (s) and `other` = wall less the parts (stages excepted); self."""
        self.parts["wall"] = float(wall_s)
        known = sum(self.parts.get(p, 0.0) for p in PARTS if p != "other")
        self.parts["other"] = max(0.0, float(wall_s) - known)
        return self

    def to_dict(self) -> dict[str, float]:
        """{part: seconds}, rounded to the microsecond."""
        return {k: round(v, 6) for k, v in sorted(self.parts.items(), key=lambda kv: _order(kv[0]))}


def total(profiles: Iterable[Mapping[str, float] | Profile]) -> Profile:
    """The sum of several profiles (trials of a configuration or a run)."""
    out = Profile()
    for p in profiles:
        out.merge(p)
    return out


def _order(part: str) -> tuple[int, str]:
    if part == "wall":
        return (0, part)
    if part in PARTS:
        return (1 + PARTS.index(part), part)
    return (len(PARTS) + 1, part)


def format_profile(parts: Mapping[str, float], *, plans: int = 0, title: str = "profile") -> str:
    """The profile as a table: seconds, share of the wall time and (with `plans`) ms per plan."""
    wall = parts.get("wall", 0.0) or sum(parts.get(p, 0.0) for p in PARTS)
    per_plan = plans > 0
    lines = [f"{title}: {wall:.2f} s wall" + (f", {plans} plans" if per_plan else ""),
             f"  {'part':<34}{'s':>9}{'% wall':>8}" + (f"{'ms/plan':>9}" if per_plan else "")]

    def row(label: str, seconds: float, indent: int = 2) -> None:
        share = 100.0 * seconds / wall if wall > 0 else 0.0
        tail = f"{1e3 * seconds / plans:>9.1f}" if per_plan else ""
        lines.append(f"{' ' * indent}{label:<{36 - indent}}{seconds:>9.2f}{share:>8.1f}{tail}")

    for part in PARTS:
        row(LABELS[part], parts.get(part, 0.0))
        if part == "engine":
            for label, stages in STAGE_GROUPS.items():
                seconds = sum(parts.get(f"engine.{s}", 0.0) for s in stages)
                if seconds > 0:
                    row(label, seconds, indent=6)
    lines.append("  (the engine's G and visual chains run side by side: its stages may sum to more than its wall)")
    return "\n".join(lines)


def process_age_s() -> float:
    """Seconds since this process started (Linux /proc; 0 where unknown)."""
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rpartition(")")[2].split()
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0
