"""Frames in and out: rosbags (ROS 1, ROS 2 sqlite3 / mcap), plain files, our .npz format, the shipped samples.

    from core.io import open_source
    src = open_source("run.bag", lidar_topic=None, camera_topic=None, pose_topic=None)
    len(src); frame = src[i]; src.stamps; src.describe()

`open_source` picks the loader from an explicit registry (first match wins), each loader declaring what it
accepts; loaders are imported only when used. Writing: `write_ros2_bag`, `write_ros1_bag`, `BagWriter`,
`save_frame`, `save_sequence`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import SourceError
from .npz import NpzSequence, load_frame, save_frame, save_sequence
from .source import FrameIndexError, FrameList, Source, unreadable
from .writer import DEFAULT_TOPICS, FRAME_IDS, BagWriter, write_ros1_bag, write_ros2_bag

if TYPE_CHECKING:
    from ..config import Config

__all__ = [
    "DEFAULT_TOPICS", "FRAME_IDS", "LOADERS", "BagWriter", "FrameIndexError", "FrameList", "Loader", "NpzSequence",
    "Source",
    "load_frame", "open_source", "sample_path", "save_frame", "save_sequence", "write_ros1_bag", "write_ros2_bag",
]

SAMPLES_DIR = Path(__file__).resolve().parents[2] / "samples"


def sample_path() -> Path:
    """The shipped sample sequence (samples/sequence, our .npz frames)."""
    return SAMPLES_DIR / "sequence"


@dataclass(frozen=True)
class Loader:
    """One source kind: a name, what it accepts (checked in registry order) and how to open it."""

    name: str
    description: str
    accepts: Callable[[Path], bool]
    open: Callable[..., Source]
    takes_topics: bool = False


def _is_ros1_bag(path: Path) -> bool:
    return path.is_file() and path.suffix == ".bag"


def _is_ros2_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or (
        path.is_file() and path.suffix in (".mcap", ".db3"))


def _open_rosbag(path: Path, **options: Any) -> Source:
    from .rosbag import RosbagSource

    return RosbagSource(path, **options)


def _is_npz_sequence(path: Path) -> bool:
    from .npz import numbered_frame_files

    return path.is_dir() and bool(numbered_frame_files(path))


def _open_npz_sequence(path: Path, **_: Any) -> Source:
    return NpzSequence(path)


def _is_frame_folder(path: Path) -> bool:
    return path.is_dir()


def _open_frame_folder(path: Path, **options: Any) -> Source:
    from .files import FolderSource

    return FolderSource(path, **options)


def _is_file(path: Path) -> bool:
    from .files import FILE_EXTENSIONS

    return path.is_file() and path.suffix.lower() in FILE_EXTENSIONS


def _open_file(path: Path, **options: Any) -> Source:
    from .files import FileSource

    return FileSource(path, **options)


LOADERS: list[Loader] = [
    Loader("ros1-bag", "ROS 1 .bag file", _is_ros1_bag, _open_rosbag, takes_topics=True),
    Loader("ros2-bag", "ROS 2 bag folder (metadata.yaml + .db3/.mcap), or a lone .mcap/.db3", _is_ros2_bag,
           _open_rosbag, takes_topics=True),
    Loader("npz-sequence", "folder of frame_<n>.npz (our format)", _is_npz_sequence, _open_npz_sequence),
    Loader("frame-folder", "folder of numbered files (pcd/ply/bin/npy/npz + png/jpg + json)", _is_frame_folder,
           _open_frame_folder),
    Loader("file", "one file: .pcd .ply .bin .npy .npz (+ images and .json beside it)", _is_file, _open_file),
]


def open_source(path: str | os.PathLike[str] | None = None, *, lidar_topic: str | None = None,
                camera_topic: str | None = None, pose_topic: str | None = None, color_topic: str | None = None,
                info_topic: str | None = None, label_topic: str | None = None, config: Config | None = None,
                progress: bool = True) -> Source:
    """Open frames from a bag, a frame folder, a file, or "sample"/None (the shipped sample sequence).

    Topics left None are chosen by message type (bags only). `config` supplies the fallback extrinsics, label
    class names and sync slop (`config.sensors`); `progress` prints an indexing progress line on stderr.
    """
    if path is None or str(path) == "sample":
        path = sample_path()
    target = Path(path).expanduser()
    if not target.exists():
        raise SourceError("no such file or folder", path=str(path))
    topics = {"lidar_topic": lidar_topic, "camera_topic": camera_topic, "pose_topic": pose_topic,
              "color_topic": color_topic, "info_topic": info_topic, "label_topic": label_topic}
    named = {key: value for key, value in topics.items() if value}
    try:
        for loader in LOADERS:
            if loader.accepts(target):
                if loader.takes_topics:
                    return loader.open(target, config=config, progress=progress, **topics)
                if named:
                    raise SourceError(f"{', '.join(k.replace('_', '-') for k in named)} apply to bags only; this is "
                                      f"a {loader.description}", path=str(path))
                return loader.open(target, config=config)
    except OSError as exc:              # a folder or file the OS refuses (permissions, a folder for a file, ...)
        raise unreadable(exc, str(path)) from None
    if target.suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".json"):
        raise SourceError("an image or sidecar alone is not a frame: open the LiDAR file beside it (files with the "
                          "same stem join it) or the folder of numbered frames", path=str(path))
    kinds = "; ".join(loader.description for loader in LOADERS)
    raise SourceError(f"not a source this workbench reads (it reads: {kinds})", path=str(path))
