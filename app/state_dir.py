"""The workbench's state directory: where it is, the files it holds, and the lock that gives it one session.

    STATE_DIR/config.yaml    the autosaved config (app.session rewrites it on every change)
    STATE_DIR/session.json   the autosaved source and frame
    STATE_DIR/serve.lock     flock-ed by the one session autosaving here; holds its pid (and URL once serving)

Nothing heavy is imported at load (the config model only inside restore_state), so `vgnav --help` stays fast.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.errors import ConfigError, VGNavError

if TYPE_CHECKING:
    from core.config import Config

CONFIG_FILE = "config.yaml"
STATE_FILE = "session.json"
LOCK_FILE = "serve.lock"


def default_state_dir() -> Path:
    """Where the session autosaves its config and state unless --state-dir says otherwise."""
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "vgnav" / "workbench"


class StateDirLock:
    """An exclusive lock on STATE_DIR/serve.lock, held while one session autosaves there (released on close or
    when the process dies, kill -9 included). The file is written in place, never renamed: a rename would leave
    the lock on the old file."""

    def __init__(self, state_dir: str | Path) -> None:
        self.state_dir = Path(state_dir)
        path = self.state_dir / LOCK_FILE
        try:
            self.state_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise VGNavError(f"state dir {self.state_dir}: cannot use it ({exc.strerror or exc}); "
                             "pass another --state-dir") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise VGNavError(f"state dir {self.state_dir} is in use by another vgnav session{holder}: stop it, or "
                             "pass another --state-dir") from None
        self._fd: int | None = fd
        self.record()

    def record(self, **info: object) -> None:
        """Say in the lock file who holds it: this pid and `info` (e.g. url=...), for a second server's message."""
        if self._fd is None:
            return
        data = json.dumps({"pid": os.getpid(), **info}).encode()
        with contextlib.suppress(OSError):     # only the second server's message would miss it
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, data, 0)

    def release(self) -> None:
        """Let another session use the state dir."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def served_by(state_dir: str | Path) -> str | None:
    """' (pid N, URL)' of the session that holds `state_dir` ('' when it did not say), or None when none does."""
    try:
        fd = os.open(Path(state_dir) / LOCK_FILE, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)      # free: nobody serves it (released at once below)
    except BlockingIOError:
        return _holder(fd)
    finally:
        os.close(fd)
    return None


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
    except (OSError, ValueError):
        return ""
    if not isinstance(info, dict):
        return ""
    parts = [f"pid {info['pid']}" if "pid" in info else "", str(info.get("url", ""))]
    return f" ({', '.join(p for p in parts if p)})" if any(parts) else ""


@dataclass(frozen=True)
class Restored:
    """What a previous session left in a state dir: its config (None without one), its state, what was wrong."""

    config: Config | None
    state: dict[str, Any]
    problems: list[str]          # one line per invalid value (it took its default) or unreadable file
    kept: Path | None            # the invalid config file's copy, kept beside it before any autosave rewrites it


def restore_state(state_dir: str | Path) -> Restored:
    """The autosaved config and state of a previous session in `state_dir`, keeping every valid value."""
    from core.config import salvage_config

    state_dir = Path(state_dir)
    config, problems, kept = None, [], None
    if (state_dir / CONFIG_FILE).exists():
        try:
            config, problems = salvage_config(state_dir / CONFIG_FILE)
        except ConfigError as exc:
            problems = [str(exc)]
        if problems:
            try:
                kept = _keep_aside(state_dir / CONFIG_FILE)
            except (OSError, UnicodeDecodeError) as exc:
                problems.append(f"{state_dir / CONFIG_FILE}: cannot keep a copy before the next save ({exc})")
    state: dict[str, Any] = {}
    if (state_dir / STATE_FILE).exists():
        try:
            state = json.loads((state_dir / STATE_FILE).read_text())
        except (OSError, ValueError) as exc:
            problems.append(f"{state_dir / STATE_FILE}: ignored ({exc})")
    return Restored(config, state if isinstance(state, dict) else {}, problems, kept)


def _keep_aside(path: Path) -> Path:
    """Keep `path` as `<stem>.invalid-<time><suffix>` beside it (a hard link: no read needed, the autosave's
    rename leaves it the old content), before an autosave replaces it; a restart on the same file finds it."""
    from core.config import atomic_write_text

    for kept in sorted(path.parent.glob(f"{path.stem}.invalid-*{path.suffix}")):
        if kept.samefile(path):
            return kept
    copy = path.with_name(f"{path.stem}.invalid-{time.strftime('%Y%m%dT%H%M%S')}{path.suffix}")
    try:
        os.link(path, copy)
    except OSError:                               # a file system without hard links, or a copy of that second
        atomic_write_text(copy, path.read_text())
    return copy
