"""Which topic of a bag plays which role (LiDAR, camera cloud, depth, colour, labels, pose, ...).

Named topics win (checked for existence and type). Otherwise a role is filled by message type, looking at a
topic's first message where the type alone is ambiguous (a PointCloud2 with an rgb field is a camera cloud, one
without is a LiDAR; an Image's encoding tells depth from colour), then by name hints, then by message count.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import SourceError
from .images import COLOR_ENCODINGS, DEPTH_ENCODINGS, LABEL_ENCODINGS
from .pointcloud2 import has_color

CLOUD = "sensor_msgs/msg/PointCloud2"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
TF = "tf2_msgs/msg/TFMessage"

ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "lidar": (CLOUD,), "camera_cloud": (CLOUD,), "depth": (IMAGE,), "camera_info": (INFO,),
    "color": (IMAGE, COMPRESSED), "labels": (IMAGE, COMPRESSED), "pose": (ODOMETRY, POSE_STAMPED, POSE_COV, TF),
    "goal": (POINT_STAMPED, POSE_STAMPED), "tf_static": (TF,),
}
# Name hints per role, strongest first: a topic matching an earlier pattern wins.
_HINTS: dict[str, tuple[str, ...]] = {
    "lidar": (r"velodyne|lidar|vlp|ouster|os1|hesai|livox|mid/points", r"points|scan|pcl|cloud"),
    "labels": (r"label|seg|semantic|class|mask",),
    "depth": (r"depth",),
    "color": (r"colou?r|rgb", r"image"),
    "pose": (r"ground_truth", r"odom", r"pose|state"),
    "goal": (r"goal",),
}


def _hint_rank(role: str, topic: str) -> int:
    """0 when the role's strongest name hint matches the topic, 1 for the next, ...; len(hints) for none."""
    patterns = _HINTS.get(role, ())
    return next((i for i, p in enumerate(patterns) if re.search(p, topic, flags=re.IGNORECASE)), len(patterns))


def _hinted(role: str, topic: str) -> bool:
    return _hint_rank(role, topic) < len(_HINTS[role])


@dataclass
class Choice:
    """The topic chosen for each role and how ("named" or "by type"), plus notes for the report."""

    topics: dict[str, str] = field(default_factory=dict)
    how: dict[str, str] = field(default_factory=dict)
    alternatives: dict[str, list[str]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _types_seen(types: Mapping[str, str]) -> str:
    return ", ".join(f"{topic} ({msgtype})" for topic, msgtype in sorted(types.items())) or "no topics"


def choose_topics(types: Mapping[str, str], counts: Mapping[str, int], peek: Callable[[str], Any], *,
                  path: str, named: Mapping[str, str | None]) -> Choice:
    """Assign topics to roles. `types` topic -> msgtype, `peek(topic)` its first message (or None).

    `named` maps lidar/camera/color/info/labels/pose to a topic the user gave (or None).
    """
    choice = Choice()
    taken: set[str] = set()

    def check(role_names: tuple[str, ...], topic: str, option: str) -> str:
        if topic not in types:
            raise SourceError(f"{option} {topic}: no such topic; the bag has: {_types_seen(types)}", path=path)
        wanted = {t for role in role_names for t in ROLE_TYPES[role]}
        if types[topic] not in wanted:
            raise SourceError(f"{option} {topic} is {types[topic]}, expected {' or '.join(sorted(wanted))}",
                              path=path, topic=topic)
        return topic

    def put(role: str, topic: str | None, how: str, others: list[str] | None = None) -> None:
        if topic:
            choice.topics[role], choice.how[role] = topic, how
            taken.add(topic)
            if others:
                choice.alternatives[role] = [t for t in others if t != topic]

    def pick(role: str, candidates: list[str]) -> None:
        candidates = [t for t in candidates if t not in taken]
        if not candidates or role in choice.topics:
            return
        best = sorted(candidates, key=lambda t: (_hint_rank(role, t), -counts.get(t, 0), t))[0]
        put(role, best, "by type", candidates)

    of_type = {msgtype: sorted(t for t, m in types.items() if m == msgtype) for msgtype in set(types.values())}
    first = {t: peek(t) for t in types if types[t] in (CLOUD, IMAGE)}

    if named.get("lidar"):
        put("lidar", check(("lidar",), named["lidar"], "--lidar-topic"), "named")
    camera = named.get("camera")
    if camera:
        check(("camera_cloud", "depth"), camera, "--camera-topic")
        put("camera_cloud" if types[camera] == CLOUD else "depth", camera, "named")
    for role, key, option in (("color", "color", "--color-topic"), ("camera_info", "info", "--info-topic"),
                              ("labels", "labels", "--label-topic"), ("pose", "pose", "--pose-topic")):
        if named.get(key):
            put(role, check((role,), named[key], option), "named")  # type: ignore[arg-type]

    clouds = of_type.get(CLOUD, [])
    colored = [t for t in clouds if first.get(t) is not None and has_color(first[t])]
    pick("lidar", [t for t in clouds if t not in colored])
    if "depth" not in choice.topics:
        pick("camera_cloud", [t for t in colored if int(first[t].height) > 1])
    images = of_type.get(IMAGE, [])
    compressed = of_type.get(COMPRESSED, [])
    encoding = {t: str(first[t].encoding) for t in images if first.get(t) is not None}
    pick("labels", [t for t in images + compressed if _hinted("labels", t)
                    and (t in compressed or encoding.get(t) in LABEL_ENCODINGS)])
    pick("depth", [t for t in images if encoding.get(t) in DEPTH_ENCODINGS and not _hinted("labels", t)])
    pick("color", [t for t in images if encoding.get(t) in COLOR_ENCODINGS and not _hinted("labels", t)
                   and (encoding[t] != "mono8" or _hinted("color", t))]
         + [t for t in compressed if not _hinted("labels", t) and not _hinted("depth", t)])
    if "depth" in choice.topics:
        depth_ns = choice.topics["depth"].rsplit("/", 1)[0]
        infos = of_type.get(INFO, [])
        same_ns = [t for t in infos if t.rsplit("/", 1)[0] == depth_ns]
        pick("camera_info", same_ns or infos)
    pose_candidates = (of_type.get(ODOMETRY, []) or
                       [t for t in of_type.get(POSE_STAMPED, []) + of_type.get(POSE_COV, [])
                        if not _hinted("goal", t)] or [t for t in of_type.get(TF, []) if t == "/tf"])
    pick("pose", pose_candidates)
    pick("goal", [t for t in of_type.get(POINT_STAMPED, []) + of_type.get(POSE_STAMPED, []) if _hinted("goal", t)])
    if "/tf_static" in types and types["/tf_static"] == TF:
        put("tf_static", "/tf_static", "by name")

    if "lidar" not in choice.topics:
        raise SourceError(f"no LiDAR topic (a sensor_msgs/msg/PointCloud2 without rgb); the bag has: "
                          f"{_types_seen(types)}; name one with --lidar-topic", path=path)
    return choice
