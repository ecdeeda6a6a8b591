"""Snapshots to share and teach with: the scene as one standalone HTML file (viser's scene serializer and its
embedded client) carrying the config, and recordings of a sequence or sim run that play back offline.

Nothing in the files reaches outside the machine: the viser client is inlined by viser, the scene data is
embedded as base64, and the config rides along as a YAML block plus a data: link to download it.
"""

from __future__ import annotations

import base64
import html
import re
import threading
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import viser

from core.config import Config, config_to_yaml

MAX_SLEEP_S = 2.0        # a recording never waits longer than this between two results
MAX_RESULTS = 400        # a recording stops by itself after this many results


def _stamp() -> str:
    return datetime.now().strftime("%Y%m%d-%H%M%S")


def with_config(page: str, config: Config, *, title: str, notes: str = "") -> str:
    """The viser HTML `page` with the config embedded (YAML block, download link) and a small caption."""
    text = config_to_yaml(config)
    escaped = text.replace("</", "<\\/")
    data_url = "data:application/x-yaml;base64," + base64.b64encode(text.encode()).decode("ascii")
    block = (f'<script type="application/yaml" id="vgnav-config">\n{escaped}</script>'
             f'<div id="vgnav-caption" style="position:fixed;left:12px;bottom:12px;z-index:1000;'
             f'font:12px sans-serif;background:rgba(255,255,255,0.85);padding:6px 8px;border-radius:4px">'
             f'<b>{html.escape(title)}</b><br>{html.escape(notes)}<br>'
             f'<a download="vgnav_config.yaml" href="{data_url}">download the config</a></div>')
    head = page.index("</head>")
    page = page[:head] + f"<title>{html.escape(title)}</title>" + page[head:]
    body = page.rindex("</body>")
    return page[:body] + block + page[body:]


def config_in(page: str) -> str:
    """The config YAML embedded in a snapshot page."""
    match = re.search(r'<script type="application/yaml" id="vgnav-config">\n(.*?)</script>', page, re.S)
    if match is None:
        raise ValueError("no embedded config in this page")
    return match.group(1).replace("<\\/", "</")


def save_snapshot(server: viser.ViserServer, config: Config, folder: Path, *, notes: str = "") -> Path:
    """Write the current scene and `config` to folder/snapshot-<time>.html; returns the path."""
    page = server.get_scene_serializer().as_html()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"snapshot-{_stamp()}.html"
    path.write_text(with_config(page, config, title="VG-Nav Workbench snapshot", notes=notes))
    return path

NO_FILES = ("(none saved yet)",)


class Recorder:
    """Records every scene message from start() to stop() with the real time between results (capped)."""

    def __init__(self, server: viser.ViserServer, folder: Path) -> None:
        self.server, self.folder = server, folder
        self._serializer = None
        self._lock = threading.Lock()
        self._last = 0.0
        self.results = 0
        self.capacity = MAX_RESULTS          # results a recording holds before it stops itself

    @property
    def recording(self) -> bool:
        """True between start() and stop()."""
        return self._serializer is not None

    def start(self) -> None:
        """Begin a recording with the scene as it is now."""
        with self._lock:
            if self._serializer is None:
                self._serializer = self.server.get_scene_serializer()
                self._last, self.results = time.monotonic(), 0

    def result_drawn(self) -> bool:
        """Mark that a result was drawn (inserts the time since the last one); False once the recording is full."""
        with self._lock:
            if self._serializer is None:
                return True
            now = time.monotonic()
            self._serializer.insert_sleep(min(now - self._last, MAX_SLEEP_S))
            self._last = now
            self.results += 1
            return self.results < self.capacity

    def stop(self, config: Config, *, notes: str = "") -> Path | None:
        """End the recording and write folder/recording-<time>.html (plays back offline); None if not recording."""
        with self._lock:
            serializer, self._serializer = self._serializer, None
        if serializer is None:
            return None
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"recording-{_stamp()}.html"
        page = serializer.as_html()
        path.write_text(with_config(page, config, title="VG-Nav Workbench recording",
                                    notes=f"{self.results} results. {notes}"))
        return path


