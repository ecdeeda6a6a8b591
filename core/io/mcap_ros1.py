"""Reading an MCAP file of profile `ros1` (ROS 1 messages, ros1msg schemas), which rosbags does not read.

A live recording of a ROS 1 robot (core/io/foxglove/record.py) keeps the robot's ROS 1 serialization and
message definitions; this reader gives BagIndex what it uses of rosbags' AnyReader (connections, topics,
messages by log time, deserialize), with the types parsed from the file's own schemas and the messages read by
the `mcap` library.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype

MAGIC = b"\x89MCAP0\r\n"


def mcap_profile(path: Path) -> str | None:
    """The profile of an MCAP file's header ('ros1', 'ros2', ...), None when it is no readable MCAP file."""
    try:
        with path.open("rb") as handle:
            head = handle.read(8 + 9 + 4 + 64)
    except OSError:
        return None
    if not head.startswith(MAGIC) or len(head) < 21 or head[8] != 0x01:
        return None
    size = int.from_bytes(head[17:21], "little")
    return head[21:21 + size].decode("utf-8", "replace") if size <= 64 else None


@dataclass(frozen=True)
class _Definition:
    format: MessageDefinitionFormat
    data: str


@dataclass(frozen=True)
class Connection:
    """One MCAP channel as rosbags' Connection looks to BagIndex."""

    id: int
    topic: str
    msgtype: str
    msgdef: _Definition
    msgcount: int


@dataclass
class TopicInfo:
    """One topic: its type, message count and connections."""

    msgtype: str
    msgcount: int
    connections: list[Connection] = field(default_factory=list)


class Ros1McapReader:
    """An open ros1-profile MCAP file with AnyReader's interface as BagIndex uses it."""

    is2 = False
    readers: tuple[()] = ()

    def __init__(self, path: Path) -> None:
        from mcap.reader import make_reader

        self.path = path
        self._handle: BinaryIO = path.open("rb")
        try:
            self._reader = make_reader(self._handle)
            summary = self._reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ValueError("the MCAP file has no summary (a recording that was not finished)")
            counts = summary.statistics.channel_message_counts
            self.typestore = get_typestore(Stores.EMPTY)
            self.connections: list[Connection] = []
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                if schema is None or channel.message_encoding != "ros1":
                    continue
                msgtype = normalize_msgtype(schema.name)
                text = schema.data.decode()
                self.typestore.register(get_types_from_msg(text, msgtype))
                self.connections.append(Connection(channel.id, channel.topic, msgtype,
                                                   _Definition(MessageDefinitionFormat.MSG, text),
                                                   int(counts.get(channel.id, 0))))
            stats = summary.statistics
            self.message_count = sum(c.msgcount for c in self.connections)
            self.duration = stats.message_end_time - stats.message_start_time + 1 if self.message_count else 0
        except BaseException:
            self._handle.close()
            raise

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """{topic: TopicInfo}."""
        infos: dict[str, TopicInfo] = {}
        for connection in self.connections:
            info = infos.setdefault(connection.topic, TopicInfo(connection.msgtype, 0))
            info.msgcount += connection.msgcount
            info.connections.append(connection)
        return infos

    def open(self) -> None:
        """Already open (AnyReader's interface)."""

    def messages(self, connections: list[Connection] | None = None, start: int | None = None,
                 stop: int | None = None) -> Iterator[tuple[Connection, int, bytes]]:
        """(connection, log time ns, raw bytes) in log-time order; `start` inclusive, `stop` exclusive."""
        wanted = {c.id: c for c in (connections if connections is not None else self.connections)}
        topics = sorted({c.topic for c in wanted.values()})
        for _, channel, message in self._reader.iter_messages(topics=topics, starting_at=start, ending_before=stop):
            connection = wanted.get(channel.id)
            if connection is not None:
                yield connection, message.log_time, message.data

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        """A ROS 1 message from its bytes."""
        return self.typestore.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        """Close the file."""
        self._handle.close()
