"""The session's link to a running robot: connect, feed the newest frame, pause, record, read and send parameters.

    link = live_link(session)                 # one per session, shared by the scene's panel and the REST API
    link.connect("ws://robot:8765")           # SourceError in one line when it cannot
    link.status()                             # live rate, frames shown / dropped, frame age, decode errors, ...
    link.pause(True); link.start_recording(); link.stop_recording()
    plan = link.parameters(); link.push()     # the node's values beside the config; send what differs

A feeder thread hands the session one frame at a time: it waits until the session has computed the frame it
was given, then takes the newest scan the stream has assembled since, so the engine never queues and a scan
that a newer one replaced before its turn is counted as dropped. Paused, the session keeps its frame (tune on
it) while the stream, the statistics and a recording go on; opening another source pauses too (Follow
returns). A connection that drops is retried with backoff by the client; the session keeps showing the last
frame, and the status says so. Nothing is sent to the robot but subscriptions and parameter reads, except by
`push()`.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import weakref
from collections import Counter
from datetime import datetime
from pathlib import Path
from typing import Any

from core.errors import SourceError, VGNavError
from core.io.foxglove import Assembled, LiveStream, check_url
from core.io.foxglove.params import Plan, read_plan, send_plan
from core.io.foxglove.record import McapRecorder
from core.io.messages import build_frame

from ..session import Session
from .source import RobotSource

log = logging.getLogger(__name__)
_LINKS: weakref.WeakKeyDictionary[Session, LiveLink] = weakref.WeakKeyDictionary()
_LINKS_LOCK = threading.Lock()
RESULT_WAIT_S = 120.0


def live_link(session: Session, *, data_dir: str | Path | None = None) -> LiveLink:
    """The session's one LiveLink (made on first use); `data_dir` (where recordings go) is set by the first
    caller that gives one."""
    with _LINKS_LOCK:
        link = _LINKS.get(session)
        if link is None:
            link = _LINKS[session] = LiveLink(session)
        if data_dir is not None and link.data_dir is None:
            link.data_dir = Path(data_dir)
        return link


class LiveLink:
    """See the module docstring."""

    def __init__(self, session: Session, *, data_dir: Path | None = None) -> None:
        self.session, self.data_dir = session, data_dir
        self.stream: LiveStream | None = None
        self.source: RobotSource | None = None
        self.paused = False
        self.shown = 0
        self.dropped = 0
        self.frame_errors: Counter[str] = Counter()
        self.recorder: McapRecorder | None = None
        self.last_recording: str | None = None
        self.plan: Plan | None = None
        self.on_selected: Any = None             # callback(generation, arrived perf_counter s): latency meter
        self._listeners: list[Any] = []
        self._cond = threading.Condition()
        self._slot: Assembled | None = None
        self._stop = threading.Event()
        self._feeder: threading.Thread | None = None
        self._record_timer: threading.Timer | None = None
        self._adopt = True                       # the next frame may make the live source the session's
        self._handing = threading.Lock()         # held while a frame is handed to the session
        self._lock = threading.RLock()

    def on_change(self, listener: Any) -> None:
        """Call `listener()` after every frame shown and every state change (from the link's threads)."""
        self._listeners.append(listener)

    def _notify(self) -> None:
        for listener in list(self._listeners):
            try:
                listener()
            except Exception:
                log.exception("live link listener failed")

    # ------------------------------------------------------------------ connection
    def connect(self, url: str, *, named: dict[str, str | None] | None = None) -> dict[str, Any]:
        """Connect to the robot at `url` (ws:// or wss://); its frames become the session's source."""
        url = check_url(url)
        self.disconnect()
        stream = LiveStream(url, config=self.session.config, on_scan=self._offer, named=named)
        stream.start()
        with self._lock:
            self.stream, self.plan = stream, None
            self.source = RobotSource(stream.url, self._source_status)
            self.shown, self.dropped, self.paused, self._adopt = 0, 0, False, True
            self.frame_errors.clear()
            self._stop.clear()
            self._feeder = threading.Thread(target=self._feed, name="vgnav-live-feed", daemon=True)
            self._feeder.start()
        self._notify()
        return self.status()

    def disconnect(self) -> None:
        """Stop the stream (a recording is finished first); the session keeps the last frame."""
        with self._lock:
            stream, feeder = self.stream, self._feeder
            self.stream, self._feeder = None, None
        if stream is None:
            return
        if self.recorder is not None:
            self.stop_recording()
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if feeder is not None and feeder is not threading.current_thread():
            feeder.join(timeout=RESULT_WAIT_S)
        stream.close()
        self._notify()

    def close(self) -> None:
        """Disconnect (the server is stopping)."""
        self.disconnect()

    def pause(self, paused: bool) -> None:
        """Freeze (True) or follow (False) the stream; the stream itself goes on."""
        with self._handing:              # a frame being handed to the session when Pause comes is its last
            self.paused = bool(paused)
            self._adopt = self._adopt or not self.paused     # Follow brings the live frames back on screen
        with self._cond:
            self._cond.notify_all()
        self._notify()

    # ------------------------------------------------------------------ frames
    def _offer(self, scan: Assembled) -> None:
        """A new synchronized scan (client thread): it replaces the one waiting, if any."""
        with self._cond:
            if self._slot is not None:
                self.dropped += 1
            self._slot = scan
            self._cond.notify_all()

    def _feed(self) -> None:
        while not self._stop.is_set():
            with self._cond:
                self._cond.wait_for(lambda: self._stop.is_set() or (self._slot is not None and not self.paused),
                                    timeout=0.1)
                scan = None if self.paused else self._slot
                self._slot = None if scan is not None else self._slot
            stream = self.stream
            if stream is not None:
                stream.poll()
            if scan is None or self._stop.is_set():
                continue
            try:
                self._show(scan)
            except VGNavError as exc:
                self.frame_errors[str(exc)[:200]] += 1
            except Exception:            # a bug must not end the feed: log it, take the next scan
                log.exception("live frame failed")
                self.frame_errors["internal error (see the server log)"] += 1
            self._notify()

    def _show(self, scan: Assembled) -> None:
        source, session = self.source, self.session
        if source is None:
            return
        config = session.config
        frame = build_frame(scan.messages, stamp=scan.stamp_ns, pose=scan.pose, goal=scan.goal,
                            intrinsics=scan.intrinsics, base_to_lidar=scan.base_to_lidar,
                            base_to_camera=scan.base_to_camera, class_names=tuple(config.sensors.class_names),
                            source=source.url, index=len(source),
                            topics={role: m.topic for role, m in scan.messages.items()})
        with self._handing:
            if self.paused:
                return
            index = source.append(frame, scan.arrived)
            if session.source is not source:
                if not self._adopt:          # the user opened another source: keep it, stop following
                    self.paused = True
                    return
                self._adopt = False
                generation = session.set_source(source, name=f"live:{source.url}", frame_index=index)
            else:
                generation = session.select_frame(index)
        if self.on_selected is not None:
            self.on_selected(generation, scan.arrived)
        with contextlib.suppress(TimeoutError):
            session.wait(generation, timeout=RESULT_WAIT_S)     # never hand the engine a second frame
        self.shown += 1

    # ------------------------------------------------------------------ recording
    def start_recording(self, *, seconds: float | None = None, name: str | None = None) -> str:
        """Record the chosen channels to DATA_DIR/live-TIME.mcap (stops by itself after `seconds`, if given)."""
        with self._lock:
            stream = self._require()
            if self.data_dir is None:
                raise SourceError("recording needs a data folder (vgnav serve --data-dir or --state-dir)")
            if self.recorder is not None:
                raise SourceError(f"a recording is running already ({self.recorder.path.name})")
            if stream.choice is None:
                raise SourceError("no topics chosen yet: wait for the first frames")
            name = name or datetime.now().strftime("live-%Y%m%d-%H%M%S.mcap")
            if Path(name).name != name or not name.endswith(".mcap") or name.startswith("."):
                raise SourceError(f"recording name {name!r}: a file name ending in .mcap, no folders")
            self.recorder = McapRecorder(self.data_dir / name, stream.chosen_channels(), ros1=stream.ros1)
            for channel, receive_ns, payload in list(stream.latched.values()):
                self.recorder.write(channel, receive_ns, payload)       # latched: sent once, before the recording
            stream.tap = self.recorder.write
            if seconds is not None:
                self._record_timer = threading.Timer(float(seconds), self._timed_stop)
                self._record_timer.daemon = True
                self._record_timer.start()
        self._notify()
        return name

    def _timed_stop(self) -> None:
        try:
            self.stop_recording()
        except VGNavError as exc:
            self.frame_errors[f"recording: {exc}"[:200]] += 1

    def stop_recording(self) -> str:
        """Finish the recording; returns its name in the data folder."""
        with self._lock:
            recorder = self.recorder
            if recorder is None:
                raise SourceError("no recording is running")
            if self.stream is not None:
                self.stream.tap = None
            if self._record_timer is not None:
                self._record_timer.cancel()
                self._record_timer = None
            try:
                path = recorder.close()
            finally:
                self.recorder = None
            self.last_recording = path.name
        self._notify()
        return path.name

    # ------------------------------------------------------------------ parameters
    def parameters(self, *, node: str | None = None) -> Plan:
        """The node's values beside the session's config (getParameters; nothing is sent)."""
        stream = self._require()
        self.plan = read_plan(stream.client, self.session.config, node=node)
        self._notify()
        return self.plan

    def push(self, *, node: str | None = None, dry_run: bool = False) -> Plan:
        """Read the node's values; unless `dry_run`, send those that differ and read them back."""
        plan = self.parameters(node=node)
        if not dry_run:
            self.plan = send_plan(self._require().client, plan)
            self._notify()
        return self.plan or plan

    def _require(self) -> LiveStream:
        if self.stream is None:
            raise SourceError("not connected to a robot: connect first (a ws:// or wss:// URL)")
        return self.stream

    # ------------------------------------------------------------------ status
    def _source_status(self) -> dict[str, Any]:
        status = self.status()
        return {k: status[k] for k in ("state", "live_rate_hz", "shown", "dropped", "frame_age_s")}

    def status(self) -> dict[str, Any]:
        """The link now: connection, streams, rates, frames shown / dropped, frame age, errors, recording."""
        stream, source = self.stream, self.source
        base: dict[str, Any] = stream.status() if stream is not None else {
            "url": None if source is None else source.url, "connected": False, "state": "not connected",
            "topics": {}, "decode_errors": {}, "sync_dropped": {}, "scan_rate_hz": 0.0, "streams": {}}
        age = None
        if source is not None and self.session.source is source:
            arrived = source.arrived(self.session.frame_index)
            age = None if arrived is None else round(time.perf_counter() - arrived, 3)
        recorder = self.recorder
        base.update({
            "live_rate_hz": base.get("scan_rate_hz", 0.0), "paused": self.paused, "shown": self.shown,
            "dropped": self.dropped, "frame_age_s": age, "frame_errors": dict(self.frame_errors),
            "showing_live": source is not None and self.session.source is source,
            "recording": None if recorder is None else {
                "file": recorder.path.name, "seconds": round(recorder.seconds, 1), "messages": recorder.messages,
                "bytes": recorder.bytes, "left_out": recorder.skipped},
            "last_recording": self.last_recording,
        })
        return base
