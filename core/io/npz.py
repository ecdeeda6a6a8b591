"""The project's own frame format: one compressed `.npz` per Frame, and a folder of numbered ones.

A frame file holds the Frame's arrays under their field names (`lidar_points`, `pose`, `rgb`, `depth`, `labels`,
`camera_points`, `intrinsics`, `T_base_lidar`, `T_base_camera`, `goal`), `stamp`, `class_names` (a string
array), `meta` (a JSON string) and `format` = "vgnav-frame" with `version`. Labels are stored in the smallest
unsigned type that holds them and come back as int32. Nothing is pickled. A sequence is a folder of
`frame_000000.npz`, `frame_000001.npz`, ... (`save_sequence`), opened as an `NpzSequence`.
"""

from __future__ import annotations

import json
import os
import re
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FrameError, SourceError
from ..frame import Frame
from .arrays import load_arrays
from .source import Source, stamp_summary

FORMAT = "vgnav-frame"
VERSION = 1
_ARRAYS = ("lidar_points", "pose", "rgb", "depth", "labels", "camera_points", "intrinsics", "T_base_lidar",
           "T_base_camera", "goal")
_NUMBERED = re.compile(r"^frame_(\d+)\.npz$")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    return str(value)


def _label_storage(labels: np.ndarray) -> np.ndarray:
    if labels.size and labels.min() >= 0:
        for dtype in (np.uint8, np.uint16):
            if labels.max() <= np.iinfo(dtype).max:
                return labels.astype(dtype)
    return labels


def is_frame_file(path: str | os.PathLike[str]) -> bool:
    """True when `path` is an `.npz` in our frame format."""
    try:
        with load_arrays(path, where=str(path)) as data:
            return "format" in data.files and str(data["format"]) == FORMAT
    except (OSError, ValueError, zipfile.BadZipFile, SourceError):
        return False


def save_frame(frame: Frame, path: str | os.PathLike[str]) -> Path:
    """Write one Frame to `path` (.npz, compressed); returns the path written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {"format": np.array(FORMAT), "version": np.array(VERSION),
                              "stamp": np.array(frame.stamp, dtype=np.float64),
                              "class_names": np.array(frame.class_names, dtype=str),
                              "meta": np.array(json.dumps(frame.meta, default=_json_default))}
    for name in _ARRAYS:
        value = getattr(frame, name)
        if value is not None:
            arrays[name] = _label_storage(value) if name == "labels" else value
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_frame(path: str | os.PathLike[str], *, index: int = 0) -> Frame:
    """Read one Frame written by `save_frame`; SourceError names the file and what is wrong."""
    where = str(path)
    try:
        with load_arrays(path, where=where) as data:
            if "format" not in data.files or str(data["format"]) != FORMAT:
                raise SourceError(f"not a {FORMAT} file (no 'format' entry); arrays: {', '.join(data.files)}",
                                  path=where)
            if int(data["version"]) > VERSION:
                raise SourceError(f"frame format version {int(data['version'])} is newer than {VERSION}",
                                  path=where)
            if "lidar_points" not in data.files:
                raise SourceError("missing array 'lidar_points'", path=where)
            fields = {name: data[name] for name in _ARRAYS if name in data.files}
            stamp = float(data["stamp"]) if "stamp" in data.files else 0.0
            class_names = tuple(str(c) for c in data["class_names"]) if "class_names" in data.files else ()
            meta = json.loads(str(data["meta"])) if "meta" in data.files else {}
    except FileNotFoundError:
        raise SourceError("no such file", path=where) from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise SourceError(f"cannot read as .npz ({exc})", path=where) from None
    if "labels" in fields:
        fields["labels"] = fields["labels"].astype(np.int32)
    try:
        return Frame(stamp=stamp, class_names=class_names, meta=meta, source=where, index=index, **fields)
    except FrameError as exc:
        raise SourceError(str(exc), path=where) from None


def save_sequence(frames: Iterable[Frame], folder: str | os.PathLike[str]) -> list[Path]:
    """Write frames as `folder/frame_000000.npz`, ...; the folder must be new or empty. Returns the files."""
    folder = Path(folder)
    if folder.exists() and any(folder.iterdir()):
        raise SourceError("folder is not empty; choose a new one", path=str(folder))
    return [save_frame(frame, folder / f"frame_{i:06d}.npz") for i, frame in enumerate(frames)]


def numbered_frame_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The `frame_<n>.npz` files of a folder, ordered by n."""
    folder = Path(folder)
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := _NUMBERED.match(p.name))]
    return [p for _, p in sorted(found)]


class NpzSequence(Source):
    """A folder of `frame_<n>.npz` files; frame i is the i-th file by number, read on demand."""

    kind = "npz-sequence"

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        super().__init__(str(folder))
        self.files = numbered_frame_files(folder)
        if not self.files:
            raise SourceError("no frame_<n>.npz files in this folder", path=self.path)
        self._stamps: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.files)

    def _load(self, index: int) -> Frame:
        return load_frame(self.files[index], index=index)

    @property
    def stamps(self) -> np.ndarray:
        """Frame stamps (s), read from each file's `stamp` entry once."""
        if self._stamps is None:
            values = []
            for file in self.files:
                try:
                    with load_arrays(file, where=str(file)) as data:
                        values.append(float(data["stamp"]) if "stamp" in data.files else 0.0)
                except (OSError, ValueError, zipfile.BadZipFile) as exc:
                    raise SourceError(f"cannot read as .npz ({exc})", path=str(file)) from None
            self._stamps = np.array(values, dtype=np.float64)
        return self._stamps

    def describe(self) -> dict[str, Any]:
        """Frame count, stamps, and the arrays the first frame carries."""
        first = self[0]
        arrays = {name: list(getattr(first, name).shape) for name in _ARRAYS if getattr(first, name) is not None}
        return {"kind": self.kind, "path": self.path, "frames": len(self),
                "streams": {"npz": {"files": len(self.files), "arrays": arrays, **stamp_summary(self.stamps)}},
                "class_names": list(first.class_names)}
