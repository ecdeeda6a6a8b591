"""Which paths a client may open as a source: one rule for the REST API and the scene's "Open path".

A source lies in the data folder: a path relative to it, or an absolute path inside it. '..', hidden components
('.incoming', where uploads are staged), backslashes and control characters are refused, and so is a symlink
leading out. A path outside the data folder is refused before the file system is asked anything about it, with
the same message whatever is there, so a client cannot learn which files the server holds. ("sample", the
shipped sequence, is not a path: callers handle it first.)
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

from core.errors import VGNavError

if TYPE_CHECKING:
    from core.sim.files import FileRule

NAME_MAX = 255
"""Bytes in one file name on Linux file systems (ext4, xfs, btrfs, tmpfs); a longer one makes stat fail."""


class SourcePathRefused(VGNavError):
    """A path a client may not open as a source (outside the data folder, or not a plain path)."""


def _within(path: PurePosixPath, root: PurePosixPath) -> PurePosixPath | None:
    return path.relative_to(root) if path == root or root in path.parents else None


class _Refused(Exception):
    """Why a path is refused, without the path (the caller words the message)."""


WORLD_FILES = "a world from the network names files in it only"


def confine_source(path: str, data_dir: Path | None) -> Path:
    """The resolved file or folder `path` names inside `data_dir` (relative to it, or absolute inside it);
    SourcePathRefused otherwise."""
    try:
        return _confine(path, data_dir, "give a path in it, or 'sample'")
    except _Refused as exc:
        raise SourcePathRefused(f"path {path[:80]!r}: {exc}") from None


def world_file_rule(data_dir: Path | None) -> FileRule:
    """The rule for the files a world from the network names (core/sim/files.py): the data folder's, as for every
    other path from the network (refused by its text, the same words whether anything is there or not)."""
    from core.sim.files import FileRefused

    def rule(path: Path) -> Path:
        try:
            return _confine(str(path), data_dir, WORLD_FILES)
        except _Refused as exc:
            raise FileRefused(str(exc)) from None
    return rule


def _confine(path: str, data_dir: Path | None, hint: str) -> Path:
    """The resolved path inside `data_dir`; _Refused saying why not (`hint` after 'not inside the data folder')."""
    if data_dir is None:
        raise _Refused("no data folder is set, only 'sample' can be opened (vgnav serve --data-dir DIR)")
    if not path or len(path) > 1024 or any(ord(c) < 32 for c in path) or "\\" in path:
        raise _Refused("empty, over 1024 characters, or with backslashes or control characters")
    if ".." in path.split("/"):
        raise _Refused("'..' is not allowed (path traversal)")
    outside = _Refused(f"not inside the data folder ({hint})")
    root = data_dir.resolve()
    given = PurePosixPath(path)
    if given.is_absolute():     # inside the data folder as given or as resolved; checked on the text alone
        relative = _within(given, PurePosixPath(data_dir.absolute())) or _within(given, PurePosixPath(root))
        if relative is None:
            raise outside
    else:
        relative = given
    if not relative.parts or any(part.startswith(".") for part in relative.parts):
        raise _Refused("names the data folder itself or a hidden entry")
    if any(len(part.encode()) > NAME_MAX for part in relative.parts):
        raise _Refused(f"a name in it is over {NAME_MAX} bytes (no file system holds it)")
    try:
        target = (root / relative).resolve()
    except (OSError, RuntimeError):                 # a symlink loop inside the data folder
        raise _Refused("cannot be resolved") from None
    if not target.is_relative_to(root):            # a symlink leading out
        raise outside
    return target
