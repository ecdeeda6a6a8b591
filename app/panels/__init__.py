"""The workbench's GUI: status, every config parameter grouped as the method is, layers, frames, tools.

    panels = Panels(server, session, scene, state_dir=...)
    panels.show(update)          # after a run: status, legends (with the scene's update)
    panels.show_details(update)  # then timings, images, classes, presets, ...
    panels.pending(generation)   # a change was scheduled: 'computing' badge, GUI sync

Parameter controls are built from the config model (`params.py`), in the folders the model declares: its
sections' `groups`, which each field joins with its `group` (`core.config.param_folders`). Every leaf of Config
in a folder except the class list (checkboxes) gets exactly one control; the simulator's section has no folder
(the live simulation panel shows it).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import viser

from core.config import Config, iter_params, param_folders

from ..latency import LatencyMeter
from ..live import live_link
from ..livesim import LiveSource
from ..scene import WorkbenchScene
from ..session import Session, Update
from ..snapshot import SnapshotPanel
from ..tour import TourPanel
from .classes import ClassesPanel
from .client import add_client_fixes
from .compare import ComparePanel
from .fit import FitPanel
from .frames import FramesPanel
from .images import ImagesPanel
from .layers import LayersPanel
from .live import LivePanel
from .params import ParamControls
from .pick import PickPanel
from .presets import PresetsPanel, add_history
from .status import StatusPanel
from .tune import TunePanel

__all__ = ["Panels"]


class Panels:
    """All GUI panels of the workbench over one session and scene."""

    def __init__(self, server: viser.ViserServer, session: Session, scene: WorkbenchScene, *,
                 state_dir: Path | None, upload_dir: Path | None, open_source) -> None:
        self.server, self.session, self.scene = server, session, scene
        gui = server.gui
        self.status = StatusPanel(gui)
        add_client_fixes(gui)          # arrow keys on sliders must not move the camera (see client.py)
        self.latency = LatencyMeter(on_sample=lambda kind, ms: self.status.latency(self.latency))
        self.history = add_history(gui, session, self._input_applied)
        live_link(session).on_selected = self.latency.input     # live frame in -> its result drawn
        self.pick = PickPanel(gui)     # a clicked LNP's numbers, above the tabs: seen from every tab
        self.tabs = gui.add_tab_group()
        self.params = ParamControls(gui, session.update, lambda: session.config, self._param_error,
                                    on_applied=self._input_applied)
        self._folders: dict[tuple[str, ...], viser.GuiFolderHandle] = {}
        with self.tabs.add_tab("Method"):
            self._build_params(gui)
        self.classes = ClassesPanel(gui, self._folders[("Visual (II-B)", "Navigable classes")], self.params.submit,
                                    self.params.inflight)
        with self._folders[("Geometry (II-A)", "Fit hyperparameters (ELBO)")]:
            self.fit = FitPanel(gui, session, on_error=self.show_error)
        with self.tabs.add_tab("Layers"):
            self.layers = LayersPanel(gui, scene)
        with self.tabs.add_tab("Frames"):
            self.frames = FramesPanel(gui, session, on_error=self.show_error,
                                      upload_dir=upload_dir,
                                      open_source=open_source, on_selected=self._input_applied)
            with gui.add_folder("Live robot (Foxglove WebSocket)", expand_by_default=False):
                self.live = LivePanel(gui, live_link(session), on_error=self.show_error, open_source=self.frames.open)
            with gui.add_folder("Images", expand_by_default=True):
                self.images = ImagesPanel(gui)
            with gui.add_folder("Stage timings", expand_by_default=True):
                self.status.build_timing(gui)
        self.tools_tab = self.tabs.add_tab("Tools")
        with self.tools_tab, gui.add_folder("Compare modes", expand_by_default=True):
            self.compare = ComparePanel(gui, session, scene, on_error=self.show_error)
        with self.tools_tab, gui.add_folder("Method tour", expand_by_default=True):
            self.tour = TourPanel(gui, set_visible=self.layers.set_visible, visibility=self.layers.visibility,
                                  current=lambda: session.result)
        with self.tools_tab, gui.add_folder("Snapshots and recordings", expand_by_default=False):
            self.snapshots = SnapshotPanel(gui, server, folder=None if state_dir is None else state_dir / "snapshots",
                                           config=lambda: session.config, describe=self._describe_source)
        with self.tools_tab, gui.add_folder("Presets and files", expand_by_default=False):
            self.presets = PresetsPanel(gui, session, preset_dir=None if state_dir is None else state_dir / "presets",
                                        on_error=self.show_error)
        live = session.source if isinstance(session.source, LiveSource) else None
        with self.tabs.add_tab("Tune"):         # studies run on the served world (vgnav serve --sim S --world FILE)
            self.tune = TunePanel(gui, session, scene=server.scene,
                                  folder=None if state_dir is None else state_dir / "tune",
                                  world=None if live is None else live.simulator.world, on_error=self.show_error)

    def _build_params(self, gui: viser.GuiApi) -> None:
        for titles, expand in param_folders():
            parent = self._folders.get(titles[:-1])
            with parent if parent is not None else contextlib.nullcontext():
                self._folders[titles] = gui.add_folder(titles[-1], expand_by_default=expand)
        for spec in iter_params(self.session.config):
            if spec.folder:
                with self._folders[spec.folder]:
                    self.params.add(spec.path)

    # ------------------------------------------------------------------ events
    def _input_applied(self, generation: int, stamp: float) -> None:
        """A user change (control, class box, frame step, undo / redo / reset) that arrived at `stamp`
        (perf_counter s) was scheduled as `generation`: measure it, and drop an error box about an earlier input."""
        self.latency.input(generation, stamp)
        self.status.input_applied()

    def _param_error(self, message: str, paths: list[str]) -> None:
        self.show_error(f"Not applied: {message}")

    def show_error(self, message: str) -> None:
        """Show (or with '' clear) the error box."""
        self.status.show_error(message)

    def pending(self, generation: int) -> None:
        """A change was scheduled (from any thread): badge and GUI sync."""
        self.status.pending(generation)
        self.params.sync(self.session.config)

    def show(self, update: Update, sent: list[str] | None = None) -> None:
        """A run finished: the status and the layers' availability and legends (of the layers in `sent`), sent
        with the scene's update; the rest follows in show_details."""
        result = update.result
        if result is None:
            self.status.show_error(f"Engine: {update.error}")
            return
        self.status.shown(result, update.generation, self.session.generation, update.error)
        self.layers.show(result, sent)

    def show_details(self, update: Update) -> None:
        """After the result is on its way: timings, images, classes, frames, presets, fit, tour and compare view
        (images take milliseconds to encode, which the scene update need not wait for)."""
        result = update.result
        session = self.session
        if result is None:
            return
        if update.error is None:
            self.status.timings(result)
        self.images.show(result)
        config: Config = session.config
        self.classes.show(result.frame.class_names, config)
        self.frames.show(session.frame_index, session.num_frames, self._describe_source())
        self.presets.show(config)
        self.fit.show(result)
        self.tour.show(result)
        if update.config_changed or update.frame_changed:
            self.compare.refresh()

    def drawn(self, update: Update) -> None:
        """The result of `update` has been handed to the websocket: record and show input-to-scene latency."""
        if update.result is not None:
            self.latency.drawn(update.result, update.generation)
            self.snapshots.result_drawn()

    def _describe_source(self) -> str:
        session = self.session
        frame = session.frame()
        camera = "LiDAR + camera" if frame.has_camera else "LiDAR only (visual layers unavailable)"
        name = Path(session.source_name).name if session.source_name else "source"
        return f"**{name}**: frame {session.frame_index} of {session.num_frames} ({camera}), stamp {frame.stamp:.2f} s"

    def close(self) -> None:
        """Stop background threads."""
        self.params.close()
        self.live.close()
        self.frames.pause()
        self.compare.close()
        self.fit.close()
        self.tune.close()
