"""The live workbench: one viser server showing one Session, its scene and its panels.

    handle = start_workbench(session, host="127.0.0.1", port=8080, data_dir="data")
    print(handle.url)            # the port viser really got (it moves on silently when one is busy)
    handle.stop()

Who may connect: every request and websocket on viser's port passes the workbench's access rule
(app/rest/guard.py, hooked in by app/viser_shim.py) before viser sees it: an Origin other than the scene's own
(http://127.0.0.1:PORT, http://localhost:PORT) or `trusted_origins` is refused, and with a `token` (an exposed
server) so is a request without it. Open path opens sources from the data folder only (app/source_paths.py,
the REST API's rule); uploads land in its `uploads/` folder.

Every finished run of the session is drawn in two atomic groups of messages from the session's worker thread:
the layers that changed with the status and legends, then the rest of the panels (timings, images, presets),
so results are shown in order, a stale one never overwrites a newer one, and the scene update waits for no
image encoding. viser's share-URL feature (a public tunnel through a third-party server) is
switched off: its button is hidden and a client's request for it is answered with a notice, nothing else.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import viser

from core.errors import VGNavError

from .live import live_link
from .panels import Panels
from .rest.guard import AccessRule, loopback_origins
from .scene import FOLLOW_PICK, WorkbenchScene
from .session import Session, Update
from .source_paths import confine_source
from .viser_shim import cap_uploads, guard_gui_updates, guard_requests, replace_message_handler

log = logging.getLogger(__name__)

TITLE = "VG-Nav Workbench"
SCENE_UPLOAD_LIMIT = 512 << 20     # bytes: viser holds an upload in memory whole (the REST upload streams to disk)


def disable_share_url(server: viser.ViserServer) -> None:
    """Make viser's share-URL (public tunnel) unreachable: hide the button, answer requests with a notice."""
    def refuse(client_id: int, message: Any) -> None:
        log.warning("client %s asked for a share URL: refused (the workbench never opens public tunnels)",
                    client_id)
        client = server.get_clients().get(client_id)
        if client is not None:
            client.add_notification("Sharing is disabled", "The workbench does not open public share links; "
                                    "save an HTML snapshot instead (Tools).", auto_close_seconds=6.0)

    replace_message_handler(server, "ShareUrlDisconnect", None)
    replace_message_handler(server, "ShareUrlRequest", refuse)

    def no_tunnel(*args: Any, **kwargs: Any) -> None:
        log.warning("request_share_url() called: refused")
        return None

    server.request_share_url = no_tunnel   # type: ignore[method-assign]


def open_path(path: str, config=None) -> tuple[Any, str]:
    """Open a source path (or 'sample') as (source, its resolved path); SourceError when it or its first frame
    cannot be read."""
    from core.errors import SourceError
    from core.io import open_source

    source = open_source(path, config=config, progress=False)
    if len(source) == 0:
        raise SourceError("no frames in it", path=path)
    source[0]   # a source whose first frame cannot be read is refused before it replaces the current one
    return source, (path if path == "sample" else str(Path(path).expanduser().resolve()))


