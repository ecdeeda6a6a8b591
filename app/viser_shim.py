"""The few viser internals the workbench relies on, in one place, for the viser version they were read from.

viser has no hook for checking who connects, nor for replacing its share-URL handlers; both reach past its
public API, so this module refuses to load with another viser version (read the new version's
`viser/infra/_infra.py` and `viser/_viser.py`, adjust, then change VISER_VERSION).

- `guard_requests(server, rule)`: every HTTP request and websocket handshake on viser's port goes through the
  workbench's AccessRule (app/rest/guard.py) before viser sees it. viser builds its websockets server inside its
  loop thread and keeps it in a local variable of that thread's `start_server` coroutine; the hook replaces
  that `websockets.asyncio.server.Server`'s `process_request` (read on every handshake), keeping viser's own
  (its static client files) behind the check.
- `replace_message_handler(server, message, handler)`: drop viser's handlers of a client message type.
- For tests and benchmarks, what a browser would do or see: `emulate_client_update(handle, value)`,
  `message_handlers(server)`, `watch_outgoing(server, record)`.
"""

from __future__ import annotations

import asyncio
import inspect
import logging
import math
from collections.abc import Callable
from typing import Any

import viser
from viser import _messages
from websockets.asyncio.server import Server, ServerConnection
from websockets.datastructures import MultipleValuesError
from websockets.http11 import Request, Response

from .rest.guard import AccessRule, CookieRedirect

log = logging.getLogger(__name__)
VISER_VERSION = "1.1.1"
if viser.__version__ != VISER_VERSION:
    raise ImportError(f"app/viser_shim.py was written for viser {VISER_VERSION}, installed is {viser.__version__}: "
                      f"install viser=={VISER_VERSION} or port the shim to the new version")


def _websockets_server(server: viser.ViserServer) -> Server:
    """The websockets Server viser's loop thread serves with (a local of viser's `start_server` coroutine)."""
    infra = server._websock_server
    loop = infra._background_event_loop

    async def find() -> Server | None:
        for task in asyncio.all_tasks():
            frame = getattr(task.get_coro(), "cr_frame", None)
            found = None if frame is None else frame.f_locals.get("serve_future")
            if isinstance(found, Server):
                return found
        return None

    if loop is None:
        raise RuntimeError("the viser server is not running")
    found = asyncio.run_coroutine_threadsafe(find(), loop).result(timeout=10)
    if found is None or not hasattr(found, "process_request"):
        raise RuntimeError(f"viser {viser.__version__}'s websockets server was not found (app/viser_shim.py)")
    return found


def _answer(connection: ServerConnection, rule: AccessRule, request: Request) -> Response | None:
    path, _, query = request.path.partition("?")
    try:
        verdict = rule.decide(websocket=request.headers.get("upgrade", "").lower() == "websocket", method="GET",
                              path=path, query=query, headers=request.headers)
    except MultipleValuesError as exc:
        return connection.respond(400, f"header {exc} sent more than once\n")
    if verdict is None:
        return None
    if isinstance(verdict, CookieRedirect):
        response = connection.respond(303, "")
        response.headers["Location"] = verdict.location
        response.headers["Set-Cookie"] = verdict.set_cookie
        return response
    response = connection.respond(verdict.status, verdict.message + "\n")
    if verdict.status == 401:
        response.headers["WWW-Authenticate"] = "Bearer"
    return response


def guard_requests(server: viser.ViserServer, rule: AccessRule) -> None:
    """Check every request and websocket handshake on viser's port with `rule`; drop clients connected before."""
    websockets_server = _websockets_server(server)
    viser_pages = websockets_server.process_request

    async def process_request(connection: ServerConnection, request: Request) -> Response | None:
        refused = _answer(connection, rule, request)
        if refused is not None or viser_pages is None:
            return refused
        response = viser_pages(connection, request)
        return await response if inspect.isawaitable(response) else response

    websockets_server.process_request = process_request
    server._websock_server.disconnect_all_clients()     # any that came in before the check was in place


def replace_message_handler(server: viser.ViserServer, message: str, handler: Callable[[int, Any], None] | None,
                            ) -> None:
    """Replace viser's handlers of the client message type named `message` by `handler` (None: no handler)."""
    infra = server._websock_server
    message_cls = getattr(_messages, message)
    if message_cls in infra._incoming_handlers:
        infra.unregister_handler(message_cls)
    if handler is not None:
        infra.register_handler(message_cls, handler)


