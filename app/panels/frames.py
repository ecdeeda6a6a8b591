"""Frame navigation (slider, previous / next, play at a rate) and opening another source (path or upload)."""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path

import viser

from core.errors import VGNavError

from ..session import Session

log = logging.getLogger(__name__)
UPLOAD_TYPES = ".npz .bin .pcd .ply .npy .bag .mcap .db3 .yaml"


class FramesPanel:
    """Moves through the source's frames; plays them at a rate without ever queueing more than one."""

    def __init__(self, gui: viser.GuiApi, session: Session, *, on_error: Callable[[str], None],
                 upload_dir: Path | None, open_source: Callable[[str], tuple[object, str]],
                 on_selected: Callable[[int, float], None] | None = None) -> None:
        self.session, self._on_error, self._open, self._on_selected = session, on_error, open_source, on_selected
        self.upload_dir = upload_dir
        count = max(session.num_frames, 1)
        self.slider = gui.add_slider("Frame", 0, max(count - 1, 1), 1, session.frame_index,
                                     disabled=count < 2, hint="Frame of the source to run (0-based).")
        self.step_buttons = gui.add_button_group("Step", ("<< prev", "play", "pause", "next >>"))
        self.rate = gui.add_slider("Play rate (Hz)", 0.5, 20.0, 0.5, 2.0,
                                   hint="Frames per second while playing; a frame is shown only after its result.")
        self.info = gui.add_markdown("")
        self.path = gui.add_text("Open path", "", hint="A bag (.bag, ROS 2 folder, .mcap), a frame folder or one file "
                                                        "(.npz .bin .pcd .ply .npy) in the data folder (relative to "
                                                        "it, or absolute), or 'sample'.")
        self.open_button = gui.add_button("Open source", icon=viser.Icon.FOLDER_OPEN)
        self.upload = gui.add_upload_button("Upload a frame or bag", icon=viser.Icon.UPLOAD,
                                            hint=f"Types read: {UPLOAD_TYPES}.")
        self._paused = threading.Event()
        self._player: threading.Thread | None = None
        self._count = count

        async def moved(event: viser.GuiEvent) -> None:
            if event.client is not None and int(self.slider.value) != session.frame_index:
                self._select(int(self.slider.value), time.perf_counter())

        self.slider.on_update(moved)

        @self.step_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = self.step_buttons.value
            if choice == "play":
                self.play()
            elif choice == "pause":
                self.pause()
            else:
                self.pause()
                step = 1 if choice.startswith("next") else -1
                self._select((session.frame_index + step) % max(session.num_frames, 1), time.perf_counter())

        @self.open_button.on_click
        def _(event: viser.GuiEvent) -> None:
            if self.path.value.strip():
                self.open(self.path.value.strip())

        @self.upload.on_upload
        def _(event: viser.GuiEvent) -> None:
            self._uploaded(self.upload.value.name, self.upload.value.content)

    def _select(self, index: int, stamp: float | None = None) -> None:
        try:
            generation = self.session.select_frame(index)
        except VGNavError as exc:
            self._on_error(str(exc))
            return
        if stamp is not None and self._on_selected is not None:
            self._on_selected(generation, stamp)

    # ------------------------------------------------------------------ play
    def play(self) -> None:
        """Start playing from the current frame (wraps at the end)."""
        if self._player is not None and self._player.is_alive():
            return
        self._paused.clear()
        self._player = threading.Thread(target=self._play, name="vgnav-play", daemon=True)
        self._player.start()

    def pause(self) -> None:
        """Stop playing."""
        self._paused.set()

    @property
    def playing(self) -> bool:
        """True while the player thread runs."""
        return self._player is not None and self._player.is_alive()

    def _play(self) -> None:
        while not self._paused.is_set() and self.session.num_frames > 1:
            generation = self.session.select_frame((self.session.frame_index + 1) % self.session.num_frames)
            try:
                self.session.wait(generation, timeout=60.0)
            except TimeoutError:
                return
            if self._paused.wait(1.0 / max(float(self.rate.value), 0.1)):
                return

    # --------------------------------------------------------------- sources
    def open(self, path: str) -> bool:
        """Open `path` as the session's source (True); an unreadable one leaves the current source and shows why."""
        try:
            source, name = self._open(path)
            self.session.set_source(source, name=name)
        except VGNavError as exc:
            self._on_error(str(exc))
            return False
        self._on_error("")
        return True

    def _uploaded(self, name: str, content: bytes) -> None:
        if self.upload_dir is None:
            self._on_error("uploads need a data folder (vgnav serve --data-dir or --state-dir)")
            return
        safe = re.sub(r"[^A-Za-z0-9._-]", "_", Path(name).name).lstrip(".") or "upload"
        target = self.upload_dir / safe
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with target.open("xb") as handle:       # never over an existing entry (a dangling link included)
                handle.write(content)
        except FileExistsError:
            self._on_error(f"{safe} exists in the data folder's uploads already: upload it under another name")
            return
        if not self.open(str(target)):
            target.unlink()                         # a file the workbench cannot read is not kept

    # ------------------------------------------------------------------ sync
    def show(self, index: int, count: int, description: str) -> None:
        """Show the current frame index, the source size and its description."""
        if count != self._count:
            self._count = count
            self.slider.max = max(count - 1, 1)
            self.slider.disabled = count < 2
        if int(self.slider.value) != index:
            self.slider.value = index
        self.info.content = description
