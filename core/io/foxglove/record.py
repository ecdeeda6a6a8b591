"""Recording live channels to an MCAP file with their schemas, as the robot sent them (no re-encoding).

    recorder = McapRecorder("data/live-20260101-120000.mcap", channels, ros1=False)
    recorder.write(channel, receive_ns, payload)     # from the client's thread
    recorder.close()                                 # the file appears complete, or not at all

The file is written under a hidden `.NAME.part` name and renamed into place by close(), so a crash never
leaves a half file where a source is looked for. ROS 2 channels (cdr + ros2msg) make an MCAP of profile `ros2`,
ROS 1 channels (ros1 + ros1msg) one of profile `ros1`; both open again as a bag (core/io: rosbags reads the
ros2 profile, core/io/mcap_ros1.py the ros1 one). Messages are logged at their arrival time here (ns since
the epoch, in order), with the robot's receive time as publish time.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from ...errors import SourceError
from .protocol import ChannelInfo

_DEFAULT_SCHEMA = {"cdr": "ros2msg", "ros1": "ros1msg"}


class McapRecorder:
    """One recording; thread-safe. `messages` and `bytes` count what was written."""

    def __init__(self, path: str | os.PathLike[str], channels: list[ChannelInfo], *, ros1: bool) -> None:
        self.path = Path(path)
        self.encoding = "ros1" if ros1 else "cdr"
        self._part = self.path.with_name(f".{self.path.name}.part")
        self._lock = threading.Lock()
        self.messages = 0
        self.bytes = 0
        self.started = time.monotonic()
        self.skipped = sorted(c.topic for c in channels if c.encoding != self.encoding)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.path.exists():
                raise SourceError("a file of that name exists already", path=str(self.path))
            self._handle = self._part.open("wb")
        except OSError as exc:
            raise SourceError(f"cannot create the recording ({exc.strerror or exc})", path=str(self.path)) from None
        self._writer = Writer(self._handle, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros1" if ros1 else "ros2", library="vgnav-workbench")
        self._channel_ids: dict[tuple[str, str, str], int] = {}
        self._closed = False
        for channel in channels:
            if channel.encoding == self.encoding:
                self._channel(channel)

    def _channel(self, channel: ChannelInfo) -> int:
        key = (channel.topic, channel.schema_name, channel.schema)
        if key not in self._channel_ids:
            encoding = channel.schema_encoding or _DEFAULT_SCHEMA[self.encoding]
            schema = self._writer.register_schema(channel.schema_name, encoding, channel.schema.encode())
            self._channel_ids[key] = self._writer.register_channel(channel.topic, self.encoding, schema)
        return self._channel_ids[key]

    @property
    def seconds(self) -> float:
        """How long the recording has run, s."""
        return time.monotonic() - self.started

    def write(self, channel: ChannelInfo, receive_ns: int, payload: bytes) -> None:
        """Log one message (ignored when the channel's encoding is not the recording's, or after close)."""
        if channel.encoding != self.encoding:
            return
        with self._lock:
            if self._closed:
                return
            self._writer.add_message(self._channel(channel), log_time=time.time_ns(), data=payload,
                                     publish_time=receive_ns, sequence=self.messages)
            self.messages += 1
            self.bytes += len(payload)

    def close(self) -> Path:
        """Finish the file (summary, index), sync it and move it into place; returns its path."""
        with self._lock:
            if self._closed:
                return self.path
            self._closed = True
            try:
                self._writer.finish()
                self._handle.flush()
                os.fsync(self._handle.fileno())
                self._handle.close()
                os.replace(self._part, self.path)
            except OSError as exc:
                self._handle.close()
                raise SourceError(f"cannot finish the recording ({exc.strerror or exc})", path=str(self.path)) \
                    from None
        return self.path

    def discard(self) -> None:
        """Stop without keeping the file."""
        with self._lock:
            self._closed = True
            self._handle.close()
            self._part.unlink(missing_ok=True)
