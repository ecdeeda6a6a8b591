"""Support for the browser tests and the latency benchmark: a real `vgnav serve` subprocess, headless Chromium,
the page's input and status times, and a decoder of viser's websocket frames.

Timing (browser_timeline.py): a page init script stamps every input event, the client's websocket traffic (in
viser's websocket worker), the message batches reaching the page, every change of the status element (sent in
the same atomic message group as the scene updates of a result) and every animation frame. The latency of a
change is the time from its input event to the websocket frame carrying the scene message of its result, with
the steps in between and after (the server's part from its own stamps).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import browser_timeline
import msgspec
import numpy as np
import zstandard

ROOT = Path(__file__).resolve().parents[1]
IDLE_MS = 800      # before each measured input the page is left idle this long (renders finish)
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]

PAGE_PROBE = browser_timeline.PROBE_JS


# --------------------------------------------------------------------------- server
@dataclass
class Serve:
    """A `vgnav serve` subprocess; `url` is read from the line it prints."""

    args: list[str]
    env: dict[str, str] = field(default_factory=dict)
    proc: subprocess.Popen | None = None
    url: str = ""
    output: list[str] = field(default_factory=list)

    def start(self, timeout: float = 120.0) -> Serve:
        """Start and wait for the URL line."""
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **self.env}
        self.proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", *self.args], cwd=ROOT, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.output.append(line)
            match = re.search(r"VG-Nav Workbench: (http://\S+)", line)
            if match:
                self.url = match.group(1)
                return self
        self.stop()
        raise RuntimeError("vgnav serve did not print its URL:\n" + "".join(self.output))

    @property
    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc is not None and self.proc.poll() is None

    def kill9(self) -> None:
        """SIGKILL, as a crash would."""
        if self.proc is not None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL if it lingers."""
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.kill9()


def write_sources(folder: Path) -> dict[str, Path]:
    """Synthetic sources for the tests: a four-frame sequence with camera and a LiDAR-only sequence.

    Frame 0: the k_nav frame (no mud, goal right at (9, -24) outside the FoV: k_nav 0.5 picks an LNP outside the
    FoV, 0.9 a navigable one inside); frame 1: mud ahead, goal ahead at 20 m (a mud toggle changes VG-LNP
    colours); frame 2: the robot 1 m further on; frame 3: no finite point (the engine fails on it; the node fits
    every return, so a scan of far points alone no longer fails). The goals lie beyond the G-SGP's free range,
    so the node's goal mode (taken when the goal is nearer than that range, without the camera) leaves the
    choice to the LNPs.
    """
    from core.frame import Frame
    from core.io import save_sequence
    from core.synthetic import Scene, make_frame

    no_finite = np.full((200, 3), np.nan, np.float32)
    frames = [make_frame(Scene(mud_ahead=False), goal=(9.0, -24.0)), make_frame(goal=(20.0, 0.0)),
              make_frame(x=1.0, goal=(20.0, 0.0)),
              Frame(no_finite, stamp=3.0)]
    paths = {"sequence": folder / "sequence", "lidar_only": folder / "lidar_only"}
    save_sequence(frames, paths["sequence"])
    save_sequence([make_frame(camera=False), make_frame(camera=False, x=1.0)], paths["lidar_only"])
    kitti = folder / "scan.bin"
    points = make_frame(camera=False).lidar_points
    np.concatenate([points, np.zeros((points.shape[0], 1), np.float32)], axis=1).astype(np.float32).tofile(kitti)
    paths["kitti"] = kitti
    broken = folder / "broken.npz"
    broken.write_bytes(b"this is not a zip archive")
    paths["broken"] = broken
    return paths


# --------------------------------------------------------------------------- browser
def launch(playwright):
    """Headless Debian chromium with software WebGL."""
    return playwright.chromium.launch(executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS)


@contextlib.contextmanager
def chromium():
    """launch()'s browser in a Playwright session, closed after; the test is skipped without chromium or Playwright."""
    import pytest

    if shutil.which("chromium") is None:
        pytest.skip("chromium is not installed")
    with pytest.importorskip("playwright.sync_api").sync_playwright() as playwright:
        browser = launch(playwright)
        yield browser
        browser.close()


