"""Connecting to what is not a working Foxglove server: one line saying what is wrong, for each kind of failure.

The servers here are real ones on loopback ports of the fake robot's range: a port nothing listens on, a plain
HTTP server, a WebSocket server of another subprotocol, one that speaks first with something else than
serverInfo; and the Foxglove SDK server itself, which refuses a handshake offering only foxglove.websocket.v1.
"""

from __future__ import annotations

import asyncio
import http.server
import threading

import pytest
import websockets
from live_support import free_port, robot
from websockets.asyncio.server import serve

from core.config import Config
from core.errors import SourceError
from core.io.foxglove import FoxgloveClient, LiveStream, check_url


def _connect_error(url: str) -> str:
    client = FoxgloveClient(url, open_timeout_s=3.0)
    with pytest.raises(SourceError) as info:
        client.start()
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    return message


@pytest.mark.parametrize(("url", "says"), [
    ("http://127.0.0.1:8765", "only ws:// and wss:// are allowed, not http://"),
    ("file:///etc/passwd", "only ws:// and wss:// are allowed"),
    ("127.0.0.1:8765", "only ws:// and wss:// are allowed"),
    ("", "robot URL is empty"),
    ("ws://", "has no host"),
    ("ws://127.0.0.1:99999", "is not a valid URL"),
    ("ws://user:secret@127.0.0.1:8765", "passwords in the URL are not sent"),
])
def test_a_url_that_is_not_ws_or_wss_is_refused_before_anything_is_opened(url, says) -> None:
    with pytest.raises(SourceError, match=says):
        check_url(url)
    with pytest.raises(SourceError, match=says):
        LiveStream(url, config=Config(), on_scan=lambda scan: None)


def test_a_refused_connection_says_nothing_listens_there() -> None:
    port = free_port()
    message = _connect_error(f"ws://127.0.0.1:{port}")
    assert message == (f"ws://127.0.0.1:{port}: connection refused: nothing listens on 127.0.0.1:{port} "
                       "(is foxglove_bridge running?)")


def test_a_plain_http_server_is_not_a_foxglove_server() -> None:
    port = free_port()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", port), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        message = _connect_error(f"ws://127.0.0.1:{port}")
    finally:
        server.shutdown()
        server.server_close()
    assert "not a Foxglove server" in message and "HTTP" in message


class _WsServer:
    """A websockets server in a thread with a given handler and subprotocols."""

    def __init__(self, handler, subprotocols) -> None:
        self.port = free_port()
        self.loop = asyncio.new_event_loop()
        self.ready = threading.Event()
        self.handler, self.subprotocols = handler, subprotocols
        self.thread = threading.Thread(target=self.loop.run_until_complete, args=(self._main(),), daemon=True)
        self.stop_event: asyncio.Event | None = None

    async def _main(self) -> None:
        self.stop_event = asyncio.Event()
        async with serve(self.handler, "127.0.0.1", self.port, subprotocols=self.subprotocols):
            self.ready.set()
            await self.stop_event.wait()

    def __enter__(self) -> _WsServer:
        self.thread.start()
        self.ready.wait(10)
        return self

    def __exit__(self, *exc) -> None:
        self.loop.call_soon_threadsafe(self.stop_event.set)
        self.thread.join(10)


async def _echo(ws) -> None:
    async for message in ws:
        await ws.send(message)


def test_a_websocket_echo_of_another_subprotocol_is_not_a_foxglove_server() -> None:
    with _WsServer(_echo, [websockets.Subprotocol("echo.v1")]) as server:
        message = _connect_error(f"ws://127.0.0.1:{server.port}")
    assert "not a Foxglove server" in message


async def _chatty(ws) -> None:
    await ws.send('{"op": "hello"}')
    await asyncio.sleep(5)


def test_a_server_of_the_foxglove_subprotocol_that_sends_no_server_info_is_refused() -> None:
    with _WsServer(_chatty, [websockets.Subprotocol("foxglove.websocket.v1")]) as server:
        message = _connect_error(f"ws://127.0.0.1:{server.port}")
    assert message.endswith("not a Foxglove server: its first message is not serverInfo")


def test_the_sdk_server_refuses_foxglove_websocket_v1_alone_and_the_client_offers_both() -> None:
    fake = robot()
    try:
        async def handshake(subprotocols):
            async with websockets.connect(fake.url, subprotocols=subprotocols, proxy=None) as ws:
                return ws.subprotocol

        with pytest.raises(websockets.InvalidStatus) as info:
            asyncio.run(handshake([websockets.Subprotocol("foxglove.websocket.v1")]))
        assert info.value.response.status_code == 400
        assert asyncio.run(handshake([websockets.Subprotocol("foxglove.sdk.v1")])) == "foxglove.sdk.v1"
        client = FoxgloveClient(fake.url)
        info = client.start()
        client.close()
        assert info.name == "vgnav fake robot" and "parameters" in info.capabilities
    finally:
        fake.stop()
