"""Worlds whose files probe the loader: PNG heightmaps of any size written without the pixels in memory, and SDF
worlds naming a heightmap by any path."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png(path: Path, width: int, height: int, *, pixels: bool = True) -> Path:
    """An 8-bit grey PNG of width x height, all zero, written row by row (a 12000 x 12000 one is about 140 KB);
    `pixels=False` writes the header alone (a file whose header claims more than any disk holds)."""
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header))
        if pixels:
            packer, row = zlib.compressobj(9), b"\x00" * (width + 1)       # filter byte 0, then the row
            data = b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
            f.write(_chunk(b"IDAT", data))
        f.write(_chunk(b"IEND", b""))
    return path


def heightmap_world(path: Path, uri: str) -> Path:
    """An SDF world at `path` whose terrain is the heightmap `uri` (8 x 8 x 2 m)."""
    path.write_text("<?xml version='1.0'?><sdf version='1.6'><world name='w'><model name='terrain'><static>1</static>"
                    "<link name='link'><collision name='c'><geometry><heightmap>"
                    f"<uri>{uri}</uri><size>8 8 2</size><pos>0 0 0</pos></heightmap></geometry></collision>"
                    "</link></model></world></sdf>")
    return path
