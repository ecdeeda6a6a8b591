"""Support for the browser tests and the latency benchmark: a real `vgnav serve` subprocess, headless Chromium,
the page's input and status times, and a decoder of viser's websocket frames.

Timing: a page init script records `performance.now()` of every keydown / pointerdown (the input event) and of
every change of the status element, which the workbench sends in the same atomic message group as the scene
updates of that result (the frame log below checks that the scene updates really are in that group). The
latency of a change is the time from its input event to the status showing the result that reflects it.
"""

from __future__ import annotations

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

import msgspec
import numpy as np
import zstandard

ROOT = Path(__file__).resolve().parents[1]
IDLE_MS = 800      # before each measured input the page is left idle this long (renders finish)
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]

PAGE_PROBE = """
(() => {
  const log = {inputs: [], status: []};
  window.__wb = log;
  const stamp = (kind) => (e) => log.inputs.push([performance.now(), kind, e.key || '']);
  document.addEventListener('keydown', stamp('key'), true);
  document.addEventListener('pointerdown', stamp('pointer'), true);
  let last = '';
  const look = () => {
    const el = document.querySelector('[data-testid=status]');
    if (!el) return;
    const attrs = {};
    for (const a of el.attributes) if (a.name.startsWith('data-')) attrs[a.name.slice(5)] = a.value;
    const key = JSON.stringify(attrs);
    if (key !== last) { last = key; log.status.push([performance.now(), attrs]); }
  };
  new MutationObserver(look).observe(document, {subtree: true, childList: true, attributes: true,
                                                characterData: true});
})();
"""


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

    Frame 0: the k_nav frame (no mud, goal right at (3, -8) outside the FoV: k_nav 0.5 picks an LNP outside the
    FoV, 0.9 a navigable one inside); frame 1: mud ahead, goal ahead (a mud toggle changes VG-LNP colours);
    frame 2: the robot 1 m further on; frame 3: every point 30 m away, past rho_g (the engine fails on it).
    """
    from core.frame import Frame
    from core.io import save_sequence
    from core.synthetic import Scene, make_frame

    far = np.array([[30.0 * np.cos(a), 30.0 * np.sin(a), 0.5] for a in np.linspace(-3, 3, 200)], np.float32)
    frames = [make_frame(Scene(mud_ahead=False), goal=(3.0, -8.0)), make_frame(), make_frame(x=1.0),
              Frame(far, stamp=3.0)]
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


class Page:
    """One workbench tab: controls by label, the probe's input and status logs, decoded websocket frames."""

    def __init__(self, browser, url: str, *, viewport=(1500, 900)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.page.add_init_script(PAGE_PROBE)
        self.frames: list[tuple[float, bytes]] = []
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
        """The page probe's logs: inputs [(t_ms, kind, key)], status [(t_ms, attrs)]."""
        return self.page.evaluate("window.__wb")

    def status(self) -> dict[str, str]:
        """The latest status attributes."""
        log = self.probe()["status"]
        return log[-1][1] if log else {}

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


def _server_count(page: Page) -> int:
    return int(page.page.locator("[data-testid=latency]").first.get_attribute("data-count") or 0)


def _measure_one(page: Page, act) -> tuple[float, float, str, float]:
    """(browser ms, server ms, change kind, engine ms) of one input made by `act()`, after letting the page go
    idle."""
    page.page.wait_for_timeout(IDLE_MS)
    before, samples = page.status(), _server_count(page)
    index = len(page.probe()["inputs"])
    act()

    def newer(s: dict) -> bool:
        return int(s["generation"]) > int(before["generation"]) and s.get("state") != "computing"

    status = page.wait_status(newer)
    page.page.wait_for_function(f"() => Number(document.querySelector('[data-testid=latency]')"
                                f".dataset.count) > {samples}", timeout=30_000)
    line = page.page.locator("[data-testid=latency]").first
    return latency_ms(page.probe(), index, newer), float(line.get_attribute("data-last-ms")), \
        line.get_attribute("data-last-kind"), float(status.get("engine-ms", "nan"))


def measure(page: Page, label: str, keys: list[str], count: int) -> dict[str, list]:
    """Latencies of `count` key presses on the control `label`: browser and server ms, and the change kinds."""
    return _collect(_measure_one(page, lambda key=key: page.press(label, key)) for key in keys[:count])


def measure_clicks(page: Page, label: str, count: int) -> dict[str, list]:
    """Latencies of `count` clicks on the checkbox `label` (the input event is its pointerdown)."""
    return _collect(_measure_one(page, lambda: page.control(label).click()) for _ in range(count))


def _collect(samples) -> dict[str, list]:
    out: dict[str, list] = {"browser": [], "server": [], "kinds": [], "engine": []}
    for browser_ms, server_ms, kind, engine_ms in samples:
        out["browser"].append(browser_ms)
        out["server"].append(server_ms)
        out["kinds"].append(kind)
        out["engine"].append(engine_ms)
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
