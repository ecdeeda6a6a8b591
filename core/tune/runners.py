"""Who runs a study's trials: each running trial names its runner, host:pid:run, so a later run can tell one whose
runner is gone (killed, or a cancelled run of this process) from one that is still being computed."""

from __future__ import annotations

import os
import socket
import uuid

_ACTIVE: set[str] = set()       # the runner ids of the studies this process is running now


def start_runner() -> str:
    """A new runner id of this process, active until `end_runner`."""
    runner = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
    _ACTIVE.add(runner)
    return runner


def end_runner(runner: str) -> None:
    """The run is over: the trials it left running count as interrupted from now on."""
    _ACTIVE.discard(runner)


def runner_alive(runner: str | None) -> bool:
    """Whether the run a trial names may still be running (another host's runs are assumed to be)."""
    if not runner or runner.count(":") < 2:
        return False
    host, pid_text, _ = runner.rsplit(":", 2)
    if host != socket.gethostname():
        return True
    pid = int(pid_text)
    if pid == os.getpid():
        return runner in _ACTIVE
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # another user's live process
        return True
    return True