def emulate_client_update(handle: Any, value: Any, client_id: int = 1) -> None:
    """What viser does when a browser sets a GUI control (tests, benchmarks): the value, then its callbacks."""
    handle._impl.value = value
    event = viser.GuiEvent(client=object(), client_id=client_id, target=handle)
    for callback in list(handle._impl.update_cb):
        outcome = callback(event)
        if inspect.iscoroutine(outcome):
            asyncio.run(outcome)


def message_handlers(server: viser.ViserServer) -> dict[type, list[Callable[[int, Any], None]]]:
    """viser's registered handlers of client messages, by message type (read-only use: tests)."""
    return server._websock_server._incoming_handlers


def watch_outgoing(server: viser.ViserServer, record: Callable[[Any], None]) -> None:
    """Call record(message) for every message the server queues for its browsers (tests)."""
    infra = server._websock_server
    original = infra.queue_message

    def queue(message: Any) -> None:
        record(message)
        original(message)

    infra.queue_message = queue


def cap_uploads(server: viser.ViserServer, limit_bytes: int, on_refused: Callable[[str, int], None]) -> None:
    """Refuse uploads through the scene's upload buttons over `limit_bytes` before viser buffers them (it holds an
    upload in memory whole): a declared size over the limit is never started (`on_refused(filename, size)`), and a
    transfer that sends more than it declared is dropped at the first part past it."""
    infra, gui = server._websock_server, server.gui
    start_cls, part_cls = _messages.FileTransferStartUpload, _messages.FileTransferPart
    starts, parts = list(infra._incoming_handlers.get(start_cls, [])), list(infra._incoming_handlers.get(part_cls, []))
    declared: dict[str, list[int]] = {}           # transfer: [declared bytes, received bytes]

    def start(client_id: int, message: Any) -> None:
        size = int(message.size_bytes)
        if size > limit_bytes or size < 0 or message.part_count > max(size, 1):
            on_refused(message.filename, size)
            return
        declared[message.transfer_uuid] = [size, 0]
        for handler in starts:
            handler(client_id, message)

    def part(client_id: int, message: Any) -> None:
        sizes = declared.get(message.transfer_uuid)
        if sizes is not None:
            sizes[1] += len(message.content)
            if sizes[1] > sizes[0]:
                declared.pop(message.transfer_uuid, None)
                gui._current_file_upload_states.pop(message.transfer_uuid, None)
                return
            if sizes[1] == sizes[0]:
                declared.pop(message.transfer_uuid, None)
        for handler in parts:
            handler(client_id, message)

    replace_message_handler(server, "FileTransferStartUpload", start)
    replace_message_handler(server, "FileTransferPart", part)


def _bad_value(current: Any, value: Any) -> str | None:
    """Why `value` cannot be the new value of a control whose value is `current` (None: it can)."""
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"{value!r} is not true or false"
    if isinstance(current, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{str(value)[:40]!r} is not a number"
        return None if math.isfinite(value) else f"{value!r} is not a finite number"
    if isinstance(current, str):
        return None if isinstance(value, str) else f"{str(value)[:40]!r} is not text"
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            return f"{str(value)[:40]!r} is not {len(current)} values"
        return next((why for old, new in zip(current, value, strict=True) if (why := _bad_value(old, new))), None)
    return None


def guard_gui_updates(server: viser.ViserServer) -> None:
    """Drop a control update a browser's GUI cannot send (an unknown property; a value of another type than the
    control's, NaN or infinite), with one warning line: viser raised a traceback into the log for such a message
    from a raw websocket, or set the control to NaN for every client. Out-of-range numbers still reach the
    control's callbacks, which refuse them with a message."""
    infra, gui = server._websock_server, server.gui
    originals = list(infra._incoming_handlers.get(_messages.GuiUpdateMessage, []))

    async def update(client_id: int, message: Any) -> None:
        handle = gui._gui_input_handle_from_uuid.get(message.uuid)
        if handle is not None:
            state = handle._impl
            for name, value in message.updates.items():
                why = f"unknown property {name!r}" if not hasattr(state, name) else \
                    _bad_value(state.value, value) if name == "value" else None
                if why is not None:
                    log.warning("dropped a GUI update of %r from client %s: %s", getattr(handle, "label", "?"),
                                client_id, why)
                    return
        for handler in originals:
            outcome = handler(client_id, message)
            if inspect.isawaitable(outcome):
                await outcome

    replace_message_handler(server, "GuiUpdateMessage", update)