class Page:
    """One workbench tab: controls by label, the probe's input and status logs, decoded websocket frames."""

    def __init__(self, browser, url: str, *, viewport=(1500, 900)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.page.add_init_script(PAGE_PROBE)
        self.frames: list[tuple[float, bytes]] = []
        self.wire = browser_timeline.Wire()
        self._wire_seen = {"ws": 0, "batches": 0}
        self.requests: list[str] = []
        self.page.on("request", lambda request: self.requests.append(request.url))
        self.page.on("websocket", lambda ws: ws.on("framereceived",
                                                   lambda payload: self.frames.append((time.monotonic(), payload))))
        self.page.goto(url)
        self.page.wait_for_selector("canvas", timeout=60_000)
        self.wait_status(lambda s: s.get("state") == "ok", timeout=120)

    # ------------------------------------------------------------- controls
    def tab(self, name: str) -> None:
        """Open a GUI tab by its title."""
        self.page.get_by_role("tab", name=name).click()

    def control(self, label: str, timeout: float = 20.0):
        """The input element labelled `label` (a slider thumb, a number/text input, a checkbox)."""
        deadline = time.monotonic() + timeout
        while True:   # a tab switch remounts its panel: resolve label and target from the same DOM
            lab = self.page.locator("label:visible", has_text=re.compile(rf"^\s*{re.escape(label)}\s*$")).first
            lab.wait_for(timeout=timeout * 1000)
            target = self.page.locator(f'[id="{lab.get_attribute("for")}"]')
            if target.count():
                break
            row = lab.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")
            if row.count():   # viser's text inputs keep Mantine's own id: take the input of the label's row
                target = row.first
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f"no control for label {label!r}")
            self.page.wait_for_timeout(100)
        if target.get_attribute("role") != "slider" and target.locator("[role=slider]").count():
            target = target.locator("[role=slider]")
        return target

    def slider_value(self, label: str) -> float:
        """aria-valuenow of a slider."""
        return float(self.control(label).get_attribute("aria-valuenow"))

    def press(self, label: str, key: str) -> None:
        """Focus a control and press a key (the probe stamps the keydown)."""
        control = self.control(label)
        control.focus()
        control.press(key)

    def type_number(self, label: str, text: str) -> None:
        """Replace a number field's text and commit it with Enter."""
        control = self.control(label)
        control.fill(text)
        control.press("Enter")

    # --------------------------------------------------------------- status
    def probe(self) -> dict[str, Any]:
        """The page probe's input and status logs: inputs [(t_ms, kind, key, event t_ms)], status [(t_ms, attrs)]."""
        return self.page.evaluate("({inputs: window.__wb.inputs, status: window.__wb.status})")

    def status(self) -> dict[str, str]:
        """The latest status attributes."""
        return self.page.evaluate("(window.__wb.status.at(-1) || [0, {}])[1]")

    def sync_wire(self) -> browser_timeline.Wire:
        """Bring `wire` up to date with the frames received so far (the worker's stamps and their content)."""
        fresh = browser_timeline.since(self.page, self._wire_seen)
        self._wire_seen = {key: self._wire_seen[key] + len(fresh[key]) for key in self._wire_seen}
        self.wire.add(fresh["ws"], fresh["batches"], [payload for _, payload in self.frames[len(self.wire.data):]])
        return self.wire

    def wait_status(self, predicate, timeout: float = 60.0) -> dict[str, str]:
        """Wait until the status satisfies `predicate(attrs)`; returns the attrs."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            attrs = self.status()
            if attrs and predicate(attrs):
                return attrs
            self.page.wait_for_timeout(30)
        raise TimeoutError(f"status never matched; last: {self.status()}")

    def settled(self, quiet_ms: int = 800, timeout: float = 120.0) -> dict[str, str]:
        """Wait until the status is ok and has not changed for `quiet_ms`; returns it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            count = len(self.probe()["status"])
            self.page.wait_for_timeout(quiet_ms)
            log = self.probe()["status"]
            if len(log) == count and log and log[-1][1].get("state") == "ok":
                return log[-1][1]
        raise TimeoutError(f"status never settled; last: {self.status()}")

    def error_text(self) -> str:
        """Text of the error box ('' when hidden)."""
        box = self.page.locator("[data-testid=error]")
        return box.inner_text() if box.count() and box.first.is_visible() else ""

    # ---------------------------------------------------------------- frames
    def messages_since(self, index: int) -> list[dict[str, Any]]:
        """Decoded messages of the websocket frames received from frame `index` on."""
        out = []
        for _, payload in self.frames[index:]:
            out.extend(decode_frame(payload))
        return out

    def close(self) -> None:
        """Close the tab."""
        self.page.close()


