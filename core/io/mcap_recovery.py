"""Reading an MCAP file whose end is missing (a recording cut off before its summary and footer were written).

rosbags' McapReader needs the 37-byte footer. This reader walks the records from the start instead and stops
at the last complete one (or at DataEnd), then lets McapReader's own scan build channels and statistics; the
messages are read by scanning. It plugs into an AnyReader through its (unopened) rosbag2 Reader's `storage`.
"""

from __future__ import annotations

import os
import struct
from io import BytesIO

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.storage_mcap import McapReader

MAGIC = b"\x89MCAP0\r\n"
_DATA_END = 0x0F
_HEADER = 0x01


class RecoveringMcapReader(McapReader):
    """McapReader over the complete records of a truncated file; `recovered_bytes` of `file_bytes` are used."""

    recovered_bytes = 0
    file_bytes = 0

    def _open(self) -> None:
        bio = self.bio
        if bio is None:
            raise ReaderError("MCAP file is not open.")
        if bio.read(8) != MAGIC:
            raise ReaderError("File magic is invalid.")
        head = bio.read(9)
        if len(head) < 9 or head[0] != _HEADER:
            raise ReaderError("MCAP header record is missing.")
        (length,) = struct.unpack("<Q", head[1:])
        profile = BytesIO(bio.read(length))
        (size,) = struct.unpack("<I", profile.read(4))
        if profile.read(size) != b"ros2":
            raise ReaderError("Profile is not ros2.")
        self.data_start = position = bio.tell()
        self.file_bytes = bio.seek(0, os.SEEK_END)
        while True:
            bio.seek(position)
            head = bio.read(9)
            if len(head) < 9 or head[0] == _DATA_END:
                break
            (length,) = struct.unpack("<Q", head[1:])
            if position + 9 + length > self.file_bytes:
                break
            position += 9 + length
        self.data_end = self.recovered_bytes = position
        self.meta_scan()
        stats = self.statistics
        if stats is None:
            raise ReaderError("MCAP scan gave no statistics.")
        self.connections = [c._replace(msgcount=stats.channel_message_counts.get(c.id, 0)) for c in self.connections]
        count = stats.message_count
        self.metadata = self.metadata._replace(
            duration=stats.end_time - stats.start_time + 1 if count else 0,
            start_time=stats.start_time if count else 2**63 - 1,
            end_time=stats.end_time + 1 if count else 0,
            message_count=count)


def recovering_reader(mcap_file: os.PathLike[str], **options: object) -> tuple[AnyReader, RecoveringMcapReader]:
    """An unopened AnyReader over a truncated .mcap file, and the storage reader doing the recovery."""
    from pathlib import Path

    path = Path(mcap_file)
    reader = AnyReader([path], **options)  # type: ignore[arg-type]
    storage = RecoveringMcapReader(path)
    reader.readers[0].storage = storage  # type: ignore[union-attr]
    return reader, storage
