"""Plain files -> Frames: one LiDAR file with its images and sidecar, or a folder of numbered frames.

LiDAR: `.pcd` / `.ply` (open3d, once cloudheader.py checked the header; NaN points kept), KITTI `.bin` (float32
x, y, z, intensity), `.npy` (N x 3+, or H x W x 3 organized), `.npz` (our frame format, or an array named
lidar_points / points / xyz, or a lone array).
Images (OpenCV): colour `.png` / `.jpg`; depth `.png` 16-bit (x `depth_scale_m`, default 1 mm) or `.npy` / `.tiff`
float metres; labels single-channel `.png` of class ids. Sidecar: `.json` (sidecar.py).

A frame's files share a number, the last integer of their stem: `000012.pcd`, `000012.png` (or `_rgb`, `_color`),
`000012_depth.png`, `000012_labels.png`, `000012.json`. In a folder they may also sit in subfolders named for
their role (`lidar/` or `velodyne/`, `rgb/` `color/` `image/` `image_2/`, `depth/`, `labels/`, `json/`). A folder's
`sequence.json` holds defaults for every frame. A single file is a one-frame source; files beside it with the same
stem (`scan.pcd`, `scan.png`, `scan_depth.png`, `scan.json`) join it.
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..config import Config
from ..errors import FrameError, SourceError
from ..frame import Frame
from . import npz
from .arrays import load_arrays
from .cloudheader import check_pcd, check_ply
from .sidecar import Sidecar, read_sidecar
from .source import Source, stamp_summary

LIDAR_EXTENSIONS = (".pcd", ".ply", ".bin", ".npy", ".npz")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff")
FILE_EXTENSIONS = LIDAR_EXTENSIONS
_SUFFIX_ROLES = {"rgb": "color", "color": "color", "colour": "color", "image": "color", "depth": "depth",
                 "labels": "labels", "label": "labels", "seg": "labels"}
_FOLDER_ROLES = {"lidar": "lidar", "velodyne": "lidar", "points": "lidar", "rgb": "color", "color": "color",
                 "image": "color", "images": "color", "image_2": "color", "depth": "depth", "labels": "labels",
                 "label": "labels", "json": "sidecar", "meta": "sidecar"}
_STEM = re.compile(r"^(?P<base>.*?)(?:_(?P<role>rgb|colou?r|image|depth|labels?|seg))?$", re.IGNORECASE)
_NUMBER = re.compile(r"(\d+)(?!.*\d)")


@dataclass
class FrameFiles:
    """The files of one frame, by role."""

    key: int
    lidar: Path | None = None
    color: Path | None = None
    depth: Path | None = None
    labels: Path | None = None
    sidecar: Path | None = None


def _role(path: Path, folder_role: str | None) -> tuple[str, str] | None:
    """(role, stem without role suffix) of a file, or None when it plays no role."""
    ext = path.suffix.lower()
    match = _STEM.match(path.stem)
    base, suffix = (match.group("base"), match.group("role")) if match else (path.stem, None)
    if ext == ".json":
        return "sidecar", path.stem
    if suffix:
        return _SUFFIX_ROLES[suffix.lower()], base
    if folder_role in ("color", "depth", "labels") and ext in (*IMAGE_EXTENSIONS, ".npy"):
        return folder_role, base
    if ext in LIDAR_EXTENSIONS:
        return "lidar", base
    if ext in IMAGE_EXTENSIONS:
        return "color", base
    return None


# -- readers ---------------------------------------------------------------------------------------------------
def read_lidar(path: Path) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(N, 3) float32 points (m) of a LiDAR file and its organized (rows, columns) shape if it has one."""
    ext = path.suffix.lower()
    where = str(path)
    if ext in (".pcd", ".ply"):
        import open3d as o3d

        (check_pcd if ext == ".pcd" else check_ply)(path)
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):   # no C++ warnings on stdout
            cloud = o3d.io.read_point_cloud(where, remove_nan_points=False, remove_infinite_points=False)
        points = np.asarray(cloud.points, dtype=np.float32)
        if points.size == 0:
            raise SourceError("no points read (empty, corrupt, or not a point cloud file)", path=where)
        return points, None
    if ext == ".bin":
        size = path.stat().st_size
        if size == 0 or size % 16:
            raise SourceError(f"KITTI .bin must hold float32 x, y, z, intensity quadruples; {size} bytes is not a "
                              f"multiple of 16" if size else "empty KITTI .bin file", path=where)
        return np.fromfile(path, dtype="<f4").reshape(-1, 4)[:, :3].copy(), None
    try:
        if ext == ".npy":
            array = load_arrays(path, where=where)
        else:
            with load_arrays(path, where=where) as data:
                names = [n for n in ("lidar_points", "points", "xyz") if n in data.files]
                if not names and len(data.files) != 1:
                    raise SourceError(f"no array named lidar_points, points or xyz (arrays: {', '.join(data.files)})",
                                      path=where)
                array = data[names[0] if names else data.files[0]]
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise SourceError(f"cannot read as {ext} ({exc})", path=where) from None
    if array.ndim == 3 and array.shape[2] >= 3:
        return array[..., :3].reshape(-1, 3).astype(np.float32), (array.shape[0], array.shape[1])
    if array.ndim != 2 or array.shape[1] < 3 or array.dtype.kind not in "fiu":
        raise SourceError(f"expected an N x 3 (or wider) numeric array of points, got {array.dtype} "
                          f"{' x '.join(map(str, array.shape))}", path=where)
    return array[:, :3].astype(np.float32), None