@dataclass
class Workbench:
    """Session + server + scene + panels, wired."""

    session: Session
    server: viser.ViserServer
    state_dir: Path | None = None
    data_dir: Path | None = None            # where Open path may open sources from (None: only 'sample')
    scene: WorkbenchScene = field(init=False)
    panels: Panels = field(init=False)
    draws: int = 0                          # results drawn (for tests)
    last_sent: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._closers: list = []
        self.server.gui.configure_theme(control_width="large", show_share_button=False, brand_color=(46, 110, 180))
        self.server.gui.main_panel.dock_right()
        self.server.gui.set_panel_label(TITLE)
        self.server.scene.configure_environment_map(None)
        # Nothing in the scene casts a shadow; the lights' three cascaded shadow maps were rendered every frame.
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self.scene = WorkbenchScene(self.server, on_goal_moved=self._goal_moved, on_pick=self._picked)
        live_link(self.session, data_dir=self.data_dir)        # recordings of a live robot go to the data folder
        self.panels = Panels(self.server, self.session, self.scene, state_dir=self.state_dir,
                             upload_dir=None if self.data_dir is None else self.data_dir / "uploads",
                             open_source=self._open_source)
        cap_uploads(self.server, SCENE_UPLOAD_LIMIT, self._upload_refused)
        guard_gui_updates(self.server)
        self._unsubscribe = [self.session.subscribe(self._on_update),
                             self.session.subscribe_changes(self.panels.pending)]
        if self.session.result is not None:
            self._on_update(Update(self.session.generation, self.session.result, self.session.error, True, True))

    def _on_update(self, update: Update) -> None:
        with self._lock:
            try:
                with self.server.atomic():
                    sent = self.scene.draw(update.result) if update.result is not None else []
                    self.panels.show(update, sent)
                self.last_sent = sent
                self.server.flush()          # send now rather than at the next message window
                self.panels.drawn(update)
                with self.server.atomic():
                    self.panels.show_details(update)
                self.server.flush()
                self.draws += 1
            except Exception:
                log.exception("drawing result %s failed", update.generation)

    def redraw(self) -> None:
        """Draw the last result again with the layers' legends (after a change of what the scene shows, such as a
        simulated world handed to it)."""
        with self._lock:
            result = self.scene.result
            if result is None:
                return
            with self.server.atomic():
                self.panels.layers.show(result, self.scene.redraw())
            self.server.flush()

    def _open_source(self, path: str) -> tuple[Any, str]:
        """Open path: 'sample' or a source in the data folder (the REST API's rule), as (source, name)."""
        return open_path(path if path == "sample" else str(confine_source(path, self.data_dir)), self.session.config)

    def _goal_moved(self, x: float, y: float) -> None:
        try:
            self.session.update({"planner.goal_x_m": round(x, 2), "planner.goal_y_m": round(y, 2),
                                 "planner.use_frame_goal": False})
        except VGNavError as exc:
            self.panels.show_error(str(exc))

    def _upload_refused(self, name: str, size: int) -> None:
        self.panels.show_error(f"upload {name[:80]!r}: {size:,} bytes is over the limit of {SCENE_UPLOAD_LIMIT:,} "
                               "bytes of an upload through the scene (the dashboard's upload takes up to 2 GiB)")

    def _picked(self, text: str, client: viser.ClientHandle | None) -> None:
        self.panels.pick.show(text)
        if self.scene.result is not None:      # the layers that follow the click have new legends
            self.panels.layers.show(self.scene.result, list(FOLLOW_PICK))

    def on_close(self, callback) -> None:
        """Call `callback()` when the workbench closes (attached drivers such as the live simulation)."""
        self._closers.append(callback)

    def close(self) -> None:
        """Detach from the session and stop the panels' threads and attached drivers."""
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        for closer in self._closers:
            closer()
        self.panels.close()


@dataclass
class WorkbenchHandle:
    """A running workbench: its URL and port (the one viser really bound), and stop()."""

    workbench: Workbench
    host: str

    @property
    def server(self) -> viser.ViserServer:
        """The viser server."""
        return self.workbench.server

    @property
    def port(self) -> int:
        """The port viser bound (not necessarily the one asked for)."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        """http://HOST:PORT of the workbench."""
        return f"http://{self.host}:{self.port}"

    def stop(self) -> None:
        """Stop the server and the workbench's threads (the session stays open)."""
        self.workbench.close()
        self.server.stop()


def start_workbench(session: Session, *, host: str = "127.0.0.1", port: int = 8080,
                    state_dir: str | Path | None = None, data_dir: str | Path | None = None,
                    token: str | None = None, trusted_origins: tuple[str, ...] = ()) -> WorkbenchHandle:
    """Serve `session` in a browser at http://host:port (127.0.0.1 unless told otherwise).

    Sources open from `data_dir` (default STATE_DIR/data; none without a state directory: only 'sample');
    `token` and `trusted_origins` (besides the scene's own) decide who may connect (see the module doc)."""
    server = viser.ViserServer(host=host, port=port, label=TITLE, verbose=False)
    guard_requests(server, AccessRule(token=token, trusted_origins=trusted_origins,
                                      own_origins=loopback_origins(server.get_port())))
    disable_share_url(server)
    directory = Path(state_dir) if state_dir is not None else session.state_dir
    data = Path(data_dir) if data_dir is not None else None if directory is None else directory / "data"
    workbench = Workbench(session, server, state_dir=directory, data_dir=None if data is None else data.resolve())
    return WorkbenchHandle(workbench, host)
