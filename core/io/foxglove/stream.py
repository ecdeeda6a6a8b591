"""A robot's sensor streams over the Foxglove WebSocket protocol, as synchronized scans with live statistics.

    stream = LiveStream("ws://robot:8765", config=config, named={"lidar": None, ...}, on_scan=handle)
    stream.start()          # connects (SourceError in one line when it cannot), then chooses topics
    stream.status()         # rate, decode errors by topic, reconnections, the chosen topics, ...
    stream.close()

After the connection the stream subscribes to every advertised channel whose type can play a role, looks at
the first message of each cloud and image topic, and picks the topics as the bag loader does (bagtopics.py:
named topics win, then message type, first-message content, name hints), then keeps only those subscribed.
Each message is decoded from the schema the server advertised (decode.py) and goes to the assembler
(assembler.py), which hands the newest synchronized scan to `on_scan` (on the client's thread: keep it
short). A message that does not decode is counted under its topic, with the first error; the stream goes on.
`tap(channel, receive_ns, payload)`, when set, sees every raw message of the chosen topics (recording);
`latched` keeps the last /tf_static (sent once, when subscribing) for a recording to start with.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ...config import Config
from ...errors import SourceError
from ..bagtopics import CLOUD, IMAGE, ROLE_TYPES, Choice, choose_topics
from .assembler import Assembled, FrameAssembler
from .client import Backoff, FoxgloveClient
from .decode import ChannelDecoder, DecodeError, decoder_for
from .protocol import ChannelInfo

DISCOVERY_S = 3.0            # how long to wait for a first message of every cloud / image topic
RATE_WINDOW_S = 5.0          # live rates are counted over this window
_TYPES = {t for types in ROLE_TYPES.values() for t in types}

Tap = Callable[[ChannelInfo, int, bytes], None]


@dataclass
class TopicStats:
    """Per topic: messages, bytes, decode errors (and the first one), arrival times in the rate window."""

    messages: int = 0
    bytes: int = 0
    errors: int = 0
    first_error: str = ""
    arrivals: deque[float] = field(default_factory=lambda: deque(maxlen=4096))

    def rate(self, now: float) -> float:
        """Messages per second over the last RATE_WINDOW_S."""
        while self.arrivals and self.arrivals[0] < now - RATE_WINDOW_S:
            self.arrivals.popleft()
        return len(self.arrivals) / RATE_WINDOW_S


class LiveStream:
    """See the module docstring."""

    def __init__(self, url: str, *, config: Config, on_scan: Callable[[Assembled], None],
                 named: Mapping[str, str | None] | None = None, backoff: Backoff | None = None) -> None:
        self.config = config
        self.named = {k: v for k, v in (named or {}).items() if v}
        self.on_scan = on_scan
        self.tap: Tap | None = None
        self.latched: dict[str, tuple[ChannelInfo, int, bytes]] = {}   # the last /tf_static, for a recording
        self._lock = threading.RLock()
        self.client = FoxgloveClient(url, self, backoff=backoff)
        self.url = self.client.url
        self.state_text = "connecting"
        self.choice: Choice | None = None
        self.choice_error = ""
        self.assembler: FrameAssembler | None = None
        self._decoders: dict[int, ChannelDecoder] = {}
        self._undecodable: dict[str, str] = {}
        self._peek: dict[str, Any] = {}
        self._advertised_at: float | None = None
        self.topics: dict[str, TopicStats] = {}
        self.problems: Counter[str] = Counter()
        self.scans = 0
        self.scan_arrivals: deque[float] = deque(maxlen=4096)

    # ------------------------------------------------------------------ control
    def start(self) -> None:
        """Connect; SourceError in one line when the server cannot be reached or is no Foxglove server."""
        self.client.start()

    def close(self) -> None:
        """Disconnect for good."""
        self.client.close()
        self.state_text = "disconnected"

    @property
    def connected(self) -> bool:
        """True while the connection is up."""
        return self.client.connected

    @property
    def ros1(self) -> bool:
        """True when the chosen LiDAR channel is ROS 1 serialized (a ROS 1 robot)."""
        channel = self._chosen_channel("lidar")
        return channel is not None and channel.encoding == "ros1"

    def _chosen_channel(self, role: str) -> ChannelInfo | None:
        if self.choice is None or role not in self.choice.topics:
            return None
        topic = self.choice.topics[role]
        return next((d.channel for d in self._decoders.values() if d.channel.topic == topic), None)

    def chosen_channels(self) -> list[ChannelInfo]:
        """The advertised channels of the chosen topics (what a recording holds)."""
        topics = set(self.choice.topics.values()) if self.choice else set()
        return [d.channel for d in self._decoders.values() if d.channel.topic in topics]

    # ------------------------------------------------------------------ client callbacks
    def state(self, text: str) -> None:
        """Connection state changes (client thread)."""
        self.state_text = text

    def problem(self, text: str) -> None:
        """A frame that does not follow the protocol: counted by its reason."""
        with self._lock:
            self.problems[text[:160]] += 1

    def channels(self, channels: list[ChannelInfo]) -> None:
        """The server's channels changed: make decoders for those of a type that can play a role."""
        with self._lock:
            decoders, undecodable = {}, {}
            for channel in channels:
                old = self._decoders.get(channel.id)
                if old is not None and old.channel == channel:
                    decoders[channel.id] = old
                    continue
                try:
                    decoder = decoder_for(channel)
                except DecodeError as exc:
                    undecodable[channel.topic] = str(exc)
                    continue
                if decoder.msgtype in _TYPES:
                    decoders[channel.id] = decoder
            self._decoders, self._undecodable = decoders, undecodable
            if self._advertised_at is None:
                self._advertised_at = time.perf_counter()
            self._subscribe()

    def _types(self) -> dict[str, str]:
        return {d.channel.topic: d.msgtype for d in self._decoders.values()}

    def _subscribe(self) -> None:
        if self.choice is not None and all(t in self._types() for t in self.choice.topics.values()):
            self.client.want(self.choice.topics.values())
            return
        self.choice = None
        self.client.want(self._types())

    def message(self, channel: ChannelInfo, receive_ns: int, payload: memoryview, arrived: float) -> None:
        """One message (client thread): count, decode, tap, assemble."""
        decoder = self._decoders.get(channel.id)
        if decoder is None:
            return
        stats = self.topics.get(channel.topic)
        if stats is None:
            with self._lock:
                stats = self.topics.setdefault(channel.topic, TopicStats())
        stats.messages += 1
        stats.bytes += len(payload)
        stats.arrivals.append(arrived)
        try:
            message = decoder.decode(payload)
        except DecodeError as exc:
            stats.errors += 1
            stats.first_error = stats.first_error or str(exc)[:200]
            return
        if self.choice is None:
            self._discover(channel.topic, message, arrived)
            return
        if channel.topic == "/tf_static":
            self.latched[channel.topic] = (channel, receive_ns, bytes(payload))
        if self.tap is not None:
            self.tap(channel, receive_ns, bytes(payload))
        self._assemble(channel.topic, message, arrived)

    def _assemble(self, topic: str, message: Any, arrived: float) -> None:
        assembler = self.assembler
        if assembler is None:
            return
        try:
            scan = assembler.add(topic, message, arrived)
        except Exception as exc:      # a message that decodes but holds nonsense (NaN pose, bad K): counted
            stats = self.topics[topic]
            stats.errors += 1
            stats.first_error = stats.first_error or f"{type(exc).__name__}: {exc}"[:200]
            return
        if scan is not None:
            self.scans += 1
            self.scan_arrivals.append(scan.arrived)
            self.on_scan(scan)

    def poll(self) -> None:
        """Hand out a scan whose waiting time ran out (call now and then when messages are rare)."""
        if self.assembler is not None:
            scan = self.assembler.poll(time.perf_counter())
            if scan is not None:
                self.scans += 1
                self.on_scan(scan)

    # ------------------------------------------------------------------ choosing topics
    def _discover(self, topic: str, message: Any, arrived: float) -> None:
        with self._lock:
            self._peek.setdefault(topic, message)
            types = self._types()
            peekable = [t for t, m in types.items() if m in (CLOUD, IMAGE)]
            waited = arrived - (self._advertised_at or arrived)
            if any(t not in self._peek for t in peekable) and waited < DISCOVERY_S:
                return
            try:
                counts = {t: self.topics.get(t, TopicStats()).messages for t in types}
                self.choice = choose_topics(types, counts, self._peek.get, path=self.url, named=self.named)
            except SourceError as exc:
                self.choice_error = str(exc)
                self._advertised_at = arrived            # try again with what comes next
                return
            self.choice_error = ""
            roles = {role: (topic, types[topic]) for role, topic in self.choice.topics.items()}
            ros1 = {d.channel.topic: d.ros1 for d in self._decoders.values()}
            self.assembler = FrameAssembler(roles, config=self.config, ros1=ros1)
            self._peek.clear()
            self.client.want(t for t, _ in roles.values())

    # ------------------------------------------------------------------ status
    def status(self) -> dict[str, Any]:
        """What the stream does now: connection, server, chosen topics, rates, errors; JSON-serialisable."""
        now = time.perf_counter()
        with self._lock:
            while self.scan_arrivals and self.scan_arrivals[0] < now - RATE_WINDOW_S:
                self.scan_arrivals.popleft()
            server = self.client.server
            chosen = self.choice.topics if self.choice else {}
            return {
                "url": self.url, "connected": self.client.connected, "state": self.state_text,
                "last_error": self.client.last_error, "reconnects": self.client.reconnects,
                "server": None if server is None else {"name": server.name, "capabilities": list(server.capabilities)},
                "ros": None if self.choice is None else (1 if self.ros1 else 2),
                "streams": dict(chosen), "choice_error": self.choice_error,
                "scans": self.scans, "scan_rate_hz": round(len(self.scan_arrivals) / RATE_WINDOW_S, 2),
                "sync_dropped": dict(self.assembler.dropped) if self.assembler else {},
                "topics": {t: {"messages": s.messages, "rate_hz": round(s.rate(now), 2), "bytes": s.bytes,
                               "decode_errors": s.errors, "first_error": s.first_error}
                           for t, s in sorted(self.topics.items())},
                "decode_errors": {t: s.errors for t, s in sorted(self.topics.items()) if s.errors},
                "undecodable": dict(self._undecodable),
                "protocol_errors": dict(self.problems),
            }
