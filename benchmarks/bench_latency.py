"""Workbench latency: medians over 20 changes of each kind (cost only, G-SGP refit, class toggle), in ms.

    python benchmarks/bench_latency.py             # in-process: GUI callback -> scene messages handed to viser
    python benchmarks/bench_latency.py --browser   # headless Chromium against `vgnav serve`: the timeline

The in-process run drives the same path a browser change takes on the server (the control's async callback,
the applier, the session, the pipeline, the scene and panels); the browser run measures in the page, from the
input event to the websocket frame carrying the result (the acceptance figure) and on to the frame that shows
it, step by step (tests/browser_timeline.py says what each step is).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

CHANGES = {"cost only (k_nav)": ("planner.k_nav", [0.51, 0.5]),
           "G-SGP refit (num_inducing)": ("geometry.num_inducing", [300, 400]),
           "class toggle (mud)": ("visual.segmenter.navigable_classes", [["grass", "mud"], ["grass"]])}


def _samples(panels) -> int:
    return sum(len(v) for v in panels.latency.samples.values())


def _change(panels, path: str, value) -> None:
    """What a browser change does on the server: the control's async callback (or the class checkboxes')."""
    from app.viser_shim import emulate_client_update

    control = panels.params.controls.get(path)
    if control is None:
        panels.params.submit(path, value, time.perf_counter())
        return
    emulate_client_update(control.handle, control.to_gui(value), client_id=0)


def _in_process(count: int) -> dict[str, dict[str, float]]:
    import torch

    from app.session import Session
    from app.workbench import start_workbench
    from core.synthetic import Scene, make_frame

    torch.set_num_threads(2)
    session = Session([make_frame(Scene(mud_ahead=False), goal=(3.0, -8.0)), make_frame()])
    handle = start_workbench(session, port=0)
    panels = handle.workbench.panels
    out = {}
    try:
        session.wait(timeout=300)
        for name, (path, values) in CHANGES.items():
            if path.startswith("visual."):
                session.wait(session.select_frame(1), timeout=300)
            server, engine = [], []
            for i in range(count + 1):                      # the first change warms the stage up
                before = _samples(panels)
                _change(panels, path, values[i % 2])
                deadline = time.monotonic() + 120
                while _samples(panels) <= before and time.monotonic() < deadline:
                    time.sleep(0.002)
                time.sleep(0.05)                            # let the panels settle before the next change
                if i:
                    server.append(panels.latency.last[1])
                    engine.append(session.result.total_ms)
            out[name] = {"server": statistics.median(server), "engine": statistics.median(engine)}
    finally:
        handle.stop()
        session.close()
    return out


def _browser(count: int, viewport: tuple[int, int]) -> str:
    import browser_harness as bh
    from playwright.sync_api import sync_playwright

    background = os.getloadavg()[0]           # before this run adds its own server and browser
    folder = Path(tempfile.mkdtemp())
    sources = bh.write_sources(folder)
    server = bh.Serve([str(sources["sequence"]), "--port", "0", "--state-dir", str(folder / "state")]).start()
    try:
        with sync_playwright() as p:
            browser = bh.launch(p)
            page = bh.Page(browser, server.url, viewport=viewport)
            page.settled()
            runs = bh.latency_runs(page, count)
            browser.close()
    finally:
        server.stop()
    return (f"{bh.median_table(runs)}\nload average (1 min): {background:.2f} before the run, "
            f"{os.getloadavg()[0]:.2f} at its end (this run included)")


def main() -> None:
    """Print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--browser", action="store_true", help="measure in headless Chromium (slow)")
    parser.add_argument("--count", type=int, default=20, help="changes of each kind (default 20)")
    parser.add_argument("--viewport", default="1280x800", help="browser viewport WxH (default 1280x800)")
    args = parser.parse_args()
    if args.browser:
        print(_browser(args.count, tuple(int(v) for v in args.viewport.split("x"))))
        return
    results = _in_process(args.count)
    print(f"median latency over {args.count} changes (ms; engine = the pipeline's own stage time):")
    for name, values in results.items():
        print(f"  {name:28s} " + "  ".join(f"{k} {v:7.1f}" for k, v in values.items()))


if __name__ == "__main__":
    main()
