"""The status line (up to date / computing / error badge, frame, mode, selection, command), the error box, the
stage-timing readout and the per-run timing chart."""

from __future__ import annotations

import html
import threading
from collections import deque

import numpy as np
import viser
import viser.uplot as uplot

from core.pipeline import STAGES
from core.result import FrameResult

from ..latency import LatencyMeter

BADGE = {"ok": ("#2f9e44", "up to date"), "computing": ("#e8590c", "computing..."),
         "error": ("#c92a2a", "error: last good result shown")}
CHART_RUNS = 120
CHART_STAGES = ("g_sgp", "g_predict", "n_sgp", "d_sgp", "plan")


class StatusPanel:
    """Badge and summary of the shown result; errors; per-stage timings and their history."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._lock = threading.Lock()
        self.status = gui.add_html(self._status_html("computing", None, 0, ""))
        self.latency_line = gui.add_html('<div data-testid="latency" style="font-size:0.7em;color:#777">'
                                         'input to scene: no change yet</div>')
        self.error = gui.add_html("", visible=False)
        self._state = "computing"
        self._result: FrameResult | None = None
        self._generation = 0
        self._history: deque[tuple[float, ...]] = deque(maxlen=CHART_RUNS)
        self._runs = 0
        self._error_text = ""

    def build_timing(self, gui: viser.GuiApi) -> None:
        """The stage-timing readout and the chart, in the current container."""
        self.timing = gui.add_html("<i>no run yet</i>")
        empty = tuple(np.zeros(1) for _ in range(len(CHART_STAGES) + 2))
        colors = ("#222222", "#1c7ed6", "#37b24d", "#f08c00", "#ae3ec9", "#e03131")
        series = (uplot.Series(label="run"),
                  uplot.Series(label="total", stroke=colors[0], width=2),
                  *(uplot.Series(label=name, stroke=colors[i + 1], width=1) for i, name in enumerate(CHART_STAGES)))
        self.chart = gui.add_uplot(empty, series, title="Stage times per run (ms)", aspect=1.6,
                                   scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                                   legend=uplot.Legend(show=True))

    # ---------------------------------------------------------------- status
    def pending(self, generation: int) -> None:
        """A change was scheduled: show the badge as computing (not for a generation already shown: a change to an
        equal config, e.g. loading the preset in force, schedules no run)."""
        with self._lock:
            if self._result is not None and generation <= self._generation:
                return
            self._state = "computing"
            self._render(generation)

    def shown(self, result: FrameResult, generation: int, newest: int, error: str | None) -> None:
        """A run finished: `result` is the good result shown, `error` why this generation failed (or None)."""
        with self._lock:
            self._result, self._generation = result, generation
            self._state = "error" if error else ("ok" if generation >= newest else "computing")
            if error:
                self.show_error(f"Engine: {error}")
            elif self._error_text.startswith("Engine:"):
                self.show_error("")
            self._render(generation)

    def input_applied(self) -> None:
        """A later user change went through: an error box about an earlier input is stale now (an engine error
        stays until a result replaces it)."""
        with self._lock:
            if self._error_text and not self._error_text.startswith("Engine:"):
                self.show_error("")

    def show_error(self, text: str) -> None:
        """Show (or with '' clear) the error box."""
        self._error_text = text
        if text:
            self.error.content = (f'<div data-testid="error" style="color:#c92a2a;font-size:0.8em;'
                                  f'border:1px solid #c92a2a;border-radius:4px;padding:4px">'
                                  f'{html.escape(text)}</div>')
        self.error.visible = bool(text)

    def _render(self, generation: int) -> None:
        self.status.content = self._status_html(self._state, self._result, generation, self._error_text)

    @staticmethod
    def _status_html(state: str, result: FrameResult | None, generation: int, error: str) -> str:
        color, text = BADGE[state]
        attrs = {"data-testid": "status", "data-state": state, "data-generation": str(generation)}
        lines = []
        if result is not None:
            sel, cmd, frame = result.selected, result.command, result.frame
            attrs["data-frame"] = str(frame.index)
            attrs["data-mode"] = result.mode_used
            attrs["data-k-nav"] = f"{result.config.planner.k_nav:.4f}"
            if sel is not None:
                attrs["data-selected-kind"] = sel.kind
                attrs["data-selected-azimuth"] = f"{sel.azimuth:.4f}"
                if sel.kind == "lnp" and result.lnps is not None and sel.index is not None:
                    attrs["data-selected-status"] = str(result.lnps.status[sel.index])
            attrs["data-elbo"] = f"{result.g_gp.elbo:.3f}"
            attrs["data-engine-ms"] = f"{result.total_ms:.1f}"
            mode = result.mode_used + ("" if result.mode_used == result.mode else f" (asked {result.mode})")
            where = f"{sel.kind} a*={sel.azimuth:+.2f} rad" if sel is not None else "none"
            lines.append(f"frame {frame.index} &middot; {mode}-Nav &middot; {where}")
            lines.append(f"v {cmd.v:.2f} m/s &middot; w {cmd.w:+.2f} rad/s &middot; {result.total_ms:.0f} ms")
            for warning in result.warnings:
                lines.append(f'<span style="color:#e8590c">{html.escape(warning)}</span>')
        attr_text = " ".join(f'{k}="{html.escape(v)}"' for k, v in attrs.items())
        body = "<br>".join(lines)
        return (f'<div {attr_text} style="font-size:0.8em;line-height:1.35">'
                f'<span style="background:{color};color:white;border-radius:3px;padding:1px 6px;font-weight:600">'
                f'{text}</span> <span style="color:#888">gen {generation}</span><br>{body}</div>')

    # ---------------------------------------------------------------- timing
    def latency(self, meter: LatencyMeter) -> None:
        """Show the last input-to-scene latency and the medians per kind of change."""
        if meter.last is None:
            return
        kind, ms = meter.last
        medians = " &middot; ".join(f"{k} {m:.0f} ms (n={n})" for k, (m, n) in sorted(meter.medians().items()))
        data = " ".join(f'data-median-{k.replace(" ", "-").lower()}="{m:.2f}"' for k, (m, _) in meter.medians().items())
        count = sum(n for _, n in meter.medians().values())
        generation, stamp, drawn = meter.last_stamps or (0, 0.0, 0.0)
        # the stamps (perf_counter s) let a browser test place the server's part on its own clock
        self.latency_line.content = (f'<div data-testid="latency" data-count="{count}" data-last-kind="{kind}" '
                                     f'data-last-ms="{ms:.2f}" data-last-generation="{generation}" '
                                     f'data-last-in-s="{stamp:.6f}" data-last-out-s="{drawn:.6f}" '
                                     f'{data} style="font-size:0.7em;color:#555">input to scene (server side): last '
                                     f'<b>{ms:.0f} ms</b> ({kind}); medians: {medians}</div>')

    def timings(self, result: FrameResult) -> None:
        """Update the stage readout (ms; cached stages greyed) and append the run to the chart."""
        rows = []
        for stage in STAGES:
            if stage not in result.timings:
                continue
            ms, fresh = result.timings[stage], result.recomputed.get(stage, False)
            style = "" if fresh else "color:#aaa"
            rows.append(f'<tr style="{style}"><td>{stage}</td><td style="text-align:right">'
                        f'{ms:.1f}</td><td>{"run" if fresh else "cached"}</td></tr>')
        self.timing.content = (f'<table data-testid="timings" style="font-size:0.75em;width:100%">'
                               f'<tr><th align="left">stage</th><th align="right">ms</th><th></th></tr>'
                               f'{"".join(rows)}<tr><td><b>total</b></td><td style="text-align:right">'
                               f'<b>{result.total_ms:.1f}</b></td><td></td></tr></table>')
        self._runs += 1
        self._history.append((float(self._runs), result.total_ms,
                              *(result.timings.get(s, 0.0) for s in CHART_STAGES)))
        columns = np.array(self._history, dtype=np.float64).T
        self.chart.data = tuple(columns)
