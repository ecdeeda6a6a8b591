"""The workbench's GUI: status, every config parameter grouped as the method is, layers, frames, tools.

    panels = Panels(server, session, scene, state_dir=...)
    panels.show(update)          # after a run: status, legends (with the scene's update)
    panels.show_details(update)  # then timings, images, classes, presets, ...
    panels.pending(generation)   # a change was scheduled: 'computing' badge, GUI sync

Parameter controls are built from the config model (`params.py`); the layout below only says which folder
each dotted path (or path prefix) goes in, in the paper's order. Every leaf of Config except the simulator's
(shown by the live simulation panel) and the class list (checkboxes) gets exactly one control.
"""

from __future__ import annotations

from pathlib import Path

import viser

from core.config import Config

from ..latency import LatencyMeter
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
from .params import ParamControls
from .presets import PresetsPanel, add_history
from .status import StatusPanel

__all__ = ["LAYOUT", "Panels"]

# (folder titles from the tab down, expanded?, dotted paths, or prefixes ending in "." or "_")
LAYOUT: tuple[tuple[tuple[str, ...], bool, tuple[str, ...]], ...] = (
    (("Mode and costs (II-C, II-D)",), True, ("planner.",)),
    (("Geometry (II-A)", "S_g: occupancy surface"), False,
     ("geometry.rho_g_m", "geometry.far_points", "geometry.r_min_m", "geometry.azimuth_stride",
      "geometry.seam_margin_rad")),
    (("Geometry (II-A)", "G-SGP"), True,
     ("geometry.num_inducing", "geometry.inducing", "geometry.kernel.", "geometry.fit_every_frame")),
    (("Geometry (II-A)", "Fit hyperparameters (ELBO)"), False, ("geometry.fit.",)),
    (("Geometry (II-A)", "Free space: V_th"), True, ("geometry.var_",)),
    (("Geometry (II-A)", "G-LNPs"), True,
     ("geometry.b_min_s_rad", "geometry.b_max_s_rad", "geometry.lnp_range", "geometry.subgoal_distance_m")),
    (("Geometry (II-A)", "Grids"), False, ("geometry.surface_grid.", "geometry.threshold_grid.", "geometry.lnp_grid.")),
    (("Visual (II-B)", "Navigable classes"), True, ()),
    (("Visual (II-B)", "Segmenter"), False, ("visual.segmenter.",)),
    (("Visual (II-B)", "Navigability cloud"), False, ("visual.cloud_",)),
    (("Visual (II-B)", "N-SGP"), True, ("visual.n_num_inducing", "visual.n_inducing", "visual.nav_threshold",
                                        "visual.n_kernel.", "visual.grid.")),
    (("Visual (II-B)", "D-SGP"), False, ("visual.d_num_inducing", "visual.d_kernel.", "visual.rho_v_m",
                                         "visual.rho_d_m", "visual.d_var_threshold", "visual.d_sgp_always",
                                         "visual.v_lnp_candidates")),
    (("Visual (II-B)", "Camera FoV and LNP navigability"), True,
     ("visual.fov_half_azimuth_rad", "visual.lnp_navigability", "visual.nav_rows_threshold")),
    (("Motion",), False, ("motion.",)),
    (("Display",), False, ("display.",)),
    (("Sensors and engine",), False, ("sensors.", "engine.")),
    (("Robot export keys",), False, ("ros.",)),
)
NOT_IN_LAYOUT = ("version", "sim.", "visual.segmenter.navigable_classes")


def _matches(path: str, patterns: tuple[str, ...]) -> bool:
    return any(path == p or (p.endswith((".", "_")) and path.startswith(p)) for p in patterns)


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

    def _build_params(self, gui: viser.GuiApi) -> None:
        placed: set[str] = set()
        paths = [spec.path for spec in self._specs()]
        for titles, expand, patterns in LAYOUT:
            folder = self._folder(gui, titles, expand)
            with folder:
                for path in paths:
                    if path not in placed and _matches(path, patterns):
                        self.params.add(path)
                        placed.add(path)
        missing = [p for p in paths if p not in placed and not _matches(p, NOT_IN_LAYOUT)]
        if missing:
            raise RuntimeError(f"config parameters without a GUI folder: {', '.join(missing)}")

    def _specs(self):
        from core.config import iter_params

        return list(iter_params(self.session.config))

    def _folder(self, gui: viser.GuiApi, titles: tuple[str, ...], expand: bool) -> viser.GuiFolderHandle:
        for depth in range(1, len(titles) + 1):
            key = titles[:depth]
            if key not in self._folders:
                parent = self._folders.get(key[:-1])
                if parent is None:
                    self._folders[key] = gui.add_folder(key[-1], expand_by_default=expand or depth < len(titles))
                else:
                    with parent:
                        self._folders[key] = gui.add_folder(key[-1], expand_by_default=expand)
        return self._folders[titles]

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
        self.frames.pause()
        self.compare.close()
        self.fit.close()
