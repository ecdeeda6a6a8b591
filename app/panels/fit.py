"""The 'fit hyperparameters (ELBO)' button: runs the G-SGP's ELBO maximisation off the GUI threads with a
progress bar that can be cancelled, then applies the fitted kernel as one undoable change."""

from __future__ import annotations

import html
import threading
from collections.abc import Callable

import viser

from core.result import FrameResult

from ..latest import LatestWorker, failure_text
from ..session import Session


class FitPanel:
    """Button, cancel, progress bar and the ELBO readout."""

    def __init__(self, gui: viser.GuiApi, session: Session, *, on_error: Callable[[str], None]) -> None:
        self.session, self._on_error = session, on_error
        self.button = gui.add_button("Fit G-SGP hyperparameters (ELBO)", icon=viser.Icon.CHART_LINE,
                                     hint="Maximise the collapsed ELBO over the G kernel (geometry.fit settings) on "
                                          "this frame, then use the fitted values.")
        self.cancel = gui.add_button("Cancel fit", icon=viser.Icon.X, color="red", visible=False)
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self._cancelled = threading.Event()
        self._worker = LatestWorker("vgnav-fit", on_error=lambda exc: on_error(f"fit: {failure_text(exc)}"))
        self._last: tuple[float, float, bool] | None = None   # (before, after, cancelled) of the last fit
        self.readout = gui.add_html(self._readout(None, None))

        @self.button.on_click
        def _(event: viser.GuiEvent) -> None:
            self.start()

        @self.cancel.on_click
        def _(event: viser.GuiEvent) -> None:
            self._cancelled.set()

    @property
    def running(self) -> bool:
        """True while a fit runs."""
        return self._worker.busy

    def start(self) -> None:
        """Start a fit (ignored while one runs)."""
        if self.running:
            return
        self._cancelled.clear()
        self.button.disabled, self.cancel.visible, self.progress.visible = True, True, True
        self.progress.value = 0.0
        self._worker.submit(self._run)

    def _run(self) -> None:
        iterations = self.session.config.geometry.fit.iterations

        def step(iteration: int, elbo: float) -> bool:
            self.progress.value = min(100.0, 100.0 * iteration / iterations)
            self.readout.content = self._readout(None, f"iteration {iteration} of {iterations}: ELBO {elbo:.1f}")
            return not self._cancelled.is_set()

        try:           # a failure goes to the worker's on_error
            report = self.session.fit_g_hyperparameters(callback=step)
            self._last = (report.elbo_before, report.elbo_after, report.cancelled)
        finally:
            self.button.disabled, self.cancel.visible, self.progress.visible = False, False, False
            self.readout.content = self._readout(self.session.result, None)
        notes = "; ".join(report.notes)
        if notes:
            self._on_error(f"fit: {notes}")

    def close(self) -> None:
        """Stop the fit thread (a running fit is cancelled first)."""
        self._cancelled.set()
        self._worker.close()

    def show(self, result: FrameResult) -> None:
        """Show the current G-SGP ELBO (and the last fit's outcome)."""
        if not self.running:
            self.readout.content = self._readout(result, None)

    def _readout(self, result: FrameResult | None, progress: str | None) -> str:
        parts = []
        attrs = ""
        if result is not None:
            gp = result.g_gp
            attrs = f' data-elbo="{gp.elbo:.3f}"'
            hyper = gp.hyperparameters
            ls = hyper.get("lengthscales", ())
            parts.append(f"G-SGP ELBO <b>{gp.elbo:.1f}</b> nats (n = {gp.num_data:,}, M = {gp.num_inducing})")
            if ls:
                parts.append(f"l = ({ls[0]:.3f}, {ls[1]:.3f}) rad, s2 = {hyper['variance']:.3f}, "
                             f"alpha = {hyper['alpha']:.2f}, white = {hyper['white_variance']:.4f}")
        if self._last is not None:
            before, after, cancelled = self._last
            parts.append("last fit cancelled: nothing applied" if cancelled else
                         f"last fit: {before:.1f} &rarr; {after:.1f} nats")
        if progress:
            parts.append(html.escape(progress))
        return f'<div data-testid="fit"{attrs} style="font-size:0.75em">{"<br>".join(parts)}</div>'
