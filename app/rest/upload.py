"""Uploads into the data folder: names checked, bodies streamed to disk in chunks, a size limit, all or nothing.

A bag or file comes as a raw body (`?name=run.bag`) or as multipart file parts; a frame folder or ROS 2 bag
folder comes as multipart parts whose filenames carry the relative path (`seq/frame_000000.npz`, as a browser's
folder picker sends them). Every name is checked before a byte is written: no absolute paths, no `..`, no
backslashes, no hidden or control-character components. Bytes go to a private folder inside the data folder and
are moved into place only when the whole upload arrived within the limit (and, when it is to be opened, opened
there first), under a name claimed atomically so that nothing existing is replaced; a refused upload leaves
nothing behind and never holds more than one chunk in memory.
"""

from __future__ import annotations

import re
import secrets
import shutil
from collections.abc import AsyncIterator
from pathlib import Path, PurePosixPath
from typing import IO

import anyio
from python_multipart.multipart import MultipartParser, parse_options_header

from .errors import ApiError, FieldError

DEFAULT_UPLOAD_LIMIT = 2 << 30          # 2 GiB: a bag of a few minutes
INCOMING = ".incoming-"                 # prefix of an upload's private staging folder inside the data folder
_PART = re.compile(r"[\w\-+=@,()\[\] .]+")
_MAX_DEPTH, _MAX_NAME = 16, 255
_DISK_MARGIN = 64 << 20                 # keep this much free on the data folder's disk


def safe_relpath(name: str, *, field: str = "name") -> PurePosixPath:
    """`name` as a relative path inside the data folder, or ApiError 400 saying why it is refused."""

    def refuse(why: str) -> ApiError:
        return ApiError(400, f"{field} {name[:80]!r}: {why}", [FieldError(field=field, message=why)])

    if not name or len(name) > 1024:
        raise refuse("empty or longer than 1024 characters")
    if "\\" in name or "\x00" in name or any(ord(c) < 32 for c in name):
        raise refuse("backslashes and control characters are not allowed")
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        raise refuse("absolute paths are not allowed (give a name inside the data folder)")
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if any(p == ".." for p in parts):
        raise refuse("'..' is not allowed (path traversal)")
    if not parts or len(parts) > _MAX_DEPTH:
        raise refuse(f"needs 1 to {_MAX_DEPTH} path components")
    for part in parts:
        if part.startswith(".") or len(part) > _MAX_NAME or not _PART.fullmatch(part):
            raise refuse(f"component {part[:40]!r} is not allowed (letters, digits, - _ + = @ , ( ) [ ] . and "
                         "spaces; not starting with '.')")
    return PurePosixPath(*parts)


class Staging:
    """A private folder for one upload; `commit()` moves its top-level entry into the data folder."""

    def __init__(self, data_dir: Path, limit: int) -> None:
        self.data_dir, self.limit = data_dir.resolve(), limit
        self.dir = self.data_dir / (INCOMING + secrets.token_hex(8))
        self.dir.mkdir(parents=True)
        self.total = 0
        self.files: list[PurePosixPath] = []
        self.tops: set[str] = set()

    def check_declared(self, length: int) -> None:
        """Refuse before reading when the declared size is over the limit or over the free disk space."""
        if length > self.limit:
            raise ApiError(413, f"body: upload of {length} bytes is over the limit of {self.limit} bytes",
                           [FieldError(field="body", message="too large", allowed=f"<= {self.limit} bytes")])
        free = shutil.disk_usage(self.data_dir).free
        if length > free - _DISK_MARGIN:
            raise ApiError(507, f"upload of {length} bytes does not fit on the data folder's disk ({free} free)")

    def count(self, size: int) -> None:
        """Account for `size` more bytes; refuse when the total passes the limit."""
        self.total += size
        if self.total > self.limit:
            raise ApiError(413, f"body: upload is over the limit of {self.limit} bytes",
                           [FieldError(field="body", message="too large", allowed=f"<= {self.limit} bytes")])

    def open(self, relpath: PurePosixPath) -> IO[bytes]:
        """A new file at `relpath` inside the staging folder (each path once)."""
        if relpath in self.files:
            raise ApiError(400, f"{relpath}: sent twice in one upload")
        if self.tops and relpath.parts[0] not in self.tops:
            raise ApiError(400, f"{relpath}: one upload holds one file or one folder "
                                f"(already got {sorted(self.tops)[0]})")
        target = self.dir / relpath
        target.parent.mkdir(parents=True, exist_ok=True)
        self.files.append(relpath)
        self.tops.add(relpath.parts[0])
        return target.open("xb")

    @property
    def top(self) -> PurePosixPath:
        """The uploaded file or folder, relative to the staging folder; 400 when the upload held no file part."""
        if not self.files:
            raise ApiError(400, "file: the upload holds no file part",
                           [FieldError(field="file", message="no file part")])
        return PurePosixPath(next(iter(self.tops)))

    def check_free(self) -> None:
        """409 when the data folder holds the upload's name already (a file, a folder or a link, even dangling)."""
        final = self.data_dir / self.top
        if final.is_symlink() or final.exists():
            raise ApiError(409, f"{self.top} exists in the data folder already: upload under another name")

    def commit(self) -> PurePosixPath:
        """Move the uploaded file or folder into the data folder, never over an existing entry (409)."""
        top = self.top
        staged, final = self.dir / top, self.data_dir / top
        try:                                 # claim the name atomically (a dangling link counts as taken) ...
            final.mkdir() if staged.is_dir() else final.touch(exist_ok=False)
        except FileExistsError:
            raise ApiError(409, f"{top} exists in the data folder already: upload under another name") from None
        staged.replace(final)                # ... then move the upload over the placeholder just made
        return top

    def discard(self) -> None:
        """Remove the staging folder and whatever it still holds."""
        shutil.rmtree(self.dir, ignore_errors=True)