def latency_ms(probe: dict[str, Any], input_index: int, predicate) -> float | None:
    """ms from input event `input_index` to the first status after it that satisfies `predicate`."""
    t0 = probe["inputs"][input_index][0]
    for t, attrs in probe["status"]:
        if t >= t0 and predicate(attrs):
            return t - t0
    return None


def _server_line(page: Page) -> dict[str, str]:
    line = page.page.locator("[data-testid=latency]").first
    return {name: line.get_attribute(f"data-{name}") or "" for name in
            ("count", "last-kind", "last-ms", "last-generation", "last-in-s", "last-out-s")}


def _measure_one(page: Page, act, node: str) -> dict[str, Any]:
    """The timeline of one input made by `act()` (after letting the page go idle): ms from the input event to
    each of browser_timeline.STEPS, the server's own figure, the change kind and the engine's ms."""
    page.page.wait_for_timeout(IDLE_MS)
    before, samples = page.status(), int(_server_line(page)["count"] or 0)
    marks = browser_timeline.mark(page.page)
    start = len(page.sync_wire().received)
    act()
    page.page.wait_for_function("([g, n]) => { const s = (window.__wb.status.at(-1) || [0, {}])[1];"
                                " const line = document.querySelector('[data-testid=latency]');"
                                " return Number(s.generation) > g && s.state !== 'computing' && line &&"
                                " Number(line.dataset.count) > n; }",
                                arg=[int(before["generation"]), samples], polling=20, timeout=60_000)
    server = _server_line(page)
    generation = int(server["last-generation"])
    status = page.status()
    assert int(status["generation"]) == generation, (status, server)
    page.page.wait_for_function("(t) => window.__wb.frames.some(([s, end]) => end !== null && end >= t)",
                                arg=next(t for t, a in page.probe()["status"][::-1] if a == status),
                                polling=20, timeout=30_000)
    page.page.wait_for_timeout(50)      # Playwright's copies of the frames trail the page a little
    wire = page.sync_wire()
    steps = browser_timeline.timeline(browser_timeline.since(page.page, marks), wire, start,
                                      {"in": float(server["last-in-s"]), "out": float(server["last-out-s"])}, node,
                                      generation)
    return {**steps, "server": float(server["last-ms"]), "kind": server["last-kind"],
            "engine": float(status.get("engine-ms", "nan"))}


def measure(page: Page, label: str, keys: list[str], count: int, node: str) -> dict[str, list]:
    """Timelines of `count` key presses on the control `label` whose result updates the scene node `node`."""
    return _collect(_measure_one(page, lambda key=key: page.press(label, key), node) for key in keys[:count])


def measure_clicks(page: Page, label: str, count: int, node: str) -> dict[str, list]:
    """Timelines of `count` clicks on the checkbox `label` (the input event is its pointerdown)."""
    return _collect(_measure_one(page, lambda: page.control(label).click(), node) for _ in range(count))


def latency_runs(page: Page, count: int) -> dict[str, dict[str, list]]:
    """The acceptance's three changes, `count` times each, on the write_sources sequence: k_nav (cost only, its
    result in the LNP layers), the G-SGP inducing count (a refit: the variance layer) on frame 0, and the mud class
    (the VG-LNP colours) on frame 1; leaves the page on frame 0 with the config it found."""
    keys = ["ArrowRight", "ArrowLeft"] * count
    runs = {"cost only (k_nav)": measure(page, "k_nav", keys, count, "/lnp/")}
    # M 420 <-> 430 changes the G-SGP's inducing set (422 <-> 460 points by stride; 400 <-> 410 would not)
    _step_to(page, "num_inducing", "ArrowRight", 2, 420)
    runs["G-SGP refit (num_inducing)"] = measure(page, "num_inducing", keys, count, "/geometry/variance/")
    _step_to(page, "num_inducing", "ArrowLeft", 2, 400)
    page.tab("Frames")
    page.press("Frame", "ArrowRight")
    page.wait_status(lambda s: s.get("frame") == "1" and s.get("state") == "ok")
    page.tab("Method")
    runs["class toggle (mud)"] = measure_clicks(page, "mud navigable", count + count % 2, "/lnp/vg/")
    page.tab("Frames")
    page.press("Frame", "Home")
    page.wait_status(lambda s: s.get("frame") == "0" and s.get("state") == "ok")
    page.tab("Method")
    return runs


