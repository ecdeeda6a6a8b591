"""API routes for data: the frames of the loaded source, selecting one, opening a source, uploading one.

Sources come from the data folder only (or "sample", the shipped sequence), by the rule the scene's Open path
follows too (app/source_paths.py); app/rest/upload.py checks the names of uploads.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path, PurePosixPath
from typing import Annotated, Any

from fastapi import FastAPI, Query, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, Field

from core.errors import ConfigError, SourceError
from core.io import Source, open_source

from ..source_paths import SourcePathRefused, confine_source
from .context import Api
from .errors import ApiError, FieldError
from .upload import Staging, receive_multipart, receive_raw, safe_relpath


class FrameOut(BaseModel):
    """One frame of the source."""

    index: int
    stamp: float | None = Field(description="s, when the source knows it")


class FramesOut(BaseModel):
    """The loaded source and its frames."""

    source: str
    count: int
    current: int
    describe: dict[str, Any] = Field(description="what the loader found: streams, types, counts, sync")
    frames: list[FrameOut]


class FrameSelect(BaseModel):
    """Which frame to make current."""

    model_config = {"extra": "forbid", "strict": True}
    index: int = Field(ge=0, description="frame index, 0 .. count - 1")


class SourceOpen(BaseModel):
    """A source in the data folder to open: a bag, a bag folder, a frame folder or a file; or 'sample'."""

    model_config = {"extra": "forbid", "strict": True}
    path: str = Field(min_length=1, max_length=1024, description="relative to the data folder, or 'sample'")
    frame_index: int = Field(0, ge=0)


class SourceOut(BaseModel):
    """The source now loaded."""

    path: str
    frames: int
    generation: int
    bytes: int | None = Field(None, description="bytes received, for an upload")
    files: int | None = Field(None, description="files received, for an upload")


class DataEntry(BaseModel):
    """One entry of the data folder."""

    name: str
    folder: bool
    bytes: int
    openable: bool = Field(True, description="false for a symlink that leads out of the data folder or nowhere")


def _frames(api: Api) -> FramesOut:
    session = api.session
    source = session.source
    stamps = list(source.stamps) if isinstance(source, Source) else [None] * len(source)
    return FramesOut(source=session.source_name, count=len(source), current=session.frame_index,
                     describe=source.describe(),
                     frames=[FrameOut(index=i, stamp=None if s is None else float(s)) for i, s in enumerate(stamps)])


def _check(api: Api, path: Path, name: str, *, field: str = "path", folder: Path | None = None) -> Source:
    """`path` opened and its first frame decoded; 422 naming `name` when it is no source with frames. Messages
    show `folder` (default: the data folder) as "data"."""
    source: Source | None = None
    try:
        source = open_source(path, config=api.session.config, progress=False)
        if not len(source):
            raise SourceError("no frames (nothing the workbench can run)", path=str(path))
        source[0]                      # decodes the first frame: an unreadable file is refused here
    except SourceError as exc:
        if source is not None:
            source.close()
        why = str(exc)
        for shown in (folder, api.data_dir.resolve(), api.data_dir):
            why = why.replace(str(shown), "data") if shown is not None else why
        raise ApiError(422, f"{field} {name!r}: {why}", [FieldError(field=field, message=why)]) from None
    return source


def _open(api: Api, path: Path, name: str, frame_index: int = 0, *, field: str = "path") -> SourceOut:
    source = _check(api, path, name, field=field)
    generation = api.session.set_source(source, name=name, frame_index=min(frame_index, len(source) - 1))
    return SourceOut(path=name, frames=len(source), generation=generation)


def _size(path: Path) -> int:
    """Bytes of the regular files at or under `path`, following no link (what cannot be read counts 0)."""
    if not path.is_dir():
        return path.stat().st_size
    total = 0
    for folder, _, names in os.walk(path):            # does not descend into linked folders
        for name in names:
            try:
                info = os.lstat(os.path.join(folder, name))
            except OSError:
                continue
            total += info.st_size if stat.S_ISREG(info.st_mode) else 0
    return total


def _entry(root: Path, path: Path) -> DataEntry:
    """One entry of the data folder; a link leading out of it, or nowhere, is listed as not openable."""
    unopenable = DataEntry(name=path.name, folder=False, bytes=0, openable=False)
    try:
        target = path.resolve()
        if not (target.is_relative_to(root) and target.exists()):
            return unopenable
        return DataEntry(name=path.name, folder=target.is_dir(), bytes=_size(target))
    except (OSError, RuntimeError):     # a link loop, an entry the OS refuses: listed, but not openable
        return unopenable


def add_routes(app: FastAPI, api: Api) -> None:
    """Add /api/frames, /api/frames/current, /api/source, /api/data and /api/upload."""

    @app.get("/api/frames", response_model=FramesOut, tags=["frames"])
    def frames() -> FramesOut:
        """The loaded source, its frames (index, stamp) and the current one."""
        return _frames(api)

    @app.put("/api/frames/current", response_model=SourceOut, tags=["frames"])
    def select_frame(body: FrameSelect) -> SourceOut:
        """Make frame `index` current (its result follows; see /api/result?wait=1)."""
        try:
            generation = api.session.select_frame(body.index)
        except ConfigError as exc:
            raise ApiError(422, f"index: {exc}", [FieldError(field="index", message=str(exc),
                                                             allowed=f"0 .. {api.session.num_frames - 1}")]) from None
        return SourceOut(path=api.session.source_name, frames=api.session.num_frames, generation=generation)

    @app.get("/api/data", response_model=list[DataEntry], tags=["frames"])
    def data() -> list[DataEntry]:
        """What the data folder holds (sources to open with POST /api/source)."""
        root = api.data_dir.resolve()
        return [_entry(root, p) for p in sorted(root.iterdir()) if not p.name.startswith(".")]

    @app.post("/api/source", response_model=SourceOut, tags=["frames"])
    def open_path(body: SourceOpen) -> SourceOut:
        """Open a source from the data folder (or 'sample') and make it the session's source."""
        if body.path == "sample":
            return _open(api, Path("sample"), "sample", body.frame_index)
        try:
            target = confine_source(body.path, api.data_dir)
        except SourcePathRefused as exc:
            raise ApiError(400, str(exc), [FieldError(field="path", message=str(exc))]) from None
        relpath = str(target.relative_to(api.data_dir.resolve()))
        if not target.exists():
            raise ApiError(404, f"path {relpath!r}: not in the data folder")
        return _open(api, target, relpath, body.frame_index)

    @app.post("/api/upload", response_model=SourceOut, tags=["frames"],
              openapi_extra={"requestBody": {"required": True, "content": {
                  "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
                  "multipart/form-data": {"schema": {"type": "object", "properties": {
                      "file": {"type": "array", "items": {"type": "string", "format": "binary"}}}}}}}})
    async def upload(request: Request,
                     name: Annotated[str | None, Query(max_length=1024,
                                              description="file name for a raw body (e.g. run.bag)")] = None,
                     open: Annotated[bool, Query(description="open it as the session's source")] = True,
                     ) -> SourceOut:
        """Upload a bag, a file, or (multipart, filenames with relative paths) a frame or bag folder into the
        data folder, streamed to disk within the size limit; then open it as the session's source."""
        content_type = request.headers.get("content-type", "")
        multipart = content_type.startswith("multipart/form-data")
        if not multipart and name is None:
            raise ApiError(400, "name: a raw upload needs ?name=FILE (or send multipart/form-data)")
        relpath: PurePosixPath | None = None if multipart else safe_relpath(name or "", field="name")
        field = "name" if relpath else "file"
        staging = Staging(api.data_dir, api.upload_limit)
        try:
            declared = request.headers.get("content-length")
            if declared and declared.isdigit():
                staging.check_declared(int(declared))
            if relpath is None:         # multipart: the names come with the parts
                await receive_multipart(request.stream(), content_type, staging)
            else:
                await receive_raw(request.stream(), staging, relpath)
            top = staging.top
            staging.check_free()
            if open:                   # a file the workbench cannot read never reaches the data folder
                checked = await run_in_threadpool(_check, api, staging.dir / top, str(top), field=field,
                                                  folder=staging.dir)
                checked.close()
            staging.commit()
        finally:
            staging.discard()
        result = SourceOut(path=str(top), frames=0, generation=api.session.generation, bytes=staging.total,
                           files=len(staging.files))
        if not open:
            return result
        opened = await run_in_threadpool(lambda: _open(api, api.data_dir / top, str(top), field=field))
        return opened.model_copy(update={"bytes": staging.total, "files": len(staging.files)})

