"""Live messages -> the newest synchronized scan, by the bag loader's rules (core/io/sync.py), never a queue.

The LiDAR is the pivot. For each scan, every camera role (camera cloud, colour, depth, labels) takes its
nearest message within the slop that no earlier scan used (one to one), the pose its nearest sample within the
slop (odometry / pose topics, or /tf), the camera info its nearest message, the goal its latest one at or before
the scan. A live stream cannot look ahead, so a role is decided for a scan once a message stamped at or after
the scan has come (none later can be nearer) or when `wait_s` has passed since the scan arrived. A slowly
published role (goal, camera info: nothing for `streaming_s`) is not waited for. Only the newest decided scan
is handed out; older pending scans are dropped and counted, as are scans without a partner within the slop.
A LiDAR stamp that goes back (a replayed bag, a restarted simulator) starts the buffers afresh.
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...config import Config
from ..bagtopics import TF
from ..images import intrinsics_from_info
from ..messages import RoleMessage, child_frame, goal_value, pose_value, stamp_ns
from ..tf import TfTree

SYNCED = ("camera_cloud", "depth", "color", "labels")
LOOKED_UP = ("pose", "camera_info", "goal")
BUFFER = 32                  # messages kept per role: a few seconds at sensor rates
PENDING = 4                  # scans waiting for partners
TF_KEEP_NS = 10 * 10**9      # dynamic tf samples kept, ns
_BASE_FRAMES = ("base_link", "base_footprint", "base")


@dataclass(frozen=True)
class Assembled:
    """One synchronized scan ready to become a Frame (core.io.messages.build_frame takes it from here)."""

    stamp_ns: int
    messages: dict[str, RoleMessage]
    pose: np.ndarray
    goal: tuple[float, float] | None
    intrinsics: np.ndarray | None
    base_to_lidar: np.ndarray
    base_to_camera: np.ndarray
    extrinsics_from: str        # "tf_static" or "config"
    arrived: float              # perf_counter s when the scan's LiDAR message came


@dataclass
class _Entry:
    stamp: int
    value: Any                  # RoleMessage (synced roles) or the looked-up value
    arrived: float


@dataclass
class _Scan:
    stamp: int
    lidar: RoleMessage
    arrived: float


class FrameAssembler:
    """Buffers of the chosen roles' newest messages and the scans waiting for them; thread-safe."""

    def __init__(self, roles: Mapping[str, tuple[str, str]], *, config: Config, ros1: Mapping[str, bool],
                 wait_s: float = 0.5, streaming_s: float = 1.0) -> None:
        self.roles = dict(roles)                                  # role -> (topic, msgtype)
        self._role_of = {topic: role for role, (topic, _) in self.roles.items()}
        self._ros1 = dict(ros1)                                   # topic -> ROS 1 serialization
        self.config = config
        self.slop_ns = round(config.sensors.sync_slop_s * 1e9)
        self.wait_s, self.streaming_s = wait_s, streaming_s
        self.tf = TfTree()
        self._buffers: dict[str, deque[_Entry]] = {r: deque(maxlen=BUFFER) for r in self.roles
                                                   if r not in ("lidar", "tf_static")}
        self._last_seen: dict[str, float] = {}
        self._scans: deque[_Scan] = deque()
        self._used: dict[str, int] = {}
        self._newest_lidar = -1
        self._lock = threading.Lock()
        self.dropped: Counter[str] = Counter()
        self.base_frame = "base_link"

    def topics(self) -> set[str]:
        """The topics the assembler reads."""
        return set(self._role_of)

    def add(self, topic: str, message: Any, arrived: float) -> Assembled | None:
        """Take one decoded message (`arrived`: perf_counter s); returns the newest scan it completes, if any."""
        role = self._role_of.get(topic)
        if role is None:
            return None
        _, msgtype = self.roles[role]
        with self._lock:
            self._last_seen[role] = arrived
            if msgtype == TF:
                self._add_tf(role, message)
            elif role == "lidar":
                self._add_scan(RoleMessage(topic, msgtype, message), arrived)
            else:
                self._add_entry(role, topic, msgtype, message, arrived)
            return self._take(arrived)

    def poll(self, now: float) -> Assembled | None:
        """The newest scan decided by now (perf_counter s): one whose waiting time ran out, if any."""
        with self._lock:
            return self._take(now)

    # ------------------------------------------------------------------ adding
    def _add_tf(self, role: str, message: Any) -> None:
        self.tf.add_message(message, static=role == "tf_static")
        if role != "tf_static":
            stamps = [t.header.stamp.sec * 10**9 + t.header.stamp.nanosec for t in message.transforms]
            if stamps:
                self._buffers[role].append(_Entry(max(stamps), None, 0.0))
                self.tf.prune(max(stamps) - TF_KEEP_NS)

    def _add_scan(self, lidar: RoleMessage, arrived: float) -> None:
        stamp = stamp_ns(lidar.message)
        if stamp < self._newest_lidar - self.slop_ns:           # time went back: start afresh
            self.dropped["time went back (stream restarted)"] += 1
            self._scans.clear()
            self._used.clear()
            self.tf.clear_dynamic()
            for buffer in self._buffers.values():
                kept = [e for e in buffer if e.stamp <= stamp + self.slop_ns]
                buffer.clear()
                buffer.extend(kept)
        self._newest_lidar = stamp
        self._scans.append(_Scan(stamp, lidar, arrived))
        while len(self._scans) > PENDING:
            self._scans.popleft()
            self.dropped["superseded while waiting"] += 1

    def _add_entry(self, role: str, topic: str, msgtype: str, message: Any, arrived: float) -> None:
        stamp = stamp_ns(message)
        if role == "pose":
            value: Any = pose_value(message, msgtype)
            self.base_frame = child_frame(message, msgtype) or self.base_frame
        elif role == "camera_info":
            value = intrinsics_from_info(message, ros1=self._ros1.get(topic, False))[0]
        elif role == "goal":
            value = goal_value(message, msgtype)
        else:
            value = RoleMessage(topic, msgtype, message)
        self._buffers[role].append(_Entry(stamp, value, arrived))

    # ------------------------------------------------------------------ deciding
    def _decided(self, role: str, scan: _Scan, now: float) -> bool:
        if role == "tf_static" and self.tf.static:
            return True
        buffer = self._buffers.get(role)
        if buffer and buffer[-1].stamp >= scan.stamp:
            return True
        if now - scan.arrived >= self.wait_s:
            return True
        if role in ("camera_info", "goal"):                      # published rarely: use what there is
            return now - self._last_seen.get(role, -1e9) > self.streaming_s
        return False

    def _nearest(self, role: str, stamp: int, *, slop: int | None, after: int = -1) -> _Entry | None:
        candidates = [e for e in self._buffers.get(role, ()) if e.stamp > after
                      and (slop is None or abs(e.stamp - stamp) <= slop)]
        return min(candidates, key=lambda e: (abs(e.stamp - stamp), e.stamp)) if candidates else None

    def _take(self, now: float) -> Assembled | None:
        for position in range(len(self._scans) - 1, -1, -1):
            scan = self._scans[position]
            if not all(self._decided(role, scan, now) for role in self.roles if role != "lidar"):
                continue
            older = position
            for _ in range(older):
                self._scans.popleft()
                self.dropped["superseded while waiting"] += 1
            self._scans.popleft()
            return self._assemble(scan)
        return None

    def _assemble(self, scan: _Scan) -> Assembled | None:
        messages = {"lidar": scan.lidar}
        for role in SYNCED:
            if role not in self.roles:
                continue
            entry = self._nearest(role, scan.stamp, slop=self.slop_ns, after=self._used.get(role, -1))
            if entry is None:
                self.dropped[f"no {role.replace('_', ' ')} within slop"] += 1
                return None
            messages[role] = entry.value
        pose = self._pose(scan.stamp)
        if pose is None:
            self.dropped["no pose within slop"] += 1
            return None
        for role in SYNCED:
            if role in messages:
                self._used[role] = stamp_ns(messages[role].message)
        info = self._nearest("camera_info", scan.stamp, slop=None)
        goal = self._latest_goal(scan.stamp)
        lidar, camera, source = self._extrinsics(scan.lidar, messages)
        return Assembled(scan.stamp, messages, pose, goal, None if info is None else info.value, lidar, camera,
                         source, scan.arrived)

    def _pose(self, stamp: int) -> np.ndarray | None:
        if "pose" not in self.roles:
            return np.eye(4)
        if self.roles["pose"][1] == TF:
            base = self._base_frame()
            return self.tf.lookup(self.tf.root_of(base), base, t_ns=stamp, slop_ns=self.slop_ns)
        entry = self._nearest("pose", stamp, slop=self.slop_ns)
        return None if entry is None else entry.value

    def _latest_goal(self, stamp: int) -> tuple[float, float] | None:
        entries = list(self._buffers.get("goal", ()))
        if not entries:
            return None
        before = [e for e in entries if e.stamp <= stamp]
        return (max(before, key=lambda e: e.stamp) if before else min(entries, key=lambda e: e.stamp)).value

    def _base_frame(self) -> str:
        known = self.tf.frames
        candidates = [self.base_frame, *_BASE_FRAMES]
        return next((f for f in candidates if f in known), self.base_frame)

    def _extrinsics(self, lidar: RoleMessage, messages: dict[str, RoleMessage]) -> tuple[np.ndarray, np.ndarray, str]:
        sensors = self.config.sensors
        base = self._base_frame()
        lidar_frame = str(lidar.message.header.frame_id).lstrip("/")
        camera = next((messages[r] for r in SYNCED if r in messages), None)
        to_lidar = self.tf.lookup(base, lidar_frame) if lidar_frame else None
        to_camera = self.tf.lookup(base, str(camera.message.header.frame_id).lstrip("/")) if camera else None
        source = "tf_static" if to_lidar is not None else "config"
        return (to_lidar if to_lidar is not None else sensors.base_to_lidar(),
                to_camera if to_camera is not None else sensors.base_to_camera(), source)
