"""PCD and PLY headers, read and checked before open3d reads the file.

open3d allocates what a header claims before reading a byte of data (a header saying 2e9 points ends in
`MemoryError`) and reports a bad header as warnings printed from C++. Here the header is parsed in Python and the
data it announces is checked against the bytes the file holds, so a bad file is one SourceError naming the file.
"""

from __future__ import annotations

import struct
from pathlib import Path

from ..errors import SourceError

_HEADER_BYTES = 1 << 16                 # a PCD/PLY header longer than this is not one
_PLY_SIZES = {"char": 1, "int8": 1, "uchar": 1, "uint8": 1, "short": 2, "int16": 2, "ushort": 2, "uint16": 2,
              "int": 4, "int32": 4, "uint": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _header(path: Path, end: str) -> tuple[list[list[str]], int, int]:
    """(header lines split in words up to and including the one starting with `end`, data offset, file bytes)."""
    with path.open("rb") as handle:
        head = handle.read(_HEADER_BYTES)
    total = path.stat().st_size
    lines, offset = [], 0
    for raw in head.splitlines(keepends=True):
        offset += len(raw)
        words = raw.decode("latin-1").split()
        if words:
            lines.append(words)
            if words[0].lower() == end.lower():
                return lines, offset, total
        if not raw.endswith(b"\n"):
            break
    raise SourceError(f"no {end!r} line in the first {min(len(head), _HEADER_BYTES)} bytes: not a "
                      f"{path.suffix.lower()[1:].upper()} file, or its header is broken", path=str(path))


def _count(words: list[str], where: str, path: Path) -> int:
    try:
        value = int(words[-1])
    except (ValueError, IndexError):
        value = -1
    if value < 0:
        line = f"header line {' '.join(words)!r}" if words else f"header without a {where} line"
        raise SourceError(f"{line}: {where} must be a whole number >= 0", path=str(path))
    return value


def _check_fits(points: int, need: int, have: int, kind: str, path: Path) -> None:
    if points == 0:
        raise SourceError("the header announces 0 points", path=str(path))
    if need > have:
        raise SourceError(f"the header announces {points} points ({kind}, at least {need} bytes), the file holds "
                          f"{have} bytes of data (truncated, or a wrong header)", path=str(path))


def check_pcd(path: Path) -> None:
    """Raise SourceError unless `path` has a PCD header with x, y, z whose points fit in the file."""
    lines, offset, total = _header(path, "DATA")
    keys = {words[0].upper(): words[1:] for words in lines if not words[0].startswith("#")}
    fields, sizes, types = keys.get("FIELDS", []), keys.get("SIZE", []), keys.get("TYPE", [])
    counts = keys.get("COUNT", ["1"] * len(fields))
    if not fields or not {"x", "y", "z"} <= set(fields):
        raise SourceError(f"PCD header has no x, y, z fields (FIELDS: {' '.join(fields) or 'none'})", path=str(path))
    if not len(fields) == len(sizes) == len(types) == len(counts):
        raise SourceError(f"PCD header: FIELDS, SIZE, TYPE and COUNT differ in length ({len(fields)}, {len(sizes)}, "
                          f"{len(types)}, {len(counts)})", path=str(path))
    width, height = (_count(keys.get(k, []), k, path) for k in ("WIDTH", "HEIGHT"))
    points = _count(keys["POINTS"], "POINTS", path) if "POINTS" in keys else width * height
    per_field = [_count(["COUNT", c], "COUNT", path) for c in counts]
    values = sum(per_field)
    point_bytes = sum(_count(["SIZE", s], "SIZE", path) * c for s, c in zip(sizes, per_field, strict=True))
    mode, have = (keys["DATA"] or ["?"])[0].lower(), total - offset
    if mode == "ascii":
        _check_fits(points, 2 * values * points - 1, have, "ascii", path)
    elif mode == "binary":
        _check_fits(points, point_bytes * points, have, f"binary, {point_bytes} bytes each", path)
    elif mode == "binary_compressed":
        with path.open("rb") as handle:
            handle.seek(offset)
            sizes_raw = handle.read(8)
        compressed, unpacked = struct.unpack("<II", sizes_raw) if len(sizes_raw) == 8 else (have, -1)
        if unpacked != point_bytes * points or compressed > have - 8:
            raise SourceError(f"PCD binary_compressed data does not match its header ({points} points of "
                              f"{point_bytes} bytes; the data says {compressed} bytes packed, {unpacked} unpacked, "
                              f"and the file holds {have})", path=str(path))
    else:
        raise SourceError(f"PCD header: DATA {mode!r} is not ascii, binary or binary_compressed", path=str(path))


def check_ply(path: Path) -> None:
    """Raise SourceError unless `path` has a PLY header with a vertex element (x, y, z) that fits in the file."""
    lines, offset, total = _header(path, "end_header")
    if lines[0] != ["ply"] or len(lines) < 2 or lines[1][0] != "format" or len(lines[1]) < 2:
        raise SourceError("not a PLY file (it must start with 'ply' and a 'format' line)", path=str(path))
    mode = lines[1][1]
    elements: list[tuple[str, int, list[list[str]]]] = []
    for words in lines[2:]:
        if words[0] == "element" and len(words) == 3:
            elements.append((words[1], _count(words, "an element count", path), []))
        elif words[0] == "property" and elements:
            elements[-1][2].append(words)
    vertex = next((e for e in elements if e[0] == "vertex"), None)
    names = {words[-1] for words in vertex[2]} if vertex else set()
    if vertex is None or not {"x", "y", "z"} <= names:
        raise SourceError("PLY header has no vertex element with x, y, z properties", path=str(path))
    need = 0
    for _, count, properties in elements:
        per_item = 0
        for words in properties:
            kind = words[2] if words[1] == "list" and len(words) == 5 else words[1]
            if kind not in _PLY_SIZES:
                raise SourceError(f"PLY header line {' '.join(words)!r}: unknown type {kind!r}", path=str(path))
            per_item += 2 if mode == "ascii" else _PLY_SIZES[kind]
        need += count * per_item
    _check_fits(vertex[1], need - (1 if mode == "ascii" else 0), total - offset, mode, path)
