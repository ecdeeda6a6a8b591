"""Replay one trial of a study's configuration: the same scenario, start, goal, world and seed, the configuration's
values over the study's base config, run again with core.sim.run_trial in a background thread; its path is drawn
in the 3D scene under /tune/replay (the world's terrain, mud and trunks with it) and its outcome is shown beside
the one the study measured.

The trial runs on its own simulator rather than the workbench's live one: the live loop plans through the session
(with the user's config, not the configuration's) and renders the camera in every mode, so it would not drive the
trajectory the study measured; a workbench on recorded data has no simulator to attach one to without replacing
its source.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import viser

from core.errors import VGNavError
from core.sim.trials import TrialResult, TrialSpec, run_trial
from core.sim.world import World
from core.tune import StudyDefinition, error_text

from ..scene.world_layers import WorldLayer, world_legend
from .tune_view import replay_text, trial_label

log = logging.getLogger(__name__)

ROOT = "/tune/replay"
NO_TRIALS = "(start a study first)"


class ReplayPanel:
    """The trial picker, Replay button, scene toggle and outcome line of the Tune tab's replay."""

    def __init__(self, gui: viser.GuiApi, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.trial = gui.add_dropdown("Trial", (NO_TRIALS,), hint="A trial of the configuration: scenario, seed.")
        self.button = gui.add_button("Replay", disabled=True, hint="Run this trial of the picked configuration again "
                                                                   "and draw its path in the 3D scene.")
        self.shown = gui.add_checkbox("Show replay", True, hint="Show the replayed path and its world in the scene.")
        self.text = gui.add_markdown("")
        self.legend = gui.add_html("", visible=False)   # the replayed world's colours, once one is drawn
        self.result: TrialResult | None = None          # the last replay's
        self.thread: threading.Thread | None = None
        self._busy = False                              # a replay runs
        self._lock = threading.Lock()                   # one replay at a time, whichever click comes first
        self._picked = False                            # a configuration is picked
        self.layer: WorldLayer | None = None            # the replayed world and path in the scene
        self._study: tuple[StudyDefinition, World] | None = None
        self._specs: dict[str, TrialSpec] = {}          # trial label: spec
        self.shown.on_update(lambda _: self._show())

    def offer(self, definition: StudyDefinition, world: World) -> None:
        """Offer the trials of `definition`'s configurations on `world` (a study started)."""
        self._study = definition, world
        self._specs = {trial_label(spec): spec for spec in definition.trials(world)}
        self.trial.options = tuple(self._specs)
        self.trial.value = next(iter(self._specs))

    def enable(self, picked: bool) -> None:
        """Offer Replay when a configuration is `picked` (and a study offered its trials, and no replay runs)."""
        self._picked = picked
        self.button.disabled = not picked or self._study is None or self._busy

    def running(self) -> bool:
        """Whether a replay runs."""
        return self._busy

    def spec(self) -> TrialSpec | None:
        """The trial picked now."""
        return self._specs.get(self.trial.value)

    def replay(self, number: int, params: dict[str, Any], measured: list[dict[str, Any]]) -> threading.Thread | None:
        """Replay the picked trial of configuration `number` (its searched `params`; `measured`: the outcomes the
        study keeps of its trials) in a background thread; None when none is offered or one runs."""
        spec = self.spec()
        with self._lock:
            if self._study is None or spec is None or self._busy:
                return None
            self._busy, self.button.disabled = True, True
        definition, world = self._study
        index = list(self._specs.values()).index(spec)
        label = trial_label(spec)
        self.text.content = f"*Replaying #{number}, {label}...*"
        self.thread = threading.Thread(
            target=self._work, name="vgnav-tune-replay", daemon=True,
            args=(number, label, spec, world, definition, params, measured[index] if index < len(measured) else None))
        self.thread.start()
        return self.thread

    def _work(self, number: int, label: str, spec: TrialSpec, world: World, definition: StudyDefinition,
              params: dict[str, Any], measured: dict[str, Any] | None) -> None:
        try:
            config = definition.config_of(params)
            result = run_trial(spec, world, config)
            self._draw(world, result, config.sim.high_slope_deg)
            self.result = result
            self.text.content = replay_text(number, label, result, measured)
        except VGNavError as exc:
            self.text.content = f"**Replay failed:** {exc}"
        except Exception as exc:         # a simulator failure must not take the server down
            log.exception("tune replay failed")
            self.text.content = f"**Replay failed:** internal error: {error_text(exc)}"
        finally:
            self._busy = False
            self.enable(self._picked)

    def _draw(self, world: World, result: TrialResult, high_slope_deg: float) -> None:
        if self.layer is None or self.layer.world is not world:
            self.layer = WorldLayer(self.scene, world, high_slope_deg=high_slope_deg, root=ROOT)
            self.legend.content = world_legend(high_slope_deg)
        self.layer.show_start(*result.start[:2])
        self.layer.show_trajectory(result.trajectory[:, 1:3])
        self._show()

    def _show(self) -> None:
        if self.layer is not None:
            self.layer.node.visible = self.legend.visible = bool(self.shown.value)