class SnapshotPanel:
    """Buttons: save an HTML snapshot, start / stop a recording; each file written is sent to the browser that asked
    as a download, and every saved file can be downloaded again (Saved files, Download): a recording that stopped
    itself, or a file of an exposed server, whose disk the user cannot reach."""

    def __init__(self, gui: viser.GuiApi, server: viser.ViserServer, *, folder: Path | None,
                 config: Callable[[], Config], describe: Callable[[], str]) -> None:
        self.server, self.folder, self._config, self._describe = server, folder, config, describe
        self.recorder = Recorder(server, folder) if folder is not None else None
        disabled = folder is None
        snap = gui.add_button("Save HTML snapshot", icon=viser.Icon.CAMERA, disabled=disabled,
                              hint="The scene as one standalone HTML file with the config inside; opens offline.")
        self.record = gui.add_button_group("Recording", ("record", "stop and save"), disabled=disabled)
        self.info = gui.add_markdown("" if folder is not None else "*Snapshots need a state directory.*")
        self.files = gui.add_dropdown("Saved files", NO_FILES, disabled=disabled,
                                      hint="Snapshots and recordings of this workbench, newest first.")
        self.fetch = gui.add_button("Download", icon=viser.Icon.DOWNLOAD, disabled=True,
                                    hint="Send the picked file to this browser as a download.")
        self.saved: list[Path] = []
        self._list()

        @snap.on_click
        def _(event: viser.GuiEvent) -> None:
            self.snapshot(event.client)

        @self.record.on_click
        def _(event: viser.GuiEvent) -> None:
            if self.record.value == "record":
                self.recorder.start()
                self.info.content = "Recording... play frames or run the simulator, then stop."
            else:
                path = self.recorder.stop(config(), notes=describe())
                if path is not None:
                    self._saved(path, event.client)

        @self.fetch.on_click
        def _(event: viser.GuiEvent) -> None:
            self.download(event.client)

    def snapshot(self, client: Any) -> Path:
        """Save a snapshot and send it to `client` (a browser) as a download; its path."""
        path = save_snapshot(self.server, self._config(), self.folder, notes=self._describe())
        self._saved(path, client)
        return path

    def download(self, client: Any) -> None:
        """Send the file picked under Saved files to `client` as a download."""
        path = None if self.folder is None else self.folder / self.files.value
        if path is None or self.files.value == NO_FILES[0] or not path.is_file():
            self.info.content = "*No saved file picked.*"
            return
        client.send_file_download(path.name, path.read_bytes(), save_immediately=True)
        self.info.content = f"Sent `{path.name}` to this browser ({path.stat().st_size / 1e6:.1f} MB)."

    def result_drawn(self) -> None:
        """Called after each drawn result (keeps the recording's timing; stops a full one)."""
        if self.recorder is not None and self.recorder.recording and not self.recorder.result_drawn():
            path = self.recorder.stop(self._config(), notes=self._describe())
            if path is not None:
                self._saved(path, None)

    def _list(self) -> None:
        """Offer the folder's snapshots and recordings, newest first."""
        found = [] if self.folder is None or not self.folder.is_dir() else \
            sorted((p for p in self.folder.glob("*.html") if p.name.startswith(("snapshot-", "recording-"))),
                   key=lambda p: p.stat().st_mtime, reverse=True)
        self.files.options = tuple(p.name for p in found) or NO_FILES
        self.files.value = self.files.options[0]
        self.fetch.disabled = not found

    def _saved(self, path: Path, client: Any) -> None:
        self.saved.append(path)
        self._list()
        size = path.stat().st_size / 1e6
        if client is not None:
            client.send_file_download(path.name, path.read_bytes(), save_immediately=True)
            self.info.content = f"Saved ({size:.1f} MB): downloaded as {path.name}; the server keeps it too."
        else:
            self.info.content = (f"The recording was full and stopped itself: saved as {path.name} ({size:.1f} MB). "
                                 "Pick it under Saved files and click Download.")
