"""Which paths a client may open as a source: one rule for the REST API and the scene's "Open path".

A source lies in the data folder: a path relative to it, or an absolute path inside it. '..', hidden components
('.incoming', where uploads are staged), backslashes and control characters are refused, and so is a symlink
leading out. A path outside the data folder is refused before the file system is asked anything about it, with
the same message whatever is there, so a client cannot learn which files the server holds. ("sample", the
shipped sequence, is not a path: callers handle it first.)
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from core.errors import VGNavError

NAME_MAX = 255
"""Bytes in one file name on Linux file systems (ext4, xfs, btrfs, tmpfs); a longer one makes stat fail."""


class SourcePathRefused(VGNavError):
    """A path a client may not open as a source (outside the data folder, or not a plain path)."""


def _within(path: PurePosixPath, root: PurePosixPath) -> PurePosixPath | None:
    return path.relative_to(root) if path == root or root in path.parents else None


def confine_source(path: str, data_dir: Path | None) -> Path:
    """The resolved file or folder `path` names inside `data_dir` (relative to it, or absolute inside it);
    SourcePathRefused otherwise."""
    shown = repr(path[:80])
    if data_dir is None:
        raise SourcePathRefused(f"path {shown}: no data folder is set, only 'sample' can be opened "
                                "(vgnav serve --data-dir DIR)")
    if not path or len(path) > 1024 or any(ord(c) < 32 for c in path) or "\\" in path:
        raise SourcePathRefused(f"path {shown}: empty, over 1024 characters, or with backslashes or control "
                                "characters")
    if ".." in path.split("/"):
        raise SourcePathRefused(f"path {shown}: '..' is not allowed (path traversal)")
    outside = SourcePathRefused(f"path {shown}: not inside the data folder (give a path in it, or 'sample')")
    root = data_dir.resolve()
    given = PurePosixPath(path)
    if given.is_absolute():     # inside the data folder as given or as resolved; checked on the text alone
        relative = _within(given, PurePosixPath(data_dir.absolute())) or _within(given, PurePosixPath(root))
        if relative is None:
            raise outside
    else:
        relative = given
    if not relative.parts or any(part.startswith(".") for part in relative.parts):
        raise SourcePathRefused(f"path {shown}: names the data folder itself or a hidden entry")
    if any(len(part.encode()) > NAME_MAX for part in relative.parts):
        raise SourcePathRefused(f"path {shown}: a name in it is over {NAME_MAX} bytes (no file system holds it)")
    try:
        target = (root / relative).resolve()
    except (OSError, RuntimeError):                 # a symlink loop inside the data folder
        raise SourcePathRefused(f"path {shown}: cannot be resolved") from None
    if not target.is_relative_to(root):            # a symlink leading out
        raise outside
    return target
