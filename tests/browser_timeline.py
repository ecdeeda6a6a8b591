"""Where the time of one GUI change goes, measured in the page (for the browser tests and the latency benchmark).

The page probe (an init script, so it runs before viser's client) stamps, on one clock (epoch ms:
performance.timeOrigin + now(), shared by the page and its workers):

- the input event (keydown / pointerdown: the event's own timeStamp, and when the handler ran);
- each message the client hands to its websocket worker, and each websocket frame the worker sends or
  receives (viser's client runs its WebSocket in a worker; the probe wraps `Worker` so that a few lines run in
  the worker before viser's code and wrap its `WebSocket`);
- each message batch the worker hands back to the page, each change of the status element, and each
  animation frame (its start, when the next task could run, i.e. when the frame's work was done, and whether it
  drew the WebGL scene).

The server says when it received the change and when it handed the result to the websocket (perf_counter s, in
the latency line's data attributes); every viser frame carries the server's perf_counter at serialization, so
min(received in the worker - serialized) over all frames maps the server's clock onto the page's (it errs by the
shortest loopback transit, well under a millisecond).

One change's timeline, in ms from the input event (each step includes the ones before it):
  sent         the worker's ws.send of the GUI update
  server in    the server's callback for it
  server out   the result's scene messages handed to the websocket (compute, scene and panels)
  serialized   viser's send loop serialized the frame carrying them
  received     that frame's message event in the worker: the scene message carrying the new result (the
               acceptance figure)
  applied      the page's main thread got it from the worker
  shown        the status element shows the result (viser applies scene batches in its next animation frame)
  painted      the animation frame that shows it has finished (software WebGL renders here)
"""

from __future__ import annotations

from typing import Any

import msgspec
import zstandard

STEPS = ("sent", "server in", "server out", "serialized", "received", "applied", "shown", "painted")

PROBE_JS = r"""
(() => {
  const now = () => performance.timeOrigin + performance.now();
  const log = {inputs: [], status: [], sends: [], batches: [], ws: [], frames: [], hooked: false};
  window.__wb = log;
  const stamp = (kind) => (e) => log.inputs.push([now(), kind, e.key || '', performance.timeOrigin + e.timeStamp]);
  document.addEventListener('keydown', stamp('key'), true);
  document.addEventListener('pointerdown', stamp('pointer'), true);
  let last = '';
  const look = () => {
    const el = document.querySelector('[data-testid=status]');
    if (!el) return;
    const attrs = {};
    for (const a of el.attributes) if (a.name.startsWith('data-')) attrs[a.name.slice(5)] = a.value;
    const key = JSON.stringify(attrs);
    if (key !== last) { last = key; log.status.push([now(), attrs]); }
  };
  new MutationObserver(look).observe(document, {subtree: true, childList: true, attributes: true,
                                                characterData: true});
  // Animation frames: start, and when a task posted at the frame's end ran (the frame's work was done).
  const raf = window.requestAnimationFrame.bind(window);
  const channel = new MessageChannel();
  const open = [];
  channel.port1.onmessage = () => { const f = open.shift(); if (f) f[1] = now(); };
  let drawing = null;
  window.requestAnimationFrame = (cb) => raf((t) => {
    const f = [now(), null, 0]; log.frames.push(f); open.push(f);
    drawing = f;
    try { cb(t); } finally { drawing = null; channel.port2.postMessage(0); }
  });
  // Which frames drew the WebGL scene (others only ran page scripts, such as a GUI transition).
  for (const ctx of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
    if (!ctx) continue;
    const clear = ctx.prototype.clear;
    ctx.prototype.clear = function (mask) { if (drawing) drawing[2] = 1; return clear.call(this, mask); };
  }
  // viser's websocket lives in a worker: run a WebSocket wrapper there before viser's code.
  const HOOK = `(() => {
    const now = () => performance.timeOrigin + performance.now();
    const Orig = self.WebSocket;
    function Probed(url, protocols) {
      const ws = new Orig(url, protocols);
      ws.addEventListener('message', (e) => self.postMessage({type: '__probe', ws: [now(), 1, e.data.byteLength]}));
      const send = ws.send.bind(ws);
      ws.send = (data) => {
        const t = now();
        send(data);
        self.postMessage({type: '__probe', ws: [t, 0, data.byteLength]});
      };
      return ws;
    }
    Probed.prototype = Orig.prototype;
    for (const k of ['CONNECTING', 'OPEN', 'CLOSING', 'CLOSED']) Probed[k] = Orig[k];
    self.WebSocket = Probed;
  })();\n`;
  const OrigWorker = window.Worker;
  function ProbedWorker(url, options) {
    let source = null;
    try { const x = new XMLHttpRequest(); x.open('GET', url, false); x.send(); source = x.responseText; } catch (e) {}
    const target = source === null ? url : URL.createObjectURL(new Blob([HOOK + source], {type: 'text/javascript'}));
    const worker = new OrigWorker(target, options);
    log.hooked = log.hooked || source !== null;
    worker.addEventListener('message', (e) => {
      const d = e.data;
      if (d && d.type === '__probe') { log.ws.push(d.ws); e.stopImmediatePropagation(); }
      else if (d && d.type === 'message_batch') log.batches.push([now(), d.messages.length]);
    });
    const post = worker.postMessage.bind(worker);
    worker.postMessage = (data, transfer) => {
      if (data && data.type === 'send') log.sends.push([now(), data.message.type]);
      return transfer === undefined ? post(data) : post(data, transfer);
    };
    return worker;
  }
  ProbedWorker.prototype = OrigWorker.prototype;
  window.Worker = ProbedWorker;
})();
"""

