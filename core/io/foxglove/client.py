"""A Foxglove WebSocket client on a thread of its own: connect, subscribe, receive, parameters, reconnect.

    client = FoxgloveClient("ws://robot:8765", listener)
    info = client.start()                  # the first connection, or SourceError saying in one line why not
    client.want({"/velodyne_points"})      # topics to subscribe to, now and after every reconnection
    client.get_parameters(["/vg_nav.k_nav"])   # {name: value}
    client.close()

The listener's callbacks run on the client's thread, one at a time, in the order the frames came:
`channels(list[ChannelInfo])` after every advertise / unadvertise, `message(channel, receive_ns, payload,
arrived)` per message (`arrived`: time.perf_counter() s), `state(text)` when the connection changes, and
`problem(text)` for a frame that does not follow the protocol (counted by the listener; the stream goes on).
A connection that drops after the first one is retried with exponential backoff, for as long as the client is
open. Nothing is sent to the server but subscriptions and the parameter requests the caller makes.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import socket
import ssl
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol
from urllib.parse import urlsplit

import websockets
from websockets.asyncio.client import ClientConnection, connect

from ...errors import SourceError
from . import protocol
from .protocol import ChannelInfo, ProtocolError, ServerInfo, check_url

HELLO_TIMEOUT_S = 5.0          # serverInfo must follow the handshake within this
MAX_MESSAGE_BYTES = 256 << 20  # one ROS message (a dense cloud, an image) in one websocket frame


class Listener(Protocol):
    """What the client tells its owner (callbacks on the client's thread)."""

    def channels(self, channels: list[ChannelInfo]) -> None: ...
    def message(self, channel: ChannelInfo, receive_ns: int, payload: memoryview, arrived: float) -> None: ...
    def state(self, text: str) -> None: ...
    def problem(self, text: str) -> None: ...


class QuietListener:
    """A listener that ignores everything (a client used only for parameters: `vgnav push`)."""

    def channels(self, channels: list[ChannelInfo]) -> None:
        """Ignored."""

    def message(self, channel: ChannelInfo, receive_ns: int, payload: memoryview, arrived: float) -> None:
        """Ignored."""

    def state(self, text: str) -> None:
        """Ignored."""

    def problem(self, text: str) -> None:
        """Ignored."""


@dataclass
class Backoff:
    """Reconnection delays: `first_s`, doubled after every failed try, at most `max_s`."""

    first_s: float = 0.5
    max_s: float = 8.0
    _next: float = field(default=0.0, init=False)

    def reset(self) -> None:
        """After a good connection: start again from first_s."""
        self._next = self.first_s

    def next(self) -> float:
        """The delay before the next try, s."""
        delay = self._next or self.first_s
        self._next = min(delay * 2.0, self.max_s)
        return delay


def why_not(exc: BaseException, url: str) -> str:
    """One line saying why a connection to `url` failed."""
    parts = urlsplit(url)
    where = f"{parts.hostname}:{parts.port or (443 if parts.scheme == 'wss' else 80)}"
    if isinstance(exc, ConnectionRefusedError):
        return f"connection refused: nothing listens on {where} (is foxglove_bridge running?)"
    if isinstance(exc, socket.gaierror):
        return f"cannot resolve host {parts.hostname!r} ({exc.strerror or exc})"
    if isinstance(exc, (TimeoutError, asyncio.TimeoutError)):
        return f"no answer from {where} within the timeout"
    if isinstance(exc, ssl.SSLError):
        return f"TLS handshake with {where} failed ({exc.reason or exc}); use ws:// for a server without TLS"
    if isinstance(exc, websockets.InvalidStatus):
        status = exc.response.status_code
        return (f"not a Foxglove server: {where} answered HTTP {status} to the WebSocket upgrade"
                + (" (a Foxglove server that takes neither foxglove.sdk.v1 nor foxglove.websocket.v1?)"
                   if status == 400 else ""))
    if isinstance(exc, websockets.InvalidMessage):
        return f"not a Foxglove server: {where} did not accept a WebSocket upgrade ({exc}: a plain HTTP server?)"
    if isinstance(exc, websockets.InvalidHandshake):
        return f"not a Foxglove server: the WebSocket handshake with {where} failed ({exc})"
    if isinstance(exc, websockets.ConnectionClosed):
        return f"{where} closed the connection ({exc})"
    if isinstance(exc, OSError):
        return f"cannot connect to {where}: {exc.strerror or exc}"
    if isinstance(exc, (ProtocolError, SourceError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


class FoxgloveClient:
    """A client of one server URL; see the module docstring."""

    def __init__(self, url: str, listener: Listener | None = None, *, backoff: Backoff | None = None,
                 open_timeout_s: float = 5.0) -> None:
        self.url = check_url(url)
        self.listener = listener or QuietListener()
        self.backoff = backoff or Backoff()
        self.open_timeout_s = open_timeout_s
        self.server: ServerInfo | None = None
        self.connected = False
        self.reconnects = 0                      # connections made after the first
        self.last_error = ""
        self._channels: dict[int, ChannelInfo] = {}
        self._subscribed: dict[int, int] = {}    # channel id -> subscription id
        self._by_subscription: dict[int, ChannelInfo] = {}
        self._wanted: set[str] = set()
        self._ids = itertools.count(1)
        self._pending: dict[str, asyncio.Future[dict[str, Any]]] = {}
        self._ws: ClientConnection | None = None
        self._loop = asyncio.new_event_loop()
        self._closing = False
        self._first = threading.Event()
        self._first_error: str | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, name="vgnav-foxglove", daemon=True)

    # ------------------------------------------------------------------ caller side
    def start(self, timeout_s: float = 10.0) -> ServerInfo:
        """Connect (on the client thread) and return the serverInfo; SourceError with the reason on failure."""
        self._thread.start()
        self._task = asyncio.run_coroutine_threadsafe(self._run(), self._loop)
        if not self._first.wait(timeout_s):
            self.close()
            raise SourceError(f"{self.url}: no connection within {timeout_s:g} s")
        if self._first_error is not None:
            self.close()
            raise SourceError(f"{self.url}: {self._first_error}")
        assert self.server is not None
        return self.server

    @property
    def channels(self) -> dict[int, ChannelInfo]:
        """The channels advertised now, by id."""
        return dict(self._channels)

    def want(self, topics: Iterable[str]) -> None:
        """Subscribe to exactly these topics' channels (now, and after every advertise or reconnection)."""
        wanted = set(topics)
        if not self._closing and self._thread.is_alive():     # callers include the client thread's callbacks
            self._loop.call_soon_threadsafe(lambda: self._loop.create_task(self._set_wanted(wanted)))

    def get_parameters(self, names: list[str], timeout_s: float = 5.0) -> dict[str, Any]:
        """{name: value} the server reports for `names` (empty list: every parameter)."""
        return self._request(lambda rid: protocol.get_parameters(names, rid), timeout_s)

    def set_parameters(self, values: dict[str, Any], timeout_s: float = 5.0) -> dict[str, Any]:
        """Send setParameters; {name: value} of the server's answer (the values it holds after the set)."""
        return self._request(lambda rid: protocol.set_parameters(values, rid), timeout_s)

    def close(self) -> None:
        """Disconnect and stop the thread (no reconnection)."""
        if self._closing:
            return
        self._closing = True
        if self._thread.is_alive():
            future = asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop)
            with contextlib.suppress(Exception):   # a close that fails leaves a daemon thread; nothing else to do
                future.result(timeout=5.0)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)
        if not self._loop.is_running():
            self._loop.close()

    def _call(self, coroutine: Any, timeout_s: float = 5.0) -> Any:
        if self._closing or not self._thread.is_alive():
            coroutine.close()
            raise SourceError(f"{self.url}: the connection is closed")
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout_s)

    def _request(self, make: Callable[[str], str], timeout_s: float) -> dict[str, Any]:
        if self.server is not None and "parameters" not in self.server.capabilities:
            raise SourceError(f"{self.url}: the server has no parameters capability (foxglove_bridge offers it; "
                              f"this server offers: {', '.join(self.server.capabilities) or 'nothing'})")
        try:
            return self._call(self._ask(make, timeout_s), timeout_s + 1.0)
        except (TimeoutError, asyncio.TimeoutError):
            raise SourceError(f"{self.url}: no parameterValues answer within {timeout_s:g} s") from None

    # ------------------------------------------------------------------ client thread
    async def _ask(self, make: Callable[[str], str], timeout_s: float) -> dict[str, Any]:
        ws = self._ws
        if ws is None or not self.connected:
            raise SourceError(f"{self.url}: not connected ({self.last_error or 'connecting'})")
        request_id = f"vgnav-{next(self._ids)}"
        future: asyncio.Future[dict[str, Any]] = self._loop.create_future()
        self._pending[request_id] = future
        try:
            await ws.send(make(request_id))
            return await asyncio.wait_for(future, timeout_s)
        finally:
            self._pending.pop(request_id, None)

    async def _set_wanted(self, wanted: set[str]) -> None:
        self._wanted = wanted
        await self._sync_subscriptions()

    async def _sync_subscriptions(self) -> None:
        ws = self._ws
        if ws is None or not self.connected:
            return
        want = {cid for cid, ch in self._channels.items() if ch.topic in self._wanted}
        drop = [sub for cid, sub in self._subscribed.items() if cid not in want]
        add = [(next(self._ids), cid) for cid in sorted(want - set(self._subscribed))]
        for cid in [c for c in self._subscribed if c not in want]:
            self._by_subscription.pop(self._subscribed.pop(cid), None)
        for sub, cid in add:
            self._subscribed[cid] = sub
            self._by_subscription[sub] = self._channels[cid]
        if drop:
            await ws.send(protocol.unsubscribe(drop))
        if add:
            await ws.send(protocol.subscribe(add))

    async def _run(self) -> None:
        while not self._closing:
            try:
                await self._session()
            except Exception as exc:  # any failure of one connection: say why, then retry or give up
                self.last_error = why_not(exc, self.url)
            self.connected, self._ws = False, None
            self._fail_pending()
            if not self._first.is_set():
                self._first_error = self.last_error
                self._first.set()
                return
            if self._closing:
                return
            delay = self.backoff.next()
            self.listener.state(f"reconnecting in {delay:.1f} s: {self.last_error}")
            await asyncio.sleep(delay)

    async def _session(self) -> None:
        async with connect(self.url, subprotocols=[websockets.Subprotocol(p) for p in protocol.SUBPROTOCOLS],
                           open_timeout=self.open_timeout_s, max_size=MAX_MESSAGE_BYTES, proxy=None,
                           compression=None, max_queue=64) as ws:
            if ws.subprotocol not in protocol.SUBPROTOCOLS:
                raise ProtocolError(f"not a Foxglove server: it accepted the WebSocket without a Foxglove "
                                    f"subprotocol ({' or '.join(protocol.SUBPROTOCOLS)})")
            hello = await asyncio.wait_for(ws.recv(), HELLO_TIMEOUT_S)
            message = protocol.parse_text(hello) if isinstance(hello, str) else {}
            if message.get("op") != "serverInfo":
                raise ProtocolError("not a Foxglove server: its first message is not serverInfo")
            self.server = protocol.server_info(message)
            self._ws, self.connected = ws, True
            self._channels, self._subscribed, self._by_subscription = {}, {}, {}
            if self._first.is_set():
                self.reconnects += 1
            self._first.set()
            self.backoff.reset()
            self.last_error = ""
            self.listener.state("connected")
            async for frame in ws:
                if isinstance(frame, bytes):
                    self._binary(frame)
                else:
                    await self._text(frame)
            raise ConnectionError("the server closed the connection")

    def _binary(self, frame: bytes) -> None:
        arrived = time.perf_counter()
        if frame[:1] == bytes([protocol.TIME]):
            return
        try:
            subscription, receive_ns, payload = protocol.message_data(frame)
        except ProtocolError as exc:
            self.listener.problem(str(exc))
            return
        channel = self._by_subscription.get(subscription)
        if channel is not None:                 # None: a message of a subscription just dropped
            self.listener.message(channel, receive_ns, payload, arrived)

    async def _text(self, frame: str) -> None:
        try:
            message = protocol.parse_text(frame)
            op = message["op"]
            if op == "advertise":
                found, problems = protocol.channels(message)
                for line in problems:
                    self.listener.problem(line)
                self._channels.update({c.id: c for c in found})
                await self._sync_subscriptions()
                self.listener.channels(list(self._channels.values()))
            elif op == "unadvertise":
                gone = {int(i) for i in message.get("channelIds", []) if isinstance(i, int)}
                for cid in gone:
                    self._channels.pop(cid, None)
                    self._by_subscription.pop(self._subscribed.pop(cid, -1), None)
                self.listener.channels(list(self._channels.values()))
            elif op == "parameterValues":
                future = self._pending.get(str(message.get("id")))
                if future is not None and not future.done():
                    future.set_result(protocol.parameter_values(message))
            elif op == "status" and int(message.get("level", 0)) >= 2:
                self.listener.state(f"server error: {message.get('message', '')}")
        except (ProtocolError, TypeError, ValueError) as exc:
            self.listener.problem(str(exc))

    def _fail_pending(self) -> None:
        for future in self._pending.values():
            if not future.done():
                future.set_exception(SourceError(f"{self.url}: connection lost ({self.last_error})"))

    async def _shutdown(self) -> None:
        ws = self._ws
        if ws is not None:
            await ws.close()
        tasks = [t for t in asyncio.all_tasks(self._loop) if t is not asyncio.current_task()]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
