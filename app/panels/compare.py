"""The compare panel: run the current frame and config under G-Nav, V-Nav and VG-Nav (one cached pipeline per
mode, on a thread of its own) and show the three side by side, with a table of what each chose."""

from __future__ import annotations

from collections.abc import Callable

import viser

from core.config import with_changes
from core.pipeline import Pipeline
from core.result import FrameResult

from ..latest import LatestWorker, failure_text
from ..scene import WorkbenchScene
from ..scene.compare import MODES, CompareView
from ..session import Session


def compare_table(results: dict[str, FrameResult]) -> str:
    """A markdown table: per mode the selection, its status, the command and the wall time."""
    index = next(iter(results.values())).frame.index if results else 0
    rows = [f"Modes compared on frame {index}:", "", "| mode | selected | status | v (m/s) | w (rad/s) | ms |",
            "|---|---|---|---|---|---|"]
    for mode in MODES:
        result = results.get(mode)
        if result is None:
            continue
        sel, cmd = result.selected, result.command
        status = "-"
        if sel is not None and sel.kind == "lnp" and result.lnps is not None and result.lnps.kind != "G":
            status = str(result.lnps.status[sel.index])
        where = "none" if sel is None else (f"{sel.kind} a*={sel.azimuth:+.2f}" if sel.kind in ("lnp", "goal")
                                            else sel.kind)
        ran = mode if result.mode_used == mode else f"{mode} (ran {result.mode_used})"
        rows.append(f"| {ran} | {where} | {status} | {cmd.v:.2f} | {cmd.w:+.2f} | {result.total_ms:.0f} |")
    return "\n".join(rows)


class ComparePanel:
    """Toggle, table and the background runs of the three modes."""

    def __init__(self, gui: viser.GuiApi, session: Session, scene: WorkbenchScene, *,
                 on_error: Callable[[str], None]) -> None:
        self.session, self.scene = session, scene
        self.view = CompareView(scene.server.scene)
        self.toggle = gui.add_checkbox("Compare G / V / VG side by side", False,
                                       hint="Run this frame under the three modes and show them next to each other "
                                            "(V-Nav left, G-Nav middle, VG-Nav right).")
        self.table = gui.add_markdown("", visible=False)     # shown with the comparison, like the view
        self._pipelines = {mode: Pipeline() for mode in MODES}
        self.results: dict[str, FrameResult] = {}
        self._worker = LatestWorker("vgnav-compare", on_error=lambda exc: on_error(f"compare: {failure_text(exc)}"))

        @self.toggle.on_update
        def _(event: viser.GuiEvent) -> None:
            on = self.toggle.value
            self.view.visible = self.table.visible = on
            self.scene.set_main_visible(not on)
            if on:
                self.table.content = "*Running the three modes...*"    # not a table of an earlier frame
                self.scene.aim_clients(back_m=18.0, up_m=34.0)      # frame all three copies
                self.refresh()
            else:
                self.scene.aim_clients(back_m=11.0, up_m=12.0, side_m=-5.0)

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
        results = {mode: self._pipelines[mode].run(frame, with_changes(config, {"planner.mode": mode}))
                   for mode in MODES}
        self.results = results
        self.view.draw(results)
        self.table.content = compare_table(results)

    def close(self) -> None:
        """Stop the thread."""
        self._worker.close()
