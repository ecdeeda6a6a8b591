"""Run the workbench's servers: viser privately on 127.0.0.1, FastAPI (API, dashboard, /scene/ proxy) on host:port.

    serve(session)                                  # http://127.0.0.1:8080/, blocks until Ctrl-C
    serve(session, host="0.0.0.0", port=8080)       # exposed: a token is generated and printed
    handle = start_server(session, port=0)          # in a thread (tests, notebooks): handle.url, handle.stop()

Safe by default: both servers bind 127.0.0.1. A host that is not a loopback address requires a token (generated
when not given), checked on every API call and on the scene's page and websocket; viser itself is never
exposed, the browser reaches it through the FastAPI server's /scene/ routes. viser's own port checks the same
token and refuses foreign origins too (a local web page or user can reach 127.0.0.1).
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import uvicorn

from core.errors import VGNavError

from ..session import Session
from .api import create_app
from .upload import DEFAULT_UPLOAD_LIMIT


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'; any other address or name counts as exposed."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass
class ServerHandle:
    """A running workbench server: its URL (with the token when there is one), port, and stop()."""

    url: str
    port: int
    token: str | None
    scene: Any                      # the viser workbench (app.workbench.WorkbenchHandle), or None
    _server: uvicorn.Server
    _thread: threading.Thread | None = None
    _stopped: bool = field(default=False, repr=False)

    @property
    def scene_port(self) -> int | None:
        """The private 127.0.0.1 port of the viser server, or None without a scene."""
        return None if self.scene is None else int(self.scene.port)

    def stop(self) -> None:
        """Stop the HTTP server and the viser scene (the session stays open: its owner closes it)."""
        if self._stopped:
            return
        self._stopped = True
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        if self.scene is not None:
            self.scene.stop()


def _bind(host: str, port: int, *, strict: bool = False, tries: int = 100) -> socket.socket:
    """A socket bound to host:port, or (unless `strict`) to the next free port above it (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    for candidate in [port] if port == 0 or strict else range(port, min(port + tries, 65536)):
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host.strip("[]"), candidate))
            sock.listen(2048)                      # listening now: a second server cannot bind it too
        except OSError as exc:
            sock.close()
            if strict:
                raise VGNavError(f"port {port} on {host}: cannot listen ({exc.strerror or exc}); leave out "
                                 "--strict-port to take the next free one") from None
            continue
        return sock
    raise VGNavError(f"no free port on {host} from {port} to {port + tries - 1}")


def _start_scene(session: Session, state_dir: str | Path | None, port: int, *, api_port: int, token: str | None,
                 data_dir: str | Path, cors_origins: tuple[str, ...]) -> Any:
    """The viser workbench on 127.0.0.1:port, open to the same token, data folder and origins as the API."""
    from ..workbench import start_workbench
    from .guard import loopback_origins

    return start_workbench(session, host="127.0.0.1", port=port, state_dir=state_dir, data_dir=data_dir,
                           token=token, trusted_origins=loopback_origins(api_port) + tuple(cors_origins))


def _prepare(session: Session, *, host: str, port: int, token: str | None, data_dir: str | Path,
             cors_origins: tuple[str, ...], upload_limit_bytes: int, scene: bool, state_dir: str | Path | None,
             strict_port: bool = False, tune_storage: str | None = None,
             ) -> tuple[ServerHandle, uvicorn.Server, socket.socket]:
    if not is_loopback(host) and not token:
        token = secrets.token_urlsafe(24)
    sock = _bind(host, port, strict=strict_port)        # before viser starts: a busy range fails fast
    bound = sock.getsockname()[1]
    # viser on 127.0.0.1 next to the API's port (viser itself moves on when that one is busy)
    scene_handle = _start_scene(session, state_dir, 0 if port == 0 else bound + 1, api_port=bound, token=token,
                                data_dir=data_dir, cors_origins=cors_origins) if scene else None
    app = create_app(session, token=token, data_dir=data_dir, cors_origins=cors_origins,
                     upload_limit_bytes=upload_limit_bytes, tune_storage=tune_storage,
                     viser_port=None if scene_handle is None else int(scene_handle.port))
    config = uvicorn.Config(app, log_level="warning", lifespan="off", ws_max_size=16 << 20, timeout_graceful_shutdown=3)
    server = uvicorn.Server(config)
    shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
    shown = f"[{shown}]" if ":" in shown else shown
    url = f"http://{shown}:{bound}/" + (f"?token={token}" if token else "")
    handle = ServerHandle(url=url, port=bound, token=token, scene=scene_handle, _server=server)
    return handle, server, sock


def start_server(session: Session, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
                 data_dir: str | Path = "data", cors_origins: tuple[str, ...] = (),
                 upload_limit_bytes: int = DEFAULT_UPLOAD_LIMIT, scene: bool = True,
                 state_dir: str | Path | None = None, strict_port: bool = False,
                 tune_storage: str | None = None) -> ServerHandle:
    """Start the servers in a background thread; returns once they accept.

    A busy `port` moves on to the next free one (handle.port says which), or with `strict_port` raises
    VGNavError; 0 picks any free port.

    `scene=False` serves the API and dashboard without the viser scene; `state_dir` goes to the workbench;
    `tune_storage` is the database URL tuning studies may use besides SQLite files in STATE_DIR/tune."""
    handle, server, sock = _prepare(session, host=host, port=port, token=token, data_dir=data_dir,
                                    cors_origins=cors_origins, upload_limit_bytes=upload_limit_bytes, scene=scene,
                                    state_dir=state_dir, strict_port=strict_port, tune_storage=tune_storage)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, name="vgnav-http", daemon=True)
    handle._thread = thread
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started and thread.is_alive() and time.monotonic() < deadline:
        time.sleep(0.02)
    if not server.started:
        handle.stop()
        raise RuntimeError("the HTTP server did not start")
    return handle


def serve(session: Session, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
          data_dir: str | Path = "data", cors_origins: tuple[str, ...] = (),
          upload_limit_bytes: int = DEFAULT_UPLOAD_LIMIT, scene: bool = True,
          state_dir: str | Path | None = None, strict_port: bool = False, tune_storage: str | None = None) -> None:
    """Serve the workbench until interrupted, printing its URL (with the token when exposed)."""
    handle, server, sock = _prepare(session, host=host, port=port, token=token, data_dir=data_dir,
                                    cors_origins=cors_origins, upload_limit_bytes=upload_limit_bytes, scene=scene,
                                    state_dir=state_dir, strict_port=strict_port, tune_storage=tune_storage)
    if port not in (0, handle.port):
        print(f"port {port} is busy: serving on {handle.port}", file=sys.stderr, flush=True)
    print(f"VG-Nav Workbench: {handle.url}", flush=True)
    print(f"  API docs {handle.url.split('?')[0]}docs   3D scene "
          f"{handle.url.split('?')[0]}scene/" if handle.scene_port else "  (no 3D scene)", flush=True)
    if handle.token:
        print(f"  exposed on {host}: every request needs the token (open the URL above once, or send "
              f"'Authorization: Bearer {handle.token}')", file=sys.stderr, flush=True)
    try:
        server.run(sockets=[sock])
    finally:
        if handle.scene is not None:
            handle.scene.stop()
