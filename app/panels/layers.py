"""Layer toggles with their colour-scale legends, the surface projection, and where a clicked LNP's numbers show."""

from __future__ import annotations

import viser

from core.modes import MODES, mode_named
from core.result import FrameResult

from ..scene import WorkbenchScene

PROJECTIONS = {"sphere": "on spheres (3D, reference view)", "unrolled": "unrolled (a, b) planes",
               "reconstructed": "reconstructed in 3D range"}


class LayersPanel:
    """One checkbox and one legend per layer; unavailable layers are disabled and say why."""

    def __init__(self, gui: viser.GuiApi, scene: WorkbenchScene) -> None:
        self.scene = scene
        self.projection = gui.add_dropdown("Surfaces drawn", tuple(PROJECTIONS.values()),
                                           initial_value=PROJECTIONS["sphere"],
                                           hint="Where S_g, S_mu_g, S_sigma_g and the N-SGP grid are drawn: on "
                                                "spheres at the display radii, as flat (a, b) sheets ahead of the "
                                                "robot, or at their predicted range.")
        self.toggles: dict[str, viser.GuiCheckboxHandle] = {}
        self.legends: dict[str, viser.GuiHtmlHandle] = {}
        self._titles: dict[str, str] = {}
        self._legend_text: dict[str, str] = {}
        for key, layer in scene.layers.items():
            self._titles[key] = layer.title
            toggle = gui.add_checkbox(layer.title, layer.visible, hint=f"Show or hide {layer.path}.")
            self.toggles[key] = toggle
            self.legends[key] = gui.add_html("", visible=layer.visible)
            toggle.on_update(lambda event, key=key: self._toggled(key))
        gui.add_markdown("*Click an LNP in the scene: its numbers show above the tabs.*")
        self._mode: str | None = None

        @self.projection.on_update
        def _(event: viser.GuiEvent) -> None:
            name = next(k for k, v in PROJECTIONS.items() if v == self.projection.value)
            self.scene.view.projection = name
            self.scene.redraw()

    def _toggled(self, key: str) -> None:
        visible = self.toggles[key].value
        self.scene.set_visible(key, visible)
        self.legends[key].visible = visible and bool(self._legend_text.get(key))

    def set_visible(self, key: str, visible: bool) -> None:
        """Show or hide a layer and its toggle's state (used by the tour and the compare view)."""
        self.toggles[key].value = visible
        self._toggled(key)

    def visibility(self) -> dict[str, bool]:
        """Which layers are shown now."""
        return {key: toggle.value for key, toggle in self.toggles.items()}

    def show(self, result: FrameResult, sent: list[str] | None = None) -> None:
        """Update availability, and the legends of the layers re-sent (`sent`; None: all)."""
        if result.mode_used != self._mode:      # show the LNP layer of the mode that ran
            self._mode = result.mode_used
            shown = mode_named(result.mode_used).lnps
            for mode in MODES.values():
                self.set_visible(mode.lnps, mode.lnps == shown)
        for key, layer in self.scene.layers.items():
            reason = layer.unavailable(result)
            toggle = self.toggles[key]
            label = self._titles[key] if reason is None else f"{self._titles[key]} ({reason})"
            if toggle.label != label:
                toggle.label = label
                sent = None if sent is None else [*sent, key]
            if toggle.disabled != (reason is not None):
                toggle.disabled = reason is not None
            if sent is not None and key not in sent and key in self._legend_text:
                continue
            text = "" if reason is not None else layer.legend(result)
            if text != self._legend_text.get(key):
                self._legend_text[key] = text
                self.legends[key].content = text
            visible = bool(text) and toggle.value
            if self.legends[key].visible != visible:
                self.legends[key].visible = visible
