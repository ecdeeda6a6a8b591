"""The Foxglove WebSocket protocol (v1) as data: what a client sends and how it reads what a server sends.

Spec: foxglove/ws-protocol docs/spec.md. A server talks either subprotocol `foxglove.websocket.v1`
(foxglove_bridge, ROS 1 and ROS 2) or `foxglove.sdk.v1` (the Foxglove SDK's server, which refuses a handshake
offering only the former); the messages are the same, so a client offers both. Text frames are JSON objects
with an `op`; binary frames start with a one-byte opcode, integers little-endian. This module holds no
socket: `client.py` moves the bytes.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from ...errors import SourceError

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA = 0x01            # server binary opcode: subscription id u32, receive time u64 ns, payload
TIME = 0x02                    # server binary opcode: time u64 ns
_MESSAGE_HEAD = struct.Struct("<BIQ")
MAX_TEXT_BYTES = 64 << 20      # an advertise of many channels with schemas is large, never this large


class ProtocolError(ValueError):
    """A server frame that does not follow the protocol (what is wrong, in words)."""


@dataclass(frozen=True)
class ServerInfo:
    """The server's serverInfo: its name, capabilities, optional session id and metadata."""

    name: str
    capabilities: tuple[str, ...]
    session_id: str | None = None
    metadata: dict[str, str] | None = None


@dataclass(frozen=True)
class ChannelInfo:
    """One advertised channel: id, topic, message encoding (cdr, ros1, ...), schema name, encoding and text."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str
    schema_encoding: str


def check_url(url: str) -> str:
    """`url` when it is a ws:// or wss:// URL with a host, else SourceError saying what is wrong."""
    if not isinstance(url, str) or not url.strip():
        raise SourceError("robot URL is empty: give ws://HOST:PORT (foxglove_bridge listens on 8765)")
    url = url.strip()
    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018  (a port that is not a number in 0..65535 raises here)
    except ValueError as exc:
        raise SourceError(f"robot URL {url!r} is not a valid URL ({exc})") from None
    if parts.scheme not in ("ws", "wss"):
        shown = f"{parts.scheme}://" if parts.scheme else "no scheme"
        raise SourceError(f"robot URL {url!r}: only ws:// and wss:// are allowed, not {shown}")
    if not parts.hostname:
        raise SourceError(f"robot URL {url!r} has no host (ws://HOST:PORT)")
    if parts.username or parts.password:
        raise SourceError(f"robot URL {url!r}: user names and passwords in the URL are not sent; leave them out")
    return url


# ---- what the server sends ------------------------------------------------------------------------------

def parse_text(text: str | bytes) -> dict[str, Any]:
    """A server text frame as a dict with a string `op` (ProtocolError when it is not one)."""
    if len(text) > MAX_TEXT_BYTES:
        raise ProtocolError(f"text message of {len(text)} bytes is over the {MAX_TEXT_BYTES} byte limit")
    try:
        message = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"text message is not JSON ({str(exc)[:80]})") from None
    if not isinstance(message, dict) or not isinstance(message.get("op"), str):
        raise ProtocolError("text message is not a JSON object with an 'op'")
    return message


def server_info(message: dict[str, Any]) -> ServerInfo:
    """The ServerInfo of a serverInfo message."""
    capabilities = message.get("capabilities", [])
    if not isinstance(capabilities, list):
        raise ProtocolError("serverInfo: capabilities is not a list")
    session = message.get("sessionId")
    metadata = message.get("metadata")
    return ServerInfo(name=str(message.get("name", "")), capabilities=tuple(str(c) for c in capabilities),
                      session_id=None if session is None else str(session),
                      metadata={str(k): str(v) for k, v in metadata.items()} if isinstance(metadata, dict) else None)


def channels(message: dict[str, Any]) -> tuple[list[ChannelInfo], list[str]]:
    """The channels of an advertise message, and a line per channel entry that could not be read."""
    found, problems = [], []
    entries = message.get("channels")
    if not isinstance(entries, list):
        raise ProtocolError("advertise: channels is not a list")
    for entry in entries:
        try:
            ident = entry["id"]
            if isinstance(ident, bool) or not isinstance(ident, int):
                raise TypeError("id is not an integer")
            found.append(ChannelInfo(id=ident, topic=str(entry["topic"]), encoding=str(entry["encoding"]),
                                     schema_name=str(entry["schemaName"]), schema=str(entry.get("schema", "")),
                                     schema_encoding=str(entry.get("schemaEncoding") or "")))
        except (KeyError, TypeError) as exc:
            topic = entry.get("topic", "?") if isinstance(entry, dict) else "?"
            problems.append(f"advertised channel {topic}: {exc}")
    return found, problems


def message_data(frame: bytes) -> tuple[int, int, memoryview]:
    """(subscription id, receive time ns, payload) of a binary Message Data frame."""
    if len(frame) < _MESSAGE_HEAD.size:
        raise ProtocolError(f"binary message of {len(frame)} bytes is shorter than its {_MESSAGE_HEAD.size} byte "
                            "header")
    opcode, subscription, stamp = _MESSAGE_HEAD.unpack_from(frame)
    if opcode != MESSAGE_DATA:
        raise ProtocolError(f"binary opcode {opcode} is not message data")
    return subscription, stamp, memoryview(frame)[_MESSAGE_HEAD.size:]


def parameter_values(message: dict[str, Any]) -> dict[str, Any]:
    """{name: value} of a parameterValues message (a value the server did not set is None)."""
    entries = message.get("parameters")
    if not isinstance(entries, list):
        raise ProtocolError("parameterValues: parameters is not a list")
    values: dict[str, Any] = {}
    for entry in entries:
        if isinstance(entry, dict) and isinstance(entry.get("name"), str):
            values[entry["name"]] = entry.get("value")
    return values


# ---- what the client sends -------------------------------------------------------------------------------

def _dump(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def subscribe(pairs: list[tuple[int, int]]) -> str:
    """Subscribe: [(subscription id, channel id), ...]."""
    return _dump({"op": "subscribe", "subscriptions": [{"id": s, "channelId": c} for s, c in pairs]})


def unsubscribe(subscription_ids: list[int]) -> str:
    """Unsubscribe the given subscription ids."""
    return _dump({"op": "unsubscribe", "subscriptionIds": list(subscription_ids)})


def get_parameters(names: list[str], request_id: str) -> str:
    """getParameters for `names` (empty: every parameter the server has)."""
    return _dump({"op": "getParameters", "parameterNames": list(names), "id": request_id})


def set_parameters(values: dict[str, Any], request_id: str) -> str:
    """setParameters {name: value}; floats carry type float64 so that 1.0 stays a double on the robot."""
    entries = []
    for name, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"parameter {name}: {value} is not a finite number")
        entry: dict[str, Any] = {"name": name, "value": value}
        if isinstance(value, float):
            entry["type"] = "float64"
        entries.append(entry)
    return _dump({"op": "setParameters", "parameters": entries, "id": request_id})