def _imread(path: Path) -> np.ndarray:
    if path.suffix.lower() == ".npy":
        try:
            return load_arrays(path, where=str(path))
        except (OSError, ValueError) as exc:
            raise SourceError(f"cannot read as .npy ({exc})", path=str(path)) from None
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise SourceError("OpenCV cannot read this image (corrupt or unsupported format)", path=str(path))
    return image


def read_color(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of an image file (grey is repeated, alpha dropped)."""
    image = _imread(path)
    if image.dtype != np.uint8:
        raise SourceError(f"colour image must be 8-bit, got {image.dtype}", path=str(path))
    if image.ndim == 2:
        return np.repeat(image[..., None], 3, axis=2)
    return np.ascontiguousarray(image[..., 2::-1])


def read_depth(path: Path, scale_m: float) -> np.ndarray:
    """(H, W) float32 depth in m: 16-bit png x `scale_m`, float images as metres."""
    image = _imread(path)
    if image.ndim != 2:
        raise SourceError(f"depth image must have one channel, got {image.shape[2]}", path=str(path))
    if image.dtype.kind == "f":
        return image.astype(np.float32)
    if image.dtype in (np.uint16, np.uint8):
        return (image.astype(np.float64) * scale_m).astype(np.float32)
    raise SourceError(f"depth image type {image.dtype} is not supported (uint16 png or float)", path=str(path))


def read_labels(path: Path) -> np.ndarray:
    """(H, W) int32 class ids of a single-channel image."""
    image = _imread(path)
    if image.ndim != 2 or image.dtype.kind not in "iu":
        raise SourceError(f"label image must be one channel of integer class ids, got {image.dtype} "
                          f"{' x '.join(map(str, image.shape))}", path=str(path))
    return image.astype(np.int32)


# -- assembling ------------------------------------------------------------------------------------------------
def load_frame_files(files: FrameFiles, defaults: Sidecar, config: Config, *, index: int, source: str) -> Frame:
    """One Frame from its files; sidecar values over `defaults`, class names and extrinsics from `config` last."""
    if files.lidar is None:
        others = [p.name for p in (files.color, files.depth, files.labels, files.sidecar) if p is not None]
        raise SourceError(f"frame {files.key} has no LiDAR file (found: {', '.join(others)})", path=source,
                          frame=index)
    if files.lidar.suffix.lower() == ".npz" and npz.is_frame_file(files.lidar):
        return npz.load_frame(files.lidar, index=index)
    side = defaults.merged(read_sidecar(files.sidecar)) if files.sidecar else defaults
    points, shape = read_lidar(files.lidar)
    meta: dict[str, Any] = {"files": {role: str(p) for role in ("lidar", "color", "depth", "labels", "sidecar")
                                      if (p := getattr(files, role)) is not None}, "key": files.key}
    shape = side.lidar_shape or shape
    if shape is not None:
        meta["lidar_shape"] = list(shape)
    camera: dict[str, Any] = {}
    if files.color is not None:
        camera["rgb"] = read_color(files.color)
    if files.depth is not None:
        camera["depth"] = read_depth(files.depth, side.depth_scale_m or 0.001)
    if files.labels is not None:
        camera["labels"] = read_labels(files.labels)
        camera["class_names"] = tuple(side.class_names or config.sensors.class_names)
    sensors = config.sensors
    stamp = side.stamp if side.stamp is not None else (files.key / side.rate_hz if side.rate_hz else 0.0)
    transforms = {name: side.transform(name) for name in ("pose", "T_base_lidar", "T_base_camera")}
    try:
        return Frame(lidar_points=points, stamp=stamp,
                     pose=transforms["pose"] if transforms["pose"] is not None else np.eye(4),
                     T_base_lidar=transforms["T_base_lidar"] if transforms["T_base_lidar"] is not None
                     else sensors.base_to_lidar(),
                     T_base_camera=transforms["T_base_camera"] if transforms["T_base_camera"] is not None
                     else sensors.base_to_camera(),
                     intrinsics=side.camera_matrix(), goal=side.goal, source=str(files.lidar), index=index,
                     meta=meta, **camera)
    except FrameError as exc:
        raise SourceError(str(exc), path=str(files.lidar), frame=index) from None


def collect(folder: Path) -> list[FrameFiles]:
    """Group a folder's files (and its role subfolders') into frames by number, ordered by number."""
    frames: dict[int, FrameFiles] = {}
    places = [(folder, None)] + [(sub, _FOLDER_ROLES[sub.name.lower()]) for sub in sorted(folder.iterdir())
                                 if sub.is_dir() and sub.name.lower() in _FOLDER_ROLES]
    for place, folder_role in places:
        for path in sorted(place.iterdir()):
            if not path.is_file() or path.name == "sequence.json":
                continue
            found = _role(path, folder_role if folder_role != "lidar" else None)
            number = _NUMBER.search(found[1]) if found else None
            if found is None or number is None:
                continue
            role = found[0]
            entry = frames.setdefault(int(number.group(1)), FrameFiles(int(number.group(1))))
            if getattr(entry, role) is not None:
                raise SourceError(f"frame {entry.key} has two {role} files: {getattr(entry, role).name} and "
                                  f"{path.name}", path=str(folder))
            setattr(entry, role, path)
    return [frames[k] for k in sorted(frames)]


def _companions(path: Path) -> FrameFiles:
    files = FrameFiles(0, lidar=path)
    for other in sorted(path.parent.iterdir()):
        if other == path or not other.is_file():
            continue
        found = _role(other, None)
        if found is not None and found[1] == path.stem and found[0] != "lidar":
            setattr(files, found[0], other)
    return files


class FolderSource(Source):
    """A folder of numbered frame files (see the module docstring); frame i = the i-th number."""

    kind = "frame-folder"

    def __init__(self, folder: str | Path, *, config: Config | None = None) -> None:
        super().__init__(str(folder))
        self.folder = Path(folder)
        self.config = Config() if config is None else config
        found = collect(self.folder)
        self.frames = [f for f in found if f.lidar is not None]
        self.without_lidar = [f.key for f in found if f.lidar is None]
        if not self.frames:
            raise SourceError(f"no numbered frame files ({', '.join(LIDAR_EXTENSIONS)} with images/json beside "
                              f"them) in this folder", path=self.path)
        default = self.folder / "sequence.json"
        self.defaults = read_sidecar(default) if default.is_file() else Sidecar()
        self._stamps: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def _load(self, index: int) -> Frame:
        return load_frame_files(self.frames[index], self.defaults, self.config, index=index, source=self.path)

    @property
    def stamps(self) -> np.ndarray:
        """Stamps (s) from the sidecars (or number / rate_hz; 0 when neither is given)."""
        if self._stamps is None:
            values = []
            for files in self.frames:
                side = self.defaults.merged(read_sidecar(files.sidecar)) if files.sidecar else self.defaults
                rate = side.rate_hz
                values.append(side.stamp if side.stamp is not None else (files.key / rate if rate else 0.0))
            self._stamps = np.array(values, dtype=np.float64)
        return self._stamps

    def describe(self) -> dict[str, Any]:
        """How many frames have each kind of file."""
        streams = {role: {"files": sum(getattr(f, role) is not None for f in self.frames)}
                   for role in ("lidar", "color", "depth", "labels", "sidecar")}
        warnings = [f"numbers with images or sidecars but no LiDAR file (skipped): {self.without_lidar}"] \
            if self.without_lidar else []
        return {"kind": self.kind, "path": self.path, "frames": len(self), "streams": streams,
                "numbers": [self.frames[0].key, self.frames[-1].key], "warnings": warnings,
                "sequence_json": (self.folder / "sequence.json").is_file(), **stamp_summary(self.stamps)}


class FileSource(Source):
    """One LiDAR file (plus the images and sidecar beside it with the same stem) as a one-frame source, read when
    opened: a file that cannot make its frame is refused as a source."""

    kind = "file"

    def __init__(self, path: str | Path, *, config: Config | None = None) -> None:
        super().__init__(str(path))
        self.config = Config() if config is None else config
        self.files = _companions(Path(path))
        self.frame = load_frame_files(self.files, Sidecar(), self.config, index=0, source=self.path)

    def __len__(self) -> int:
        return 1

    def _load(self, index: int) -> Frame:
        return self.frame

    @property
    def stamps(self) -> np.ndarray:
        """The one frame's stamp (s)."""
        return np.array([self[0].stamp])

    def describe(self) -> dict[str, Any]:
        """The files that make the frame."""
        streams = {role: {"file": str(p)} for role in ("lidar", "color", "depth", "labels", "sidecar")
                   if (p := getattr(self.files, role)) is not None}
        return {"kind": self.kind, "path": self.path, "frames": 1, "streams": streams}
