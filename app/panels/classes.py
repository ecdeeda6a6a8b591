"""Navigable-class checkboxes: one per class name of the current frame (I_nav = 255 for the checked ones)."""

from __future__ import annotations

import time
from collections.abc import Callable

import viser

from core.config import Config

PATH = "visual.segmenter.navigable_classes"


class ClassesPanel:
    """Checkboxes rebuilt when the frame's class names change; a toggle submits the whole class list."""

    def __init__(self, gui: viser.GuiApi, folder: viser.GuiFolderHandle,
                 submit: Callable[[str, list[str], float], None], inflight: Callable[[str], bool]) -> None:
        self.gui, self.folder, self._submit, self._inflight = gui, folder, submit, inflight
        self.names: tuple[str, ...] = ()
        self.boxes: dict[str, viser.GuiCheckboxHandle] = {}
        with folder:
            self.note = gui.add_markdown("*No class names yet.*")

    def show(self, class_names: tuple[str, ...], config: Config) -> None:
        """Offer `class_names` (plus configured classes the frame lacks) and tick the navigable ones."""
        wanted = list(config.visual.segmenter.navigable_classes)
        names = tuple(class_names) + tuple(c for c in wanted if c not in class_names)
        if names != self.names:
            for box in self.boxes.values():
                box.remove()
            self.boxes = {}
            with self.folder:
                for name in names:
                    missing = name not in class_names
                    box = self.gui.add_checkbox(f"{name} navigable" + (" (not in this frame)" if missing else ""),
                                                name in wanted, hint=f"Pixels labelled {name!r} count as navigable "
                                                                     f"(I_nav = 255).")
                    box.on_update(self._make_callback())
                    self.boxes[name] = box
            self.names = names
            self.note.content = (f"Frame classes: {', '.join(class_names)}" if class_names
                                 else "*This frame has no label image: use the RGB segmenter.*")
        if self._inflight(PATH):
            return                              # a toggle is on its way: do not undo it
        for name, box in self.boxes.items():
            if box.value != (name in wanted):
                box.value = name in wanted

    def _make_callback(self):
        async def toggled(event: viser.GuiEvent) -> None:
            if event.client is None:
                return
            self._submit(PATH, [name for name, box in self.boxes.items() if box.value], time.perf_counter())
        return toggled
