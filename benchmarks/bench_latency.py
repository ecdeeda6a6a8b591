"""Workbench latency: medians over 20 changes of each kind (cost only, G-SGP refit, class toggle), in ms.

    python benchmarks/bench_latency.py             # in-process: GUI callback -> scene messages handed to viser
    python benchmarks/bench_latency.py --browser   # headless Chromium against `vgnav serve` (input event -> page)

The in-process run drives the same path a browser change takes on the server (the control's async callback,
the applier, the session, the pipeline, the scene and panels); the browser run adds the page: its input event,
the websocket and the client's processing and software-WebGL rendering.
"""

from __future__ import annotations

import argparse
import asyncio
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
    import viser

    control = panels.params.controls.get(path)
    if control is None:
        panels.params.submit(path, value, time.perf_counter())
        return
    control.handle._impl.value = control.to_gui(value)
    event = viser.GuiEvent(client=object(), client_id=0, target=control.handle)
    for callback in control.handle._impl.update_cb:
        asyncio.run(callback(event))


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


def _browser(count: int) -> dict[str, dict[str, float]]:
    import browser_harness as bh
    from playwright.sync_api import sync_playwright

    folder = Path(tempfile.mkdtemp())
    sources = bh.write_sources(folder)
    server = bh.Serve([str(sources["sequence"]), "--port", "0", "--state-dir", str(folder / "state")]).start()
    out = {}
    try:
        with sync_playwright() as p:
            browser = bh.launch(p)
            page = bh.Page(browser, server.url, viewport=(1280, 800))
            runs = {"cost only (k_nav)": bh.measure(page, "k_nav", ["ArrowRight", "ArrowLeft"] * count, count),
                    "G-SGP refit (num_inducing)": bh.measure(page, "num_inducing", ["ArrowRight", "ArrowLeft"] * count,
                                                             count)}
            page.tab("Frames")
            page.press("Frame", "ArrowRight")
            page.wait_status(lambda s: s.get("frame") == "1" and s.get("state") == "ok")
            page.tab("Method")
            runs["class toggle (mud)"] = bh.measure_clicks(page, "mud navigable", count)
            browser.close()
        for name, samples in runs.items():
            out[name] = {where: statistics.median(samples[where]) for where in ("browser", "server", "engine")}
    finally:
        server.stop()
    return out


def main() -> None:
    """Print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--browser", action="store_true", help="measure in headless Chromium (slow)")
    parser.add_argument("--count", type=int, default=20, help="changes of each kind (default 20)")
    args = parser.parse_args()
    results = _browser(args.count) if args.browser else _in_process(args.count)
    print(f"median latency over {args.count} changes (ms; engine = the pipeline's own stage time):")
    for name, values in results.items():
        print(f"  {name:28s} " + "  ".join(f"{k} {v:7.1f}" for k, v in values.items()))


if __name__ == "__main__":
    main()
