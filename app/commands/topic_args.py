"""The topic options of the commands that read sensor streams (`frames`, `serve`): one per role."""

from __future__ import annotations

import argparse

# option -> (help, the role name open_source / the live stream take it as)
TOPIC_OPTIONS = {
    "--lidar-topic": ("LiDAR sensor_msgs/PointCloud2 topic", "lidar"),
    "--camera-topic": ("camera: an organized PointCloud2 with rgb, or a depth Image (16UC1 mm / 32FC1 m)", "camera"),
    "--pose-topic": ("pose: nav_msgs/Odometry, geometry_msgs/PoseStamped, PoseWithCovarianceStamped or /tf", "pose"),
    "--color-topic": ("colour Image or CompressedImage (jpeg/png)", "color"),
    "--info-topic": ("sensor_msgs/CameraInfo of the depth image", "info"),
    "--label-topic": ("label Image of class ids (mono8/mono16)", "labels"),
}


def add_topic_args(parser: argparse.ArgumentParser, *, what: str = "") -> None:
    """Add --lidar-topic ... --label-topic (topics left out are chosen by message type)."""
    for option, (text, _) in TOPIC_OPTIONS.items():
        parser.add_argument(option, metavar="TOPIC", help=text + what)


def named_topics(args: argparse.Namespace) -> dict[str, str | None]:
    """{role: topic or None} from the parsed topic options."""
    return {role: getattr(args, option[2:].replace("-", "_")) for option, (_, role) in TOPIC_OPTIONS.items()}