_MARK_JS = "() => Object.fromEntries(Object.entries(window.__wb).filter(([k, v]) => Array.isArray(v))" \
           ".map(([k, v]) => [k, v.length]))"
_SLICE_JS = "(m) => Object.fromEntries(Object.entries(m).map(([k, i]) => [k, window.__wb[k].slice(i)]))"


def mark(page) -> dict[str, int]:
    """Lengths of the probe's logs now (a change's entries come after them)."""
    return page.evaluate(_MARK_JS)


def since(page, marks: dict[str, int]) -> dict[str, list]:
    """The probe's log entries after `marks`."""
    return page.evaluate(_SLICE_JS, marks)


def frame_data(payload: bytes) -> dict[str, Any]:
    """The msgpack part of one viser websocket frame: messages (arrays left as placeholders), timestampSec."""
    inner_size = int.from_bytes(payload[0:8], "little")
    compressed = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16:16 + compressed], max_output_size=inner_size)
    return msgspec.msgpack.decode(inner)


class Wire:
    """The frames the worker received (its stamps) beside their decoded content (from Playwright), by index, and
    the server's perf_counter (s) mapped onto the page's epoch ms from them."""

    def __init__(self) -> None:
        self.received: list[tuple[float, int]] = []      # (worker ms, bytes) of each received frame, in order
        self.applied: list[float] = []                    # when the main thread got each one's batch
        self.data: list[dict[str, Any]] = []
        self.offset_ms = float("inf")

    def add(self, ws: list[list], batches: list[list], payloads: list[bytes]) -> None:
        """New probe entries (ws, batches) and new Playwright payloads, each in arrival order."""
        self.received.extend((t, size) for t, incoming, size in ws if incoming)
        self.applied.extend(t for t, _ in batches)
        for payload in payloads:
            k = len(self.data)
            self.data.append(frame_data(payload))
            if k < len(self.received):
                t, size = self.received[k]
                if size != len(payload):
                    raise AssertionError(f"frame {k}: the worker got {size} bytes, Playwright {len(payload)}")
                self.offset_ms = min(self.offset_ms, t - self.data[k]["timestampSec"] * 1e3)

    def page_ms(self, server_s: float) -> float:
        """A server perf_counter stamp on the page's clock."""
        return server_s * 1e3 + self.offset_ms

    def first_touching(self, start: int, node: str) -> int:
        """Index of the first frame from `start` on with a message for a scene node under `node`."""
        for k in range(start, len(self.data)):
            if any(isinstance(m.get("name"), str) and m["name"].startswith(node) for m in self.data[k]["messages"]):
                return k
        raise AssertionError(f"no frame from {start} on updates {node}")


def timeline(logs: dict[str, list], wire: Wire, start: int, server: dict[str, float], node: str,
             generation: int) -> dict[str, float]:
    """ms from the input event to each step of STEPS for one change, and "frames": how many frames the page
    rendered in WebGL from the input to "received" (each one software rendering beside the server's compute).

    `logs`: the probe's entries since the change's mark (the first input is the change's); `start`: the index of
    the first frame received after the mark; `server`: the change's {"in", "out"} stamps (s, server clock); `node`:
    the scene node prefix whose update carries the new result; `generation`: the result's.
    """
    t0 = logs["inputs"][0][3]
    sends = [t for t, kind in logs["sends"] if kind == "GuiUpdateMessage" and t >= logs["inputs"][0][0] - 1]
    out = [t for t, incoming, _ in logs["ws"] if not incoming and sends and t >= sends[0]]
    hit = wire.first_touching(start, node)
    shown = next(t for t, attrs in logs["status"] if int(attrs.get("generation", -1)) >= generation
                 and attrs.get("state") != "computing")
    done = [end for _, end, _ in logs["frames"] if end is not None and end >= shown]
    steps = {"sent": out[0] if out else float("nan"),
             "server in": wire.page_ms(server["in"]), "server out": wire.page_ms(server["out"]),
             "serialized": wire.page_ms(wire.data[hit]["timestampSec"]),
             "received": wire.received[hit][0],
             "applied": wire.applied[hit] if hit < len(wire.applied) else float("nan"),
             "shown": shown, "painted": min(done) if done else float("nan")}
    busy = sum(drew for start, _, drew in logs["frames"] if t0 <= start <= steps["received"])
    # "painted" - "received" is a WebGL frame already being drawn when the result arrived (a heartbeat or the
    # settle frames of an earlier change: viser's client renders on demand, but keeps rendering for 250 ms after
    # each scene update and once a second when idle), then the frame that applies the result and draws it
    drawing = [end for start, end, drew in logs["frames"] if drew and end is not None
               and start <= steps["received"] < end]
    own = [start for start, end, drew in logs["frames"] if end is not None and start <= steps["shown"] <= end]
    return {**{name: steps[name] - t0 for name in STEPS}, "frames": busy,
            "frame in progress": max(drawing) - steps["received"] if drawing else 0.0,
            "own frame": steps["painted"] - max(own) if own else float("nan")}