async def receive_raw(stream: AsyncIterator[bytes], staging: Staging, relpath: PurePosixPath) -> None:
    """Write a raw request body to `relpath`, chunk by chunk."""
    handle = await anyio.to_thread.run_sync(staging.open, relpath)
    try:
        async for chunk in stream:
            staging.count(len(chunk))
            await anyio.to_thread.run_sync(handle.write, chunk)
    finally:
        handle.close()


class _Parts:
    """python-multipart callbacks writing each file part to the staging folder as it arrives."""

    def __init__(self, staging: Staging) -> None:
        self.staging = staging
        self.header_name = self.header_value = b""
        self.headers: dict[bytes, bytes] = {}
        self.handle: IO[bytes] | None = None
        self.error: ApiError | None = None

    def callbacks(self) -> dict:
        return {"on_part_begin": self._begin, "on_header_field": self._field, "on_header_value": self._value,
                "on_header_end": self._header_end, "on_headers_finished": self._headers_done,
                "on_part_data": self._data, "on_part_end": self._end}

    def _begin(self) -> None:
        self.headers = {}

    def _field(self, data: bytes, start: int, end: int) -> None:
        self.header_name += data[start:end]

    def _value(self, data: bytes, start: int, end: int) -> None:
        self.header_value += data[start:end]

    def _header_end(self) -> None:
        self.headers[self.header_name.lower()] = self.header_value
        self.header_name = self.header_value = b""

    def _headers_done(self) -> None:
        _, options = parse_options_header(self.headers.get(b"content-disposition", b""))
        filename = options.get(b"filename")
        if filename is None:
            self.handle = None           # a plain form field: ignored (its bytes still count)
            return
        relpath = safe_relpath(filename.decode("utf-8", "replace"), field="filename")
        self.handle = self.staging.open(relpath)

    def _data(self, data: bytes, start: int, end: int) -> None:
        self.staging.count(end - start)
        if self.handle is not None:
            self.handle.write(data[start:end])

    def _end(self) -> None:
        if self.handle is not None:
            self.handle.close()
            self.handle = None

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()


async def receive_multipart(stream: AsyncIterator[bytes], content_type: str, staging: Staging) -> None:
    """Parse a multipart body as it streams in, writing its file parts (filenames as relative paths)."""
    _, options = parse_options_header(content_type)
    boundary = options.get(b"boundary")
    if not boundary:
        raise ApiError(400, "content-type: multipart body without a boundary",
                       [FieldError(field="content-type", message="no boundary")])
    parts = _Parts(staging)
    try:
        parser = MultipartParser(boundary, parts.callbacks())
    except ValueError as exc:
        raise ApiError(400, f"bad multipart boundary: {exc}") from None
    try:
        async for chunk in stream:
            try:
                await anyio.to_thread.run_sync(parser.write, chunk)
            except ApiError:
                raise
            except Exception as exc:     # python-multipart's parse errors: malformed body
                raise ApiError(400, f"malformed multipart body: {exc}") from None
        parser.finalize()
    finally:
        parts.close()
