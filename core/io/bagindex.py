"""One pass over a bag: open it with rosbags' AnyReader, choose a topic per role, index those topics.

The index keeps, for every message of a chosen topic, its bag time, header stamp and ordinal among messages with
the same bag time, so that one message can be read again later by time alone. Small messages (poses, tf, camera
info, goal) are decoded during the pass and kept; big ones (clouds, images) only have their header, size and
layout noted. Corrupt and empty messages are counted and skipped; a file that breaks part way keeps what was
read before the break. Every problem becomes a line in `warnings`.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml.error import MarkedYAMLError, YAMLError

from ..errors import SourceError
from .bagtopics import CLOUD, COMPRESSED, IMAGE, TF, Choice, choose_topics
from .images import intrinsics_from_info
from .mcap_recovery import recovering_reader
from .mcap_ros1 import Ros1McapReader, mcap_profile
from .messages import child_frame, goal_value, pose_value, stamp_ns
from .pointcloud2 import field_names
from .progress import Progress
from .tf import TfTree


@dataclass
class Stream:
    """One topic in its role: per message bag time (ns), header stamp (ns), ordinal among equal bag times."""

    role: str
    topic: str
    msgtype: str
    connections: list[Any]
    log_ns: list[int] = field(default_factory=list)
    stamp_ns: list[int] = field(default_factory=list)
    ordinal: list[int] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)
    corrupt: int = 0
    empty: int = 0
    first_error: str | None = None
    frame_id: str | None = None
    child_frame_id: str | None = None
    size: tuple[int, int] | None = None  # (height, width) of the first message
    detail: str | None = None  # encoding or fields of the first message

    def add(self, log_ns: int, stamp_ns: int, value: Any = None) -> None:
        same = bool(self.log_ns) and self.log_ns[-1] == log_ns
        self.ordinal.append(self.ordinal[-1] + 1 if same else 0)
        self.log_ns.append(log_ns)
        self.stamp_ns.append(stamp_ns)
        self.values.append(value)

    @property
    def count(self) -> int:
        return len(self.log_ns)


def _storage_name(path: Path, is2: bool) -> str:
    if not is2:
        return "ROS 1 bag"
    files = [path] if path.is_file() else list(path.iterdir())
    return "ROS 2 bag (mcap)" if any(f.suffix == ".mcap" for f in files) else "ROS 2 bag (sqlite3)"


def _reason(exc: BaseException) -> str:
    """Why rosbags could not open a bag, on one line: the OS's refusal, the YAML problem, or rosbags' message."""
    if isinstance(exc, (PermissionError, IsADirectoryError, NotADirectoryError, FileNotFoundError)) and exc.strerror:
        return f"cannot read {Path(exc.filename).name if exc.filename else 'it'} ({exc.strerror})"
    cause: BaseException | None = exc
    while cause is not None and not isinstance(cause, YAMLError):
        cause = cause.__context__
    if isinstance(cause, MarkedYAMLError) and cause.problem_mark is not None:
        mark = cause.problem_mark
        return f"metadata.yaml is not valid YAML: {cause.problem} (line {mark.line + 1}, column {mark.column + 1})"
    if cause is not None:
        return f"metadata.yaml is not valid YAML: {str(cause).splitlines()[0]}"
    text = " ".join(str(exc).split())
    if isinstance(exc, AnyReaderError):
        return _explain(text)
    return f"corrupt, or not a ROS bag ({type(exc).__name__}{': ' + text if text else ''})"


def _explain(message: str) -> str:
    hints = {
        "not indexed": "the ROS 1 bag is not indexed (a recording that was not closed cleanly): run "
                       "`rosbag reindex FILE` and open the reindexed bag",
        "index looks damaged": "the ROS 1 bag's index is damaged or the file is truncated: run `rosbag reindex FILE`",
        "magic is invalid": "not a ROS 1 bag or MCAP file (bad magic bytes: corrupt, or another format)",
        "seems to be empty": "the file is empty",
        "Cannot open database": "not a readable ROS 2 sqlite3 database (corrupt or truncated)",
    }
    hint = next((text for key, text in hints.items() if key in message), None)
    return f"{hint} ({message})" if hint else message


def _mcap_file(path: Path) -> Path | None:
    if path.is_file():
        return path if path.suffix == ".mcap" else None
    files = sorted(path.glob("*.mcap"))
    return files[0] if len(files) == 1 else None


def mcap_storages(reader: AnyReader) -> list[McapReader]:
    """The MCAP storage readers under an open AnyReader (none for ROS 1 and sqlite3)."""
    found: list[McapReader] = []
    for bag in reader.readers:
        if isinstance(bag, Reader2):
            parts = bag.storage.storages if isinstance(bag.storage, DirectoryReader) else [bag.storage]
            found += [part for part in parts if isinstance(part, McapReader)]
    return found


class BagIndex:
    """An open bag, its topics, the role -> Stream index, the tf tree and the warnings met on the way."""

    def __init__(self, path: Path, *, named: Mapping[str, str | None], progress: bool = True) -> None:
        self.path = str(path)
        self.warnings: list[str] = []
        self.tf = TfTree()
        self._lock = threading.Lock()
        self.closed = False
        self._reader = self._open_reader(path)
        try:
            self.format = "MCAP (ros1 profile)" if isinstance(self._reader, Ros1McapReader) \
                else _storage_name(path, self._reader.is2)
            self.ros1 = not self._reader.is2
            infos = self._reader.topics
            self.types = {t: i.msgtype for t, i in infos.items() if i.msgtype}
            self.counts = {t: int(i.msgcount) for t, i in infos.items()}
            self.duration_s = self._reader.duration / 1e9 if self._reader.message_count else 0.0
            self.choice: Choice = choose_topics(self.types, self.counts, self._peek, path=self.path, named=named)
            self.streams = {role: Stream(role, topic, self.types[topic], infos[topic].connections)
                            for role, topic in self.choice.topics.items()}
            self._index(progress)
        except BaseException:
            self.close()
            raise

    # -- opening -------------------------------------------------------------------------------------------------
    def _open_reader(self, path: Path) -> Any:
        mcap = _mcap_file(path)
        if mcap is not None and mcap_profile(mcap) == "ros1":
            try:
                return Ros1McapReader(mcap)
            except Exception as exc:  # the mcap library raises many types on damaged files
                raise SourceError(f"cannot open MCAP (ros1 profile): {exc}", path=str(path)) from None
        store = get_typestore(Stores.ROS2_HUMBLE)
        try:
            reader = AnyReader([path], default_typestore=store)
            reader.open()
        except Exception as exc:  # rosbags raises many types on damaged files; all are the user's input problem
            message = _reason(exc)
            mcap = _mcap_file(path)
            if mcap is not None and any(k in message for k in ("end magic", "MCAP footer", "summary offset")):
                return self._recover_mcap(mcap, store, message)
            raise SourceError(f"cannot open bag: {message}", path=str(path)) from None
        if any(not storage.chunks for storage in mcap_storages(reader)) and reader.message_count:
            self.warnings.append("the MCAP file has no chunk index (no summary): every frame is read by scanning "
                                 "the file; `mcap recover` can rebuild the index")
        if reader.is2 and reader.connections and all(
                c.msgdef.format == MessageDefinitionFormat.NONE for c in reader.connections):
            self.warnings.append("the bag stores no message definitions: decoded with the standard ROS 2 Humble "
                                 "types")
        return reader

    def _recover_mcap(self, mcap: Path, store: Any, message: str) -> AnyReader:
        try:
            reader, storage = recovering_reader(mcap, default_typestore=store)
            reader.open()
        except Exception as exc:
            raise SourceError(f"cannot open MCAP ({message}); recovery failed too ({exc})", path=str(mcap)) from None
        self.warnings.append(f"{mcap.name}: MCAP footer/summary missing (truncated recording, {message}); "
                             f"read {storage.recovered_bytes} of {storage.file_bytes} bytes by scanning; "
                             f"`mcap recover` can rebuild the index")
        return reader

    def _messages(self, connections: list[Any], start: int | None = None,
                  stop: int | None = None) -> Iterator[tuple[Any, int, bytes]]:
        generator = self._reader.messages(connections=connections, start=start, stop=stop)
        try:
            yield from generator
        finally:
            generator.close()

    def _peek(self, topic: str) -> Any:
        connections = [c for c in self._reader.connections if c.topic == topic]
        with contextlib.suppress(Exception):  # a damaged first message just leaves the topic unclassified
            for tries, (conn, _, raw) in enumerate(self._messages(connections)):
                with contextlib.suppress(Exception):
                    return self._reader.deserialize(raw, conn.msgtype)
                if tries >= 4:
                    break
        return None

    # -- index pass ----------------------------------------------------------------------------------------------
    def _index(self, progress: bool) -> None:
        by_topic = {s.topic: s for s in self.streams.values()}
        connections = [c for s in self.streams.values() for c in s.connections]
        total = sum(int(c.msgcount) for c in connections)
        bar = Progress(total, f"indexing {Path(self.path).name}", enabled=progress)
        try:
            for conn, log_ns, raw in self._messages(connections):
                bar.update()
                stream = by_topic[conn.topic]
                try:
                    self._index_message(stream, self._reader.deserialize(raw, conn.msgtype), log_ns)
                except Exception as exc:  # a corrupt payload of any kind: count it, keep the rest of the bag
                    stream.corrupt += 1
                    stream.first_error = stream.first_error or f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # the container breaks part way (truncated or corrupt file): keep what was read
            self.warnings.append(f"reading stopped after {bar.done} of {total} messages ({type(exc).__name__}: "
                                 f"{exc}); frames after that point are not available")
        finally:
            bar.close()
        for stream in self.streams.values():
            if stream.corrupt:
                self.warnings.append(f"topic {stream.topic}: skipped {stream.corrupt} corrupt message(s) "
                                     f"(first: {stream.first_error})")
            if stream.empty:
                self.warnings.append(f"topic {stream.topic}: skipped {stream.empty} empty message(s)")

    def _index_message(self, stream: Stream, message: Any, log_ns: int) -> None:
        role = stream.role
        if stream.msgtype == TF:
            self.tf.add_message(message, static=role == "tf_static")
            stream.add(log_ns, log_ns)
            return
        stamp = stamp_ns(message) or log_ns
        if stream.frame_id is None:
            stream.frame_id = str(message.header.frame_id).lstrip("/")
        if stream.msgtype in (CLOUD, IMAGE) and (int(message.height) * int(message.width) == 0
                                                 or len(message.data) == 0):
            stream.empty += 1
            return
        if stream.msgtype == COMPRESSED and len(message.data) == 0:
            stream.empty += 1
            return
        value: Any = None
        if role == "pose":
            value = pose_value(message, stream.msgtype)
            if stream.child_frame_id is None:
                stream.child_frame_id = child_frame(message, stream.msgtype)
        elif role == "camera_info":
            value = intrinsics_from_info(message, ros1=self.ros1)
        elif role == "goal":
            value = goal_value(message, stream.msgtype)
        if stream.size is None and stream.msgtype in (CLOUD, IMAGE):
            stream.size = (int(message.height), int(message.width))
            stream.detail = ", ".join(field_names(message)) if stream.msgtype == CLOUD else str(message.encoding)
        elif stream.size is None and role == "camera_info":
            stream.size = value[1]
        stream.add(log_ns, stamp, value)


    # -- reading again -------------------------------------------------------------------------------------------
    def read(self, stream: Stream, k: int, *, frame: int) -> Any:
        """Message k of a stream, deserialized (found again by its bag time and ordinal)."""
        log_ns, wanted = stream.log_ns[k], stream.ordinal[k]
        with self._lock:
            if self.closed:
                raise SourceError("the bag is closed", path=self.path)
            try:
                for j, (conn, _, raw) in enumerate(self._messages(stream.connections, log_ns, log_ns + 1)):
                    if j == wanted:
                        return self._reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # the message was readable while indexing; report whatever broke now
                raise SourceError(f"cannot read message ({exc})", path=self.path, topic=stream.topic,
                                  frame=frame) from None
        raise SourceError("message not found again at its indexed time", path=self.path, topic=stream.topic,
                          frame=frame)

    def close(self) -> None:
        """Close the bag."""
        with self._lock:
            if not self.closed:
                with contextlib.suppress(Exception):
                    self._reader.close()
            self.closed = True