def _step_to(page: Page, label: str, key: str, times: int, value: float) -> None:
    for _ in range(times):
        page.press(label, key)
    deadline = time.monotonic() + 30
    while page.slider_value(label) != value and time.monotonic() < deadline:
        page.page.wait_for_timeout(50)
    page.settled()


def median_table(runs: dict[str, dict[str, list]]) -> str:
    """Medians per change: each step's ms from the input event, and the step's own share."""
    import statistics

    lines = [f"{'ms from the input event (median)':34s}" + "".join(f"{step:>11s}" for step in browser_timeline.STEPS)]
    for name, samples in runs.items():
        medians = [statistics.median(samples[step]) for step in browser_timeline.STEPS]
        shares = [b - a for a, b in zip([0.0, *medians[:-1]], medians, strict=True)]
        lines.append(f"{name:34s}" + "".join(f"{m:11.1f}" for m in medians))
        lines.append(f"{'  step by step (difference)':34s}" + "".join(f"{d:11.1f}" for d in shares))
        lines.append(f"{'  server (own clock), engine':34s}{statistics.median(samples['server']):11.1f}"
                     f"{statistics.median(samples['engine']):11.1f}   n = {len(samples['received'])}; WebGL "
                     f"frames drawn before the result arrived: {sum(samples['frames'])} in all")
        lines.append(f"{'  received -> painted: a frame':34s}{statistics.median(samples['frame in progress']):11.1f}"
                     f"{statistics.median(samples['own frame']):11.1f}   (median ms: waiting for the WebGL frame in "
                     f"progress, {sum(w > 0 for w in samples['frame in progress'])} of {len(samples['received'])}; the "
                     f"frame that shows the result)")
    return "\n".join(lines)


def _collect(samples) -> dict[str, list]:
    out: dict[str, list] = {}
    for sample in samples:
        for key, value in sample.items():
            out.setdefault(key, []).append(value)
    return out


# --------------------------------------------------------------------------- wire
def _resolve(value: Any, buffers: list[bytes]) -> Any:
    if isinstance(value, dict):
        if "__binary_index" in value and "dtype" in value:
            return np.frombuffer(buffers[value["__binary_index"]], dtype=np.dtype(value["dtype"]))
        return {k: _resolve(v, buffers) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, buffers) for v in value]
    return value


def decode_frame(payload: bytes) -> list[dict[str, Any]]:
    """The messages of one viser websocket frame (zstd msgpack + aligned raw buffers), arrays as flat numpy."""
    inner_size = int.from_bytes(payload[0:8], "little")
    compressed = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16:16 + compressed], max_output_size=inner_size)
    data = msgspec.msgpack.decode(inner)
    offset, buffers = 16 + compressed, []
    for size in data.get("binaryBufferLengths", ()):
        offset += (8 - offset % 8) % 8
        buffers.append(payload[offset:offset + size])
        offset += size
    return [_resolve(m, buffers) for m in data["messages"]]


def scene_updates(messages: list[dict[str, Any]], prefix: str) -> list[dict[str, Any]]:
    """Messages that create or update scene nodes whose name starts with `prefix`."""
    return [m for m in messages if isinstance(m.get("name"), str) and m["name"].startswith(prefix)]


def prop_values(messages: list[dict[str, Any]], name: str, prop: str) -> list[Any]:
    """Every value sent for `prop` of node `name` (in a node-creating message's props or an update)."""
    out = []
    for m in messages:
        if m.get("name") != name:
            continue
        for key in ("props", "updates"):
            if isinstance(m.get(key), dict) and prop in m[key]:
                out.append(m[key][prop])
    return out


def dump(path: Path, data: Any) -> None:
    """Write JSON (for the latency report)."""
    path.write_text(json.dumps(data, indent=2))
