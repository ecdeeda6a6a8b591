"""Screenshots of the evidence-aware planner in the workbench: the ground memory, and a route planned round mud.

    .venv/bin/python scripts/evidence_nav_screenshot.py [--plans 55] [-o docs]

Runs the evidence preset's VG-Nav on the mud12 SDF world (the reference's sensors, the paper scenario) for
--plans planning steps, keeping every frame; serves them in the workbench in-process with the same config,
steps through them in order (so the session's memory holds them all), looks down on the robot and saves
docs/evidence_memory.png (the memory layer) and docs/evidence_route.png (memory, judged corridors and the route).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import browser_harness as bh  # noqa: E402  (the tests' harness: page helpers)

from core.io import FrameList  # noqa: E402
from core.presets import PRESETS  # noqa: E402

MUD12 = ROOT.parent / "shared" / "worlds" / "grass_mud" / "gazebo" / "postoffice_with_mud12.world"
EVIDENCE = PRESETS["evidence"].changes
HIDDEN = ("raw", "variance", "mean", "occupancy", "inducing", "vg_lnps", "g_lnps", "camera_view", "camera_nav",
          "camera_rgb", "n_sgp", "d_sgp", "v_lnps")


def record(plans: int):
    """The frames of the first `plans` planning steps of the evidence preset's VG-Nav trial 0, and its config."""
    from core.config import Config, with_changes
    from core.sim.profiles import sensor_profile
    from core.sim.trials import run_trial, trial_specs
    from core.sim.world import load_world

    world = load_world(str(MUD12))
    changes = {**sensor_profile("reference_gazebo"), **EVIDENCE, "sim.time_limit_s": plans / 5.0}
    config = with_changes(Config(), changes)
    spec = trial_specs(world, mode="VG", scenario="paper_hsg", trials=1, seed=0, keep=set(changes))[0]
    frames = []
    run_trial(spec, world, config, on_frame=lambda i, frame: frames.append(frame))
    return frames, with_changes(config, dict(spec.settings))


def shoot(page, workbench, result, path: Path, shown: tuple[str, ...], *, up_m: float, back_m: float) -> None:
    """Show the layers `shown` (and the robot), look at the robot from above and save the page."""
    layers = workbench.panels.layers
    for key in workbench.scene.layers:
        if key in HIDDEN or key in ("memory", "judged", "route"):
            layers.set_visible(key, key in shown)
    x, y = result.frame.pose[:2, 3]
    for client in workbench.server.get_clients().values():
        with client.atomic():
            client.camera.position = (x - back_m * 0.3, y - back_m, up_m)
            client.camera.look_at = (x - 3.0, y - 3.0, 0.0)
            client.camera.up_direction = (0.0, 0.0, 1.0)
    page.page.wait_for_timeout(3000)
    page.page.screenshot(path=str(path))
    print(f"wrote {path}")


def main() -> int:
    """Record, serve, step, shoot; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs")
    parser.add_argument("--plans", type=int, default=55, help="planning steps to run and show (5 a second)")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    from app.session import Session
    from app.workbench import start_workbench

    frames, config = record(args.plans)
    with tempfile.TemporaryDirectory() as state:
        session = Session(FrameList(frames, "evidence trial"), source_name="evidence trial", config=config,
                          state_dir=state)
        for i in range(len(frames)):
            session.select_frame(i)
            update = session.wait(timeout=300)
        handle = start_workbench(session, port=0, state_dir=state)
        try:
            with sync_playwright() as playwright:
                browser = bh.launch(playwright)
                page = bh.Page(browser, handle.url, viewport=(1400, 900))
                page.tab("Layers")
                page.settled()
                notice = page.page.locator(".mantine-Notification-root", has_text="Software WebGL")
                if notice.count():
                    notice.locator("button").first.click()
                shoot(page, handle.workbench, update.result, args.output / "evidence_memory.png", ("memory",),
                      up_m=16.0, back_m=6.0)
                shoot(page, handle.workbench, update.result, args.output / "evidence_route.png",
                      ("memory", "judged", "route"), up_m=16.0, back_m=6.0)
                browser.close()
        finally:
            handle.stop()
            session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
