"""The compare panel: run the current frame and config under G-Nav, V-Nav and VG-Nav, or under two presets'
VG-Nav (the preset's procedure over the current config, `core.presets.apply_preset`), one cached pipeline per
run on a thread of its own, and show them side by side with a table of what each chose."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from core.config import with_changes
from core.pipeline import Pipeline
from core.presets import DEFAULT_PRESET, apply_preset, preset_names
from core.result import FrameResult

from ..latest import LatestWorker, failure_text
from ..scene import WorkbenchScene
from ..scene.compare import MODES, CompareView
from ..session import Session

WHAT = {"modes": "modes G / V / VG", "presets": "two presets' VG-Nav"}


def presets_table(runs: dict[str, tuple[str, FrameResult]]) -> str:
    """A markdown table: per preset's VG-Nav the selection, its status, its strip's navigable and camera-supported
    rows and the command (narrow: the tools tab is)."""
    index = next(iter(runs.values()))[1].frame.index if runs else 0
    rows = [f"Presets' VG-Nav compared on frame {index} (left to right):", "",
            "| VG-Nav | selected | status | strip nav / data (nav) | v m/s | w rad/s |",
            "|---|---|---|---|---|---|"]
    for title, result in runs.values():
        sel, cmd, lnps = result.selected, result.command, result.lnps
        status, strip = "-", "-"
        if sel is not None and sel.kind == "lnp" and lnps is not None and lnps.kind == "VG":
            i = sel.index
            status = str(lnps.status[i])
            if lnps.supported_rows.size > i and np.isfinite(lnps.supported_rows[i]):
                strip = f"{lnps.nav_score[i]:.1f} / {lnps.supported_rows[i]:.1f} ({lnps.supported_nav_rows[i]:.1f})"
        where = "none" if sel is None else (f"{sel.kind} a*={sel.azimuth:+.2f}" if sel.moves
                                            else sel.kind)
        rows.append(f"| {title} | {where} | {status} | {strip} | {cmd.v:.2f} | {cmd.w:+.2f} |")
    return "\n".join(rows)


def compare_table(results: dict[str, FrameResult]) -> str:
    """A markdown table, one column per mode (narrow enough for the panel): the selection, its status, the command
    and the wall time."""
    index = next(iter(results.values())).frame.index if results else 0
    shown = [mode for mode in MODES if mode in results]
    columns: dict[str, list[str]] = {}
    for mode in shown:
        result = results[mode]
        sel, cmd = result.selected, result.command
        status = "-"
        if sel is not None and sel.kind == "lnp" and result.lnps is not None and result.lnps.kind != "G":
            status = str(result.lnps.status[sel.index])
        where = "none" if sel is None else (f"{sel.kind} a\\*={sel.azimuth:+.2f}" if sel.moves
                                            else sel.kind)
        ran = "" if result.mode_used == mode else f" (ran {result.mode_used})"
        columns[mode] = [where + ran, status, f"{cmd.v:.2f}", f"{cmd.w:+.2f}", f"{result.total_ms:.0f}"]
    rows = [f"Modes compared on frame {index}:", "", "| | " + " | ".join(shown) + " |",
            "|---|" + "---|" * len(shown)]
    for k, label in enumerate(("selected", "status", "v (m/s)", "w (rad/s)", "ms")):
        rows.append(f"| {label} | " + " | ".join(columns[mode][k] for mode in shown) + " |")
    return "\n".join(rows)


class ComparePanel:
    """Toggle, table and the background runs of the three modes."""

    def __init__(self, gui: viser.GuiApi, session: Session, scene: WorkbenchScene, *,
                 on_error: Callable[[str], None]) -> None:
        self.session, self.scene = session, scene
        self.view = CompareView(scene.server.scene)
        self.toggle = gui.add_checkbox("Compare G / V / VG side by side", False,
                                       hint="Run this frame under the three modes (V-Nav left, G-Nav middle, VG-Nav "
                                            "right), or under two presets' VG-Nav, and show them next to each other.")
        self.what = gui.add_dropdown("Compare", tuple(WHAT.values()), initial_value=WHAT["modes"],
                                     hint="The three modes on the current config, or VG-Nav under two presets (each "
                                          "preset's procedure over the current config's tuned values).")
        names = preset_names()
        other = next((n for n in names if n != DEFAULT_PRESET), DEFAULT_PRESET)
        self.preset_a = gui.add_dropdown("Preset A (left)", names, initial_value=DEFAULT_PRESET, disabled=True)
        self.preset_b = gui.add_dropdown("Preset B (right)", names, initial_value=other, disabled=True)
        self.table = gui.add_markdown("", visible=False)     # shown with the comparison, like the view
        self._pipelines: dict[str, Pipeline] = {key: Pipeline() for key in (*MODES, "A", "B")}
        self.results: dict[str, FrameResult] = {}
        self.runs: dict[str, tuple[str, FrameResult]] = {}   # presets: {"A"/"B": (title, result)}
        self._worker = LatestWorker("vgnav-compare", on_error=lambda exc: on_error(f"compare: {failure_text(exc)}"))

        @self.toggle.on_update
        def _(event: viser.GuiEvent) -> None:
            on = self.toggle.value
            self.view.visible = self.table.visible = on
            self.scene.set_main_visible(not on)
            if on:
                self.table.content = "*Running the comparison...*"    # not a table of an earlier frame
                self.scene.aim_clients(back_m=18.0, up_m=34.0)      # frame all copies
                self.refresh()
            else:
                self.scene.aim_clients(back_m=11.0, up_m=12.0, side_m=-5.0)

        @self.what.on_update
        def _(event: viser.GuiEvent) -> None:
            presets = self.what.value == WHAT["presets"]
            self.preset_a.disabled = self.preset_b.disabled = not presets
            self.refresh()

        for dropdown in (self.preset_a, self.preset_b):
            dropdown.on_update(lambda event: self.refresh())

    def refresh(self) -> None:
        """Recompute the three modes for the session's current frame and config (newest request wins)."""
        if not self.toggle.value:
            return
        self._worker.submit(self._compare)

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Block until no comparison is pending (tests)."""
        return self._worker.wait_idle(timeout)

    def _compare(self) -> None:
        config, index = self.session.config, self.session.frame_index
        frame = self.session.frame(index)
        if self.what.value == WHAT["presets"]:
            runs = {}
            for key, name in (("A", self.preset_a.value), ("B", self.preset_b.value)):
                run_config = with_changes(apply_preset(config, name), {"planner.mode": "VG"})
                runs[key] = (f"preset {name}", self._pipelines[key].run(frame, run_config))
            self.runs, self.results = runs, {}
            self.view.draw_runs(runs)
            self.table.content = presets_table(runs)
            return
        results = {mode: self._pipelines[mode].run(frame, with_changes(config, {"planner.mode": mode}))
                   for mode in MODES}
        self.results, self.runs = results, {}
        self.view.draw(results)
        self.table.content = compare_table(results)

    def close(self) -> None:
        """Stop the thread."""
        self._worker.close()
