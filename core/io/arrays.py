"""numpy files read safely: a .npy's header (or each .npy inside an .npz) is checked against the bytes the file
holds before numpy allocates what the header claims (a 100-byte file may claim hundreds of GB).

    with load_arrays(path, where=str(path)) as data:   # np.load's result: an array (.npy) or an NpzFile (.npz)
        ...
"""

from __future__ import annotations

import ast
import math
import os
import struct
import zipfile
from typing import IO, Any

import numpy as np

from ..errors import SourceError

_MAX_HEADER = 10_000          # bytes of a .npy header dict (numpy's own default limit)


def _claim(fp: IO[bytes]) -> tuple[tuple[int, ...], np.dtype, int]:
    """(shape, dtype, header bytes) from the start of a .npy stream; ValueError when it is not one."""
    major, _ = np.lib.format.read_magic(fp)
    size_bytes = 2 if major == 1 else 4
    (length,) = struct.unpack("<H" if size_bytes == 2 else "<I", fp.read(size_bytes))
    if length > _MAX_HEADER:
        raise ValueError(f"a header of {length:,} bytes")
    text = fp.read(length).decode("utf8" if major >= 3 else "latin1")
    header = ast.literal_eval(text)
    if not isinstance(header, dict) or not {"descr", "shape"} <= set(header):
        raise ValueError("a header without descr and shape")
    shape = tuple(int(n) for n in header["shape"])
    return shape, np.lib.format.descr_to_dtype(header["descr"]), 6 + 2 + size_bytes + length


def _check(fp: IO[bytes], available: int, where: str, name: str = "") -> None:
    try:
        shape, dtype, start = _claim(fp)
    except (ValueError, SyntaxError, TypeError, struct.error) as exc:
        raise SourceError(f"cannot read as .npy{f' ({name})' if name else ''} ({exc})", path=where) from None
    claimed = math.prod(shape) * dtype.itemsize
    if dtype.hasobject or claimed <= available - start:
        return
    what = f"{name}: its" if name else "its"
    raise SourceError(f"{what} header says {' x '.join(map(str, shape))} {dtype} ({claimed:,} bytes), but the file "
                      f"holds {max(0, available - start):,}", path=where)


def check_arrays(path: str | os.PathLike[str], *, where: str) -> None:
    """SourceError when a .npy (or a .npy inside an .npz) claims more data than the file holds."""
    try:
        with open(path, "rb") as f:
            magic = f.read(6)
        if magic.startswith((b"PK\x03\x04", b"PK\x05\x06")):        # as np.load tells an .npz from an .npy
            with zipfile.ZipFile(path) as archive:
                for info in archive.infolist():
                    if info.filename.endswith(".npy"):
                        with archive.open(info) as member:
                            _check(member, info.file_size, where, info.filename[:-4])
            return
        if magic == b"\x93NUMPY":
            with open(path, "rb") as f:
                _check(f, os.fstat(f.fileno()).st_size, where)
    except (OSError, zipfile.BadZipFile, EOFError):
        return                                       # np.load says what is wrong with the file itself


def load_arrays(path: str | os.PathLike[str], *, where: str) -> Any:
    """np.load(path, allow_pickle=False) after `check_arrays`."""
    check_arrays(path, where=where)
    return np.load(path, allow_pickle=False)
