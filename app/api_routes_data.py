"""API routes for data: the frames of the loaded source, selecting one, opening a source, uploading one.

Sources come from the data folder only (or "sample", the shipped sequence): paths are relative to it, and `..`,
absolute paths and symlinks leading out are refused (app/api_upload.py checks the names).
"""

from __future__ import annotations

import shutil
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import FastAPI, Query, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, Field

from core.errors import ConfigError, SourceError
from core.io import Source, open_source

from .api_errors import ApiError, FieldError
from .api_upload import Staging, inside, receive_multipart, receive_raw, safe_relpath

if TYPE_CHECKING:
    from .api import Api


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


def _frames(api: Api) -> FramesOut:
    session = api.session
    source = session.source
    stamps = list(source.stamps) if isinstance(source, Source) else [None] * len(source)
    return FramesOut(source=session.source_name, count=len(source), current=session.frame_index,
                     describe=source.describe(),
                     frames=[FrameOut(index=i, stamp=None if s is None else float(s)) for i, s in enumerate(stamps)])


def _open(api: Api, path: Path, name: str, frame_index: int = 0, *, field: str = "path") -> SourceOut:
    try:
        source = open_source(path, config=api.session.config, progress=False)
        if len(source):
            source[0]                  # decodes the first frame: an unreadable file is refused here
    except SourceError as exc:
        why = str(exc).replace(str(api.data_dir.resolve()), "data").replace(str(api.data_dir), "data")
        raise ApiError(422, f"{field} {name!r}: {why}", [FieldError(field=field, message=why)]) from None
    generation = api.session.set_source(source, name=name, frame_index=min(frame_index, max(len(source) - 1, 0)))
    return SourceOut(path=name, frames=len(source), generation=generation)


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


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
        root = api.data_dir
        return [DataEntry(name=p.name, folder=p.is_dir(), bytes=_size(p)) for p in sorted(root.iterdir())
                if not p.name.startswith(".")]

    @app.post("/api/source", response_model=SourceOut, tags=["frames"])
    def open_path(body: SourceOpen) -> SourceOut:
        """Open a source from the data folder (or 'sample') and make it the session's source."""
        if body.path == "sample":
            return _open(api, Path("sample"), "sample", body.frame_index)
        relpath = safe_relpath(body.path, field="path")
        target = inside(api.data_dir, relpath)
        if not target.exists():
            raise ApiError(404, f"path {str(relpath)!r}: not in the data folder")
        return _open(api, target, str(relpath), body.frame_index)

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
        staging = Staging(api.data_dir, api.upload_limit)
        try:
            declared = request.headers.get("content-length")
            if declared and declared.isdigit():
                staging.check_declared(int(declared))
            if multipart:
                await receive_multipart(request.stream(), content_type, staging)
            else:
                assert relpath is not None
                await receive_raw(request.stream(), staging, relpath)
            top = staging.commit()
        finally:
            staging.discard()
        final = api.data_dir / top
        result = SourceOut(path=str(top), frames=0, generation=api.session.generation, bytes=staging.total,
                           files=len(staging.files))
        if not open:
            return result
        try:
            opened = await run_in_threadpool(lambda: _open(api, final, str(top), field="name" if relpath else "file"))
        except Exception:
            await run_in_threadpool(_remove, final)       # a file the workbench cannot read is not kept
            raise
        return opened.model_copy(update={"bytes": staging.total, "files": len(staging.files)})


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)

