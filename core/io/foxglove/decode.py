"""Messages of an advertised channel -> rosbags message objects, built from the schema the server advertises.

foxglove_bridge advertises each topic with its full message definition: ROS 2 channels as encoding `cdr` with
a `ros2msg` schema (or `ros2idl`), ROS 1 channels as encoding `ros1` with a `ros1msg` schema, each schema the
concatenated .msg text of the type and its dependencies (`====\nMSG: pkg/Type` sections), the text a bag stores.
rosbags parses that text into types and deserializes CDR and ROS 1 bytes with them, so nothing is assumed
about the robot's message versions. Each channel gets a typestore of its own (a ROS 1 and a ROS 2
std_msgs/Header are different types of one name).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype

from .protocol import ChannelInfo

ROS1, CDR = "ros1", "cdr"
_SCHEMAS = {ROS1: ("ros1msg", ""), CDR: ("ros2msg", "ros2idl", "")}
_IDL_SEPARATOR = "=" * 80 + "\n"


class DecodeError(ValueError):
    """A channel that cannot be decoded, or a payload that does not decode (what is wrong, in words)."""


@dataclass
class ChannelDecoder:
    """Decodes the payloads of one channel: `decoder.msgtype` (ROS 2 style name), `decoder.decode(payload)`."""

    channel: ChannelInfo
    msgtype: str
    _store: Any

    @property
    def ros1(self) -> bool:
        """True for ROS 1 serialization (the robot's ROS 1 types: CameraInfo K, Header seq)."""
        return self.channel.encoding == ROS1

    def decode(self, payload: bytes | memoryview) -> Any:
        """The message object of one payload; DecodeError when the bytes do not match the schema."""
        raw = bytes(payload)
        try:
            if self.ros1:
                return self._store.deserialize_ros1(raw, self.msgtype)
            return self._store.deserialize_cdr(raw, self.msgtype)
        except Exception as exc:   # rosbags raises struct, index, value and its own errors on bad bytes
            raise DecodeError(f"{type(exc).__name__}: {exc}") from None


def decoder_for(channel: ChannelInfo) -> ChannelDecoder:
    """The decoder of `channel`; DecodeError when its encoding or schema is not one rosbags reads."""
    encoding = channel.encoding
    if encoding not in _SCHEMAS:
        raise DecodeError(f"message encoding {encoding!r} is not read (cdr or ros1)")
    schema_encoding = channel.schema_encoding or _SCHEMAS[encoding][0]
    if schema_encoding not in _SCHEMAS[encoding]:
        raise DecodeError(f"schema encoding {schema_encoding!r} does not go with message encoding {encoding!r}")
    if not channel.schema.strip():
        raise DecodeError("the server sent no message definition for it")
    try:
        msgtype = normalize_msgtype(channel.schema_name)
        if schema_encoding == "ros2idl":
            types: dict[str, Any] = {}
            parts = channel.schema.split(_IDL_SEPARATOR)[1:] if channel.schema.startswith(_IDL_SEPARATOR) \
                else [f"IDL: \n{channel.schema}"]
            for part in parts:
                types.update(get_types_from_idl(part.split("\n", 1)[1]))
        else:
            types = get_types_from_msg(channel.schema, msgtype)
        store = get_typestore(Stores.EMPTY)
        store.register(types)
        if msgtype not in store.fielddefs:
            raise DecodeError(f"its schema does not define {channel.schema_name}")
    except DecodeError:
        raise
    except Exception as exc:       # the schema text is the server's: any parse failure is its problem
        raise DecodeError(f"its {schema_encoding} schema cannot be read ({type(exc).__name__}: {exc})") from None
    return ChannelDecoder(channel, msgtype, store)
