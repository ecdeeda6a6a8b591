"""The viser scene through the FastAPI server: its page under /scene/ and its websocket at /scene, one origin.

viser stays on 127.0.0.1; an exposed workbench reaches it only through these routes, behind the same token check
as the API (app/rest/guard.py wraps them). viser's port checks the token too, so the proxy presents it there
(as a bearer header; it sends no Origin: the browser's was checked here). The viser client opens its websocket
at the page's URL without the query and trailing slash, so the page lives at /scene/ and the socket at /scene.
"""

from __future__ import annotations

import contextlib
from collections.abc import Awaitable, Callable

import anyio
import httpx
import websockets
from fastapi import FastAPI, Request, WebSocket
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect

PREFIX = "/scene"
_PASS_HEADERS = ("content-type", "cache-control", "last-modified", "etag")
MAX_MESSAGE = 64 << 20      # viser sends scene messages up to 50 MB


def add_scene_proxy(app: FastAPI, viser_port: int, *, token: str | None, host: str = "127.0.0.1") -> None:
    """Forward GET /scene/... to viser's HTTP server and the /scene websocket to viser's, both ways, with
    `token` (the one viser's port requires, or None)."""
    http_base = f"http://{host}:{viser_port}"
    ws_url = f"ws://{host}:{viser_port}/"
    bearer = {} if token is None else {"Authorization": f"Bearer {token}"}

    @app.get(PREFIX, include_in_schema=False)
    def scene_root() -> RedirectResponse:
        return RedirectResponse(f"{PREFIX}/", status_code=307)

    @app.get(PREFIX + "/{path:path}", include_in_schema=False)
    async def scene_page(path: str, request: Request) -> Response:
        url = f"{http_base}/{path}"
        query = request.url.query
        async with httpx.AsyncClient(timeout=30.0) as client:
            try:
                upstream = await client.get(url, params=httpx.QueryParams(query) if query else None,
                                            headers={"accept-encoding": "identity", **bearer})
            except httpx.HTTPError as exc:
                return Response(f"the 3D scene is not reachable: {exc}", status_code=502, media_type="text/plain")
        headers = {k: v for k, v in upstream.headers.items() if k.lower() in _PASS_HEADERS}
        return Response(upstream.content, status_code=upstream.status_code, headers=headers)

    async def relay(websocket: WebSocket) -> None:
        offered = list(websocket.scope.get("subprotocols", []))
        try:
            upstream = await websockets.connect(ws_url, subprotocols=offered or None, max_size=MAX_MESSAGE,
                                                compression=None, open_timeout=10, additional_headers=bearer)
        except (OSError, websockets.InvalidHandshake, TimeoutError):
            await websocket.close(code=1011, reason="the 3D scene is not reachable")
            return
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def to_viser() -> None:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    return
                data = message.get("bytes")
                await upstream.send(data if data is not None else message.get("text", ""))

        async def to_browser() -> None:
            async for data in upstream:
                if isinstance(data, bytes):
                    await websocket.send_bytes(data)
                else:
                    await websocket.send_text(data)

        async with anyio.create_task_group() as group:
            async def run(pump: Callable[[], Awaitable[None]]) -> None:
                with contextlib.suppress(WebSocketDisconnect, websockets.ConnectionClosed, RuntimeError):
                    await pump()
                group.cancel_scope.cancel()            # one side closed: close the other

            group.start_soon(run, to_viser)
            group.start_soon(run, to_browser)
        await upstream.close()
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await websocket.close()

    app.add_api_websocket_route(PREFIX, relay)
    app.add_api_websocket_route(PREFIX + "/", relay)
