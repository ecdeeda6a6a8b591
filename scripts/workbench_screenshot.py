"""Screenshot of the workbench on the shipped sample, as the README shows it (docs/workbench.png).

    .venv/bin/python scripts/workbench_screenshot.py [-o docs/workbench.png] [--frame 0]

Starts `vgnav serve` on the sample with a fresh state folder (so no autosaved config of yours shows), opens it
in headless Chromium (software WebGL), waits until the result is drawn and saves a 1600 x 1000 screenshot.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests")]

import browser_harness as bh  # noqa: E402  (the tests' harness: server subprocess and page helpers)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    """Take the screenshot; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "workbench.png")
    parser.add_argument("--frame", type=int, default=0, help="sample frame to show (default 0)")
    parser.add_argument("--tab", default="Layers", help="panel tab to show: Method, Layers, Frames, Tools")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as state:
        server = bh.Serve(["--port", str(_free_port()), "--state-dir", state]).start()
        try:
            with sync_playwright() as playwright:
                browser = bh.launch(playwright)
                page = bh.Page(browser, server.url, viewport=(1600, 1000))
                if args.frame:
                    page.tab("Frames")
                    for _ in range(args.frame):
                        page.press("Frame", "ArrowRight")
                    page.wait_status(lambda s: s.get("frame") == str(args.frame) and s.get("state") == "ok")
                page.tab(args.tab)
                page.settled()
                # viser's "software WebGL" notice covers the scene corner; close it (absent on a GPU)
                notice = page.page.locator(".mantine-Notification-root", has_text="Software WebGL")
                if notice.count():
                    notice.locator("button").first.click()
                page.page.wait_for_timeout(2000)
                page.page.screenshot(path=str(args.output))
                browser.close()
        finally:
            server.stop()
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
