"""ROS 1 and ROS 2 (sqlite3, mcap) bags -> Frames, with no ROS install (rosbags' AnyReader).

Opening a bag indexes the topics chosen for each role once (bagindex.py, with a progress line), checks that
the camera streams agree in size and encoding, takes the extrinsics from /tf_static (else from
`config.sensors`), and synchronizes the camera streams and the pose to the LiDAR within
`config.sensors.sync_slop_s` (sync.py). `src[i]` then reads just the messages of frame i by their bag time, so
memory stays at a few frames whatever the bag's size. A bag that breaks part way yields the frames read before
the break; `describe()` reports what was skipped and why.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..errors import SourceError
from ..frame import Frame
from .bagindex import BagIndex, Stream
from .bagtopics import CLOUD, COMPRESSED, IMAGE, ODOMETRY, POSE_COV, TF
from .images import COLOR_ENCODINGS, DEPTH_ENCODINGS, LABEL_ENCODINGS
from .messages import RoleMessage, build_frame
from .source import Source, stamp_summary
from .sync import latest_before, match_one_to_one, nearest_within

SYNCED = ("camera_cloud", "depth", "color", "labels")
CAMERA_ROLES = ("camera_cloud", "depth", "color", "labels", "camera_info")
_ENCODINGS = {"depth": DEPTH_ENCODINGS, "color": COLOR_ENCODINGS, "labels": LABEL_ENCODINGS}
_BASE_FRAMES = ("base_link", "base_footprint", "base")


class RosbagSource(Source):
    """Synchronized frames of a ROS 1 / ROS 2 bag, read on demand. See the module docstring."""

    kind = "rosbag"

    def __init__(self, path: str | Path, *, lidar_topic: str | None = None, camera_topic: str | None = None,
                 pose_topic: str | None = None, color_topic: str | None = None, info_topic: str | None = None,
                 label_topic: str | None = None, config: Config | None = None, progress: bool = True) -> None:
        super().__init__(str(path))
        self.config = Config() if config is None else config
        self.slop_ns = round(self.config.sensors.sync_slop_s * 1e9)
        self._by_stamp: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        named = {"lidar": lidar_topic, "camera": camera_topic, "pose": pose_topic, "color": color_topic,
                 "info": info_topic, "labels": label_topic}
        self.bag = BagIndex(Path(path), named=named, progress=progress)
        self._streams = self.bag.streams
        try:
            self._check_camera()
            self._extrinsics()
            self._sync()
        except BaseException:
            self.close()
            raise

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
            self.bag.warnings.append(f"topic {streams['depth'].topic}: depth images without a CameraInfo topic "
                                     f"cannot make a camera cloud; ignored (name one with --info-topic)")
            del streams["depth"]

    def _extrinsics(self) -> None:
        sensors = self.config.sensors
        pose = self._streams.get("pose")
        candidates = [pose.child_frame_id] if pose is not None and pose.child_frame_id else []
        known = self.bag.tf.frames
        self.base_frame = next((f for f in [*candidates, *_BASE_FRAMES] if f in known), candidates[0]
                               if candidates else "base_link")
        lidar_frame = self._streams["lidar"].frame_id or ""
        camera = next((self._streams[r] for r in SYNCED if r in self._streams), None)
        camera_frame = camera.frame_id if camera is not None else None
        self.extrinsics: dict[str, dict[str, Any]] = {}
        for name, frame_id, fallback in (("lidar", lidar_frame, sensors.base_to_lidar),
                                         ("camera", camera_frame, sensors.base_to_camera)):
            transform = self.bag.tf.lookup(self.base_frame, frame_id) if frame_id else None
            source = "tf_static" if transform is not None else "config"
            self.extrinsics[name] = {"frame_id": frame_id, "source": source,
                                     "matrix": transform if transform is not None else fallback()}
        if self.extrinsics["lidar"]["source"] == "config" and "tf_static" in self._streams:
            self.bag.warnings.append(f"/tf_static has no path {self.base_frame} -> {lidar_frame}: LiDAR "
                                     f"extrinsics from the config")

    def _pose_at(self, t_ns: int) -> np.ndarray | None:
        stream = self._streams.get("pose")
        if stream is None:
            return np.eye(4)
        if stream.msgtype == TF:
            world = self.bag.tf.root_of(self.base_frame)
            return self.bag.tf.lookup(world, self.base_frame, t_ns=t_ns, slop_ns=self.slop_ns)
        order, stamps = self._sorted(stream)
        index = nearest_within(stamps, t_ns, self.slop_ns)
        return None if index < 0 else stream.values[order[index]]

    def _sync(self) -> None:
        lidar = self._streams["lidar"]
        if lidar.count == 0:
            reasons = f": {'; '.join(self.bag.warnings)}" if self.bag.warnings else ""
            raise SourceError(f"no readable LiDAR messages{reasons}", path=self.path, topic=lidar.topic)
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

    def _fetch(self, role: str, frame: int) -> tuple[Stream, Any]:
        stream = self._streams[role]
        return stream, self.bag.read(stream, int(self._rows[role][frame]), frame=frame)

    def _nearest_value(self, role: str, t_ns: int, *, latest: bool = False) -> Any:
        stream = self._streams.get(role)
        if stream is None or not stream.count:
            return None
        order, stamps = self._sorted(stream)
        if latest:
            return stream.values[order[latest_before(stamps, t_ns)]]
        return stream.values[order[int(np.argmin(np.abs(stamps - t_ns)))]]

    def _sorted(self, stream: Stream) -> tuple[np.ndarray, np.ndarray]:
        """(order, sorted stamps ns) of a stream, computed once."""
        if stream.role not in self._by_stamp:
            stamps = np.asarray(stream.stamp_ns, dtype=np.int64)
            order = np.argsort(stamps, kind="stable")
            self._by_stamp[stream.role] = (order, stamps[order])
        return self._by_stamp[stream.role]

    def _load(self, index: int) -> Frame:
        t_ns = int(self._frame_ns[index])
        messages = {}
        for role in ("lidar", *SYNCED):
            if role in self._rows:
                stream, message = self._fetch(role, index)
                messages[role] = RoleMessage(stream.topic, stream.msgtype, message)
        info = self._nearest_value("camera_info", t_ns)
        return build_frame(messages, stamp=t_ns, pose=self._poses[index], goal=self._nearest_value("goal", t_ns,
                                                                                                   latest=True),
                           intrinsics=None if info is None else info[0],
                           base_to_lidar=self.extrinsics["lidar"]["matrix"],
                           base_to_camera=self.extrinsics["camera"]["matrix"],
                           class_names=tuple(self.config.sensors.class_names), source=self.path, index=index,
                           topics={role: s.topic for role, s in self._streams.items()})

    # -- report --------------------------------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """Topics, chosen streams, sync result, extrinsics source and warnings; JSON-serialisable."""
        roles = {s.topic: role for role, s in self._streams.items()}
        duration = self.bag.duration_s
        topics = {topic: {"type": msgtype, "count": self.bag.counts.get(topic, 0), "role": roles.get(topic),
                          "rate_hz": round((self.bag.counts.get(topic, 0) - 1) / duration, 3)
                          if duration > 0 and self.bag.counts.get(topic, 0) > 1 else None}
                  for topic, msgtype in sorted(self.bag.types.items())}
        streams = {}
        for role, s in self._streams.items():
            streams[role] = {"topic": s.topic, "type": s.msgtype, "chosen": self.bag.choice.how.get(role, "by type"),
                             "messages": self.bag.counts.get(s.topic, 0), "usable": s.count, "corrupt": s.corrupt,
                             "empty": s.empty, **stamp_summary(np.asarray(s.stamp_ns) / 1e9)}
            if s.size is not None:
                streams[role]["size"] = f"{s.size[1]} x {s.size[0]}"
            if s.detail:
                streams[role]["fields" if s.msgtype == CLOUD else "encoding"] = s.detail
            if self.bag.choice.alternatives.get(role):
                streams[role]["alternatives"] = self.bag.choice.alternatives[role]
        return {
            "kind": self.kind, "path": self.path, "format": self.bag.format, "frames": len(self),
            "duration_s": round(duration, 6), "streams": streams, "topics": topics, "missing": self._missing(),
            "sync": {"pivot": self._streams["lidar"].topic, "slop_s": self.slop_ns / 1e9,
                     "lidar_messages": self._streams["lidar"].count, "frames": len(self), "dropped": self.dropped,
                     "unmatched": self.unmatched},
            "extrinsics": {"base_frame": self.base_frame,
                           **{name: {"frame_id": e["frame_id"], "source": e["source"]}
                              for name, e in self.extrinsics.items()}},
            "warnings": list(self.bag.warnings),
        }

    def _missing(self) -> list[str]:
        notes = []
        images = ", ".join(f"{t} ({m.rsplit('/', 1)[-1]})" for t, m in sorted(self.bag.types.items())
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
        self.bag.close()
        super().close()
