"""ROS 1 and ROS 2 (sqlite3, mcap) bags -> Frames, with no ROS install: rosbags' AnyReader.

Opening a bag (1) chooses a topic per role (bagtopics.py), (2) indexes those topics in one pass with a progress
line: for every message its bag time, header stamp and ordinal, decoding only the small ones (poses, tf,
camera info, goal) and counting corrupt or empty messages, (3) synchronizes the camera streams and the pose to
the LiDAR within `config.sensors.sync_slop_s` (sync.py), (4) takes the extrinsics from /tf_static, else from the
config. `src[i]` then reads just the messages of frame i by their bag time, so memory stays at a few frames
whatever the bag's size. A bag that breaks part way yields the frames read before the break; `describe()`
reports what was skipped and why.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import Stores, get_typestore

from ..config import Config
from ..errors import FrameError, SourceError
from ..frame import Frame
from .bagtopics import CLOUD, COMPRESSED, IMAGE, ODOMETRY, POINT_STAMPED, POSE_COV, TF, Choice, choose_topics
from .images import (
    COLOR_ENCODINGS,
    DEPTH_ENCODINGS,
    LABEL_ENCODINGS,
    compressed_labels,
    compressed_rgb,
    image_depth,
    image_labels,
    image_rgb,
    intrinsics_from_info,
)
from .mcap_recovery import recovering_reader
from .pointcloud2 import field_names, has_color, read_rgb, read_xyz
from .progress import Progress
from .source import Source, stamp_summary
from .sync import latest_before, match_one_to_one, nearest_within
from .tf import TfTree, pose_matrix

SYNCED = ("camera_cloud", "depth", "color", "labels")
CAMERA_ROLES = ("camera_cloud", "depth", "color", "labels", "camera_info")
_ENCODINGS = {"depth": DEPTH_ENCODINGS, "color": COLOR_ENCODINGS, "labels": LABEL_ENCODINGS}
_BASE_FRAMES = ("base_link", "base_footprint", "base")


@dataclass
class _Stream:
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


def _stamp(message: Any) -> int:
    stamp = message.header.stamp
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _storage_name(path: Path, is2: bool) -> str:
    if not is2:
        return "ROS 1 bag"
    files = [path] if path.is_file() else list(path.iterdir())
    return "ROS 2 bag (mcap)" if any(f.suffix == ".mcap" for f in files) else "ROS 2 bag (sqlite3)"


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


def _mcap_storages(reader: AnyReader) -> list[McapReader]:
    """The MCAP storage readers under an open AnyReader (none for ROS 1 and sqlite3)."""
    found = []
    for bag in reader.readers:
        storage = getattr(bag, "storage", None)
        for part in getattr(storage, "storages", [storage]):
            if isinstance(part, McapReader):
                found.append(part)
    return found


class RosbagSource(Source):
    """Synchronized frames of a ROS 1 / ROS 2 bag, read on demand. See the module docstring."""

    kind = "rosbag"

    def __init__(self, path: str | Path, *, lidar_topic: str | None = None, camera_topic: str | None = None,
                 pose_topic: str | None = None, color_topic: str | None = None, info_topic: str | None = None,
                 label_topic: str | None = None, config: Config | None = None, progress: bool = True) -> None:
        super().__init__(str(path))
        self.config = Config() if config is None else config
        self.slop_ns = round(self.config.sensors.sync_slop_s * 1e9)
        self.warnings: list[str] = []
        self.tf = TfTree()
        self._by_stamp: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._lock = threading.Lock()
        self._reader = self._open_reader(Path(path))
        try:
            self.format = _storage_name(Path(path), self._reader.is2)
            self.ros1 = not self._reader.is2
            infos = self._reader.topics
            self._types = {t: i.msgtype for t, i in infos.items() if i.msgtype}
            self._counts = {t: int(i.msgcount) for t, i in infos.items()}
            named = {"lidar": lidar_topic, "camera": camera_topic, "pose": pose_topic, "color": color_topic,
                     "info": info_topic, "labels": label_topic}
            self.choice: Choice = choose_topics(self._types, self._counts, self._peek, path=self.path, named=named)
            self._streams = {role: _Stream(role, topic, self._types[topic], infos[topic].connections)
                             for role, topic in self.choice.topics.items()}
            self._index(progress)
            self._check_camera()
            self._extrinsics()
            self._sync()
        except BaseException:
            self.close()
            raise

    # -- opening -------------------------------------------------------------------------------------------------
    def _open_reader(self, path: Path) -> AnyReader:
        store = get_typestore(Stores.ROS2_HUMBLE)
        try:
            reader = AnyReader([path], default_typestore=store)
            reader.open()
        except Exception as exc:  # rosbags raises many types on damaged files; all are the user's input problem
            message = str(exc.args[0]) if exc.args else type(exc).__name__
            mcap = _mcap_file(path)
            if mcap is not None and any(k in message for k in ("end magic", "MCAP footer", "summary offset")):
                return self._recover_mcap(mcap, store, message)
            raise SourceError(f"cannot open bag: {_explain(message)}", path=str(path)) from None
        if any(not storage.chunks for storage in _mcap_storages(reader)) and reader.message_count:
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
        by_topic = {s.topic: s for s in self._streams.values()}
        connections = [c for s in self._streams.values() for c in s.connections]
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
        for stream in self._streams.values():
            if stream.corrupt:
                self.warnings.append(f"topic {stream.topic}: skipped {stream.corrupt} corrupt message(s) "
                                     f"(first: {stream.first_error})")
            if stream.empty:
                self.warnings.append(f"topic {stream.topic}: skipped {stream.empty} empty message(s)")

    def _index_message(self, stream: _Stream, message: Any, log_ns: int) -> None:
        role = stream.role
        if stream.msgtype == TF:
            self.tf.add_message(message, static=role == "tf_static")
            stream.add(log_ns, log_ns)
            return
        stamp = _stamp(message) or log_ns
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
            pose = message.pose if stream.msgtype == "geometry_msgs/msg/PoseStamped" else message.pose.pose
            value = pose_matrix(pose)
            if not np.all(np.isfinite(value)):
                raise FrameError("pose contains NaN or Inf")
            if stream.msgtype == ODOMETRY and stream.child_frame_id is None:
                stream.child_frame_id = str(message.child_frame_id).lstrip("/")
        elif role == "camera_info":
            value = intrinsics_from_info(message, ros1=self.ros1)
        elif role == "goal":
            point = message.point if stream.msgtype == POINT_STAMPED else message.pose.position
            value = (float(point.x), float(point.y))
        if stream.size is None and stream.msgtype in (CLOUD, IMAGE):
            stream.size = (int(message.height), int(message.width))
            stream.detail = ", ".join(field_names(message)) if stream.msgtype == CLOUD else str(message.encoding)
        elif stream.size is None and role == "camera_info":
            stream.size = value[1]
        stream.add(log_ns, stamp, value)

    # -- checks, extrinsics, sync --------------------------------------------------------------------------------
    def _check_camera(self) -> None:
        streams = self._streams
        for role, encodings in _ENCODINGS.items():
            stream = streams.get(role)
            if stream is not None and stream.msgtype == IMAGE and stream.detail not in (None, *encodings):
                raise SourceError(f"image encoding {stream.detail!r} is not supported for {role.replace('_', ' ')} "
                                  f"(supported: {', '.join(encodings)})", path=self.path, topic=stream.topic)
        cloud = streams.get("camera_cloud")
        if cloud is not None and cloud.size is not None and cloud.size[0] <= 1:
            raise SourceError(f"the camera cloud must be organized (height > 1), got {cloud.size[1]} x "
                              f"{cloud.size[0]} (width x height)", path=self.path, topic=cloud.topic)
        sized = [s for role in CAMERA_ROLES if (s := streams.get(role)) is not None and s.size is not None]
        for stream in sized[1:]:
            if stream.size != sized[0].size:
                (h, w), (rh, rw) = stream.size, sized[0].size  # type: ignore[misc]
                raise SourceError(f"image of another size than the camera: {stream.topic} is {w} x {h}, "
                                  f"{sized[0].topic} is {rw} x {rh} (width x height)", path=self.path,
                                  topic=stream.topic)
        info = streams.get("camera_info")
        if "depth" in streams and "camera_cloud" not in streams and (info is None or not info.count):
            self.warnings.append(f"topic {streams['depth'].topic}: depth images without a CameraInfo topic cannot "
                                 f"make a camera cloud; ignored (name one with --info-topic)")
            del streams["depth"]

    def _extrinsics(self) -> None:
        sensors = self.config.sensors
        pose = self._streams.get("pose")
        candidates = [pose.child_frame_id] if pose is not None and pose.child_frame_id else []
        known = self.tf.frames
        self.base_frame = next((f for f in [*candidates, *_BASE_FRAMES] if f in known), candidates[0]
                               if candidates else "base_link")
        lidar_frame = self._streams["lidar"].frame_id or ""
        camera = next((self._streams[r] for r in SYNCED if r in self._streams), None)
        camera_frame = camera.frame_id if camera is not None else None
        self.extrinsics: dict[str, dict[str, Any]] = {}
        for name, frame_id, fallback in (("lidar", lidar_frame, sensors.base_to_lidar),
                                         ("camera", camera_frame, sensors.base_to_camera)):
            transform = self.tf.lookup(self.base_frame, frame_id) if frame_id else None
            source = "tf_static" if transform is not None else "config"
            self.extrinsics[name] = {"frame_id": frame_id, "source": source,
                                     "matrix": transform if transform is not None else fallback()}
        if self.extrinsics["lidar"]["source"] == "config" and "tf_static" in self._streams:
            self.warnings.append(f"/tf_static has no path {self.base_frame} -> {lidar_frame}: LiDAR extrinsics "
                                 f"from the config")

    def _pose_at(self, t_ns: int) -> np.ndarray | None:
        stream = self._streams.get("pose")
        if stream is None:
            return np.eye(4)
        if stream.msgtype == TF:
            world = self.tf.root_of(self.base_frame)
            return self.tf.lookup(world, self.base_frame, t_ns=t_ns, slop_ns=self.slop_ns)
        order, stamps = self._sorted(stream)
        index = nearest_within(stamps, t_ns, self.slop_ns)
        return None if index < 0 else stream.values[order[index]]

    def _sync(self) -> None:
        lidar = self._streams["lidar"]
        if lidar.count == 0:
            raise SourceError("no readable LiDAR messages" + (f": {'; '.join(self.warnings)}" if self.warnings else ""),
                              path=self.path, topic=lidar.topic)
        order = np.argsort(np.asarray(lidar.stamp_ns, dtype=np.int64), kind="stable")
        stamps = np.asarray(lidar.stamp_ns, dtype=np.int64)[order]
        keep = np.ones(order.size, dtype=bool)
        self.dropped: dict[str, int] = {}
        columns: dict[str, np.ndarray] = {"lidar": order}
        for role in SYNCED:
            stream = self._streams.get(role)
            if stream is None:
                continue
            match = match_one_to_one(stamps, np.asarray(stream.stamp_ns, dtype=np.int64), self.slop_ns)
            self.dropped[f"no {role.replace('_', ' ')} within slop"] = int((keep & (match < 0)).sum())
            keep &= match >= 0
            columns[role] = match
        pose = self._streams.get("pose")
        poses = [self._pose_at(int(t)) if k else None for t, k in zip(stamps, keep, strict=True)]
        missing_pose = np.array([p is None for p in poses]) & keep
        if pose is not None:
            self.dropped["no pose within slop"] = int(missing_pose.sum())
        keep &= ~missing_pose
        self._rows = {role: column[keep] for role, column in columns.items()}
        self._poses = [p for p, k in zip(poses, keep, strict=True) if k]
        self._frame_ns = stamps[keep]
        self.unmatched = {self._streams[role].topic: self._streams[role].count - len(set(column.tolist()))
                          for role, column in self._rows.items() if role != "lidar"}

    # -- frames --------------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._frame_ns.size)

    @property
    def stamps(self) -> np.ndarray:
        """LiDAR header stamps (s) of the synchronized frames."""
        return self._frame_ns.astype(np.float64) / 1e9

    @contextlib.contextmanager
    def _reading(self, stream: _Stream, frame: int) -> Iterator[None]:
        try:
            yield
        except FrameError as exc:
            raise SourceError(str(exc), path=self.path, topic=stream.topic, frame=frame) from None

    def _fetch(self, role: str, frame: int) -> tuple[_Stream, Any]:
        stream = self._streams[role]
        k = int(self._rows[role][frame])
        log_ns, wanted = stream.log_ns[k], stream.ordinal[k]
        with self._lock:
            if self.closed:
                raise SourceError("the bag is closed", path=self.path)
            try:
                for j, (conn, _, raw) in enumerate(self._messages(stream.connections, log_ns, log_ns + 1)):
                    if j == wanted:
                        return stream, self._reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # the message was readable while indexing; report whatever broke now
                raise SourceError(f"cannot read message ({exc})", path=self.path, topic=stream.topic,
                                  frame=frame) from None
        raise SourceError("message not found again at its indexed time", path=self.path, topic=stream.topic,
                          frame=frame)

    def _nearest_value(self, role: str, t_ns: int, *, latest: bool = False) -> Any:
        stream = self._streams.get(role)
        if stream is None or not stream.count:
            return None
        order, stamps = self._sorted(stream)
        if latest:
            return stream.values[order[latest_before(stamps, t_ns)]]
        return stream.values[order[int(np.argmin(np.abs(stamps - t_ns)))]]

    def _sorted(self, stream: _Stream) -> tuple[np.ndarray, np.ndarray]:
        """(order, sorted stamps ns) of a stream, computed once."""
        if stream.role not in self._by_stamp:
            stamps = np.asarray(stream.stamp_ns, dtype=np.int64)
            order = np.argsort(stamps, kind="stable")
            self._by_stamp[stream.role] = (order, stamps[order])
        return self._by_stamp[stream.role]

    def _load(self, index: int) -> Frame:
        t_ns = int(self._frame_ns[index])
        stream, message = self._fetch("lidar", index)
        with self._reading(stream, index):
            organized = read_xyz(message, organized=True)
        points = organized.reshape(-1, 3)
        finite = np.isfinite(points).all(axis=1)
        if not finite.any():
            raise SourceError(f"LiDAR cloud has no finite points ({points.shape[0]} points, all NaN/Inf)",
                              path=self.path, topic=stream.topic, frame=index)
        meta: dict[str, Any] = {"lidar_nonfinite": int((~finite).sum()), "stamp_ns": t_ns,
                                "topics": {role: s.topic for role, s in self._streams.items()}}
        if organized.shape[0] > 1:
            meta["lidar_shape"] = [int(organized.shape[0]), int(organized.shape[1])]
        camera: dict[str, Any] = {}
        if "camera_cloud" in self._rows:
            stream, message = self._fetch("camera_cloud", index)
            with self._reading(stream, index):
                camera["camera_points"] = read_xyz(message, organized=True)
                if has_color(message):
                    camera["rgb"] = read_rgb(message)
        if "color" in self._rows:
            stream, message = self._fetch("color", index)
            with self._reading(stream, index):
                camera["rgb"] = compressed_rgb(message) if stream.msgtype == COMPRESSED else image_rgb(message)
        if "depth" in self._rows:
            stream, message = self._fetch("depth", index)
            with self._reading(stream, index):
                camera["depth"] = image_depth(message)
        info = self._nearest_value("camera_info", t_ns)
        if info is not None and ("depth" in self._rows or "camera_cloud" in self._rows):
            camera["intrinsics"] = info[0]
        if "labels" in self._rows:
            stream, message = self._fetch("labels", index)
            with self._reading(stream, index):
                camera["labels"] = compressed_labels(message) if stream.msgtype == COMPRESSED \
                    else image_labels(message)
            camera["class_names"] = tuple(self.config.sensors.class_names)
        goal = self._nearest_value("goal", t_ns, latest=True)
        try:
            return Frame(lidar_points=points, stamp=t_ns / 1e9, pose=self._poses[index], goal=goal,
                         T_base_lidar=self.extrinsics["lidar"]["matrix"],
                         T_base_camera=self.extrinsics["camera"]["matrix"], source=self.path, index=index,
                         meta=meta, **camera)
        except FrameError as exc:
            raise SourceError(str(exc), path=self.path, frame=index) from None

    # -- report --------------------------------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """Topics, chosen streams, sync result, extrinsics source and warnings; JSON-serialisable."""
        roles = {s.topic: role for role, s in self._streams.items()}
        duration = (self._reader.duration / 1e9) if self._reader.message_count else 0.0
        topics = {topic: {"type": msgtype, "count": self._counts.get(topic, 0), "role": roles.get(topic),
                          "rate_hz": round(self._counts.get(topic, 0) / duration, 3) if duration > 0 else None}
                  for topic, msgtype in sorted(self._types.items())}
        streams = {}
        for role, s in self._streams.items():
            streams[role] = {"topic": s.topic, "type": s.msgtype, "chosen": self.choice.how.get(role, "by type"),
                             "messages": self._counts.get(s.topic, 0), "usable": s.count, "corrupt": s.corrupt,
                             "empty": s.empty, **stamp_summary(np.asarray(s.stamp_ns) / 1e9)}
            if s.size is not None:
                streams[role]["size"] = f"{s.size[1]} x {s.size[0]}"
            if s.detail:
                streams[role]["fields" if s.msgtype == CLOUD else "encoding"] = s.detail
            if self.choice.alternatives.get(role):
                streams[role]["alternatives"] = self.choice.alternatives[role]
        return {
            "kind": self.kind, "path": self.path, "format": self.format, "frames": len(self),
            "duration_s": round(duration, 6), "streams": streams, "topics": topics, "missing": self._missing(),
            "sync": {"pivot": self._streams["lidar"].topic, "slop_s": self.slop_ns / 1e9,
                     "lidar_messages": self._streams["lidar"].count, "frames": len(self), "dropped": self.dropped,
                     "unmatched": self.unmatched},
            "extrinsics": {"base_frame": self.base_frame,
                           **{name: {"frame_id": e["frame_id"], "source": e["source"]}
                              for name, e in self.extrinsics.items()}},
            "warnings": list(self.warnings),
        }

    def _missing(self) -> list[str]:
        notes = []
        images = ", ".join(f"{t} ({m.rsplit('/', 1)[-1]})" for t, m in sorted(self._types.items())
                           if m in (CLOUD, IMAGE, COMPRESSED) and t not in {s.topic for s in self._streams.values()})
        if not any(r in self._streams for r in ("camera_cloud", "depth")):
            notes.append("camera: no organized PointCloud2 with rgb and no depth Image (16UC1/32FC1) + CameraInfo"
                         + (f"; unused image/cloud topics: {images}" if images else "") + " (name one with "
                         "--camera-topic)")
        if "pose" not in self._streams:
            kinds = ", ".join(t.rsplit("/", 1)[-1] for t in (ODOMETRY, "geometry_msgs/msg/PoseStamped", POSE_COV, TF))
            notes.append(f"pose: no {kinds} (/tf) topic; frames get the identity pose (name one with --pose-topic)")
        return notes

    def close(self) -> None:
        """Close the bag."""
        with self._lock:
            if not self.closed:
                with contextlib.suppress(Exception):
                    self._reader.close()
            super().close()
