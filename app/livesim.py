"""Live simulation: `vgnav serve --sim paper_hsg` drives the grass-mud simulator from the browser.

The simulator's frames become a growing source of the session (`LiveSource`), so every frame runs through
the same pipeline, scene and panels as recorded data, with the session's current config: a GUI change
applies to the running robot at its next planning step. The driver (`LiveSim`) plans at sim.plan_rate_hz and
controls at sim.control_rate_hz in simulated time, as the closed-loop trials do, paced to wall time by the
speed factor (0 = as fast as the machine goes). Changes to sim.* settings apply on reset.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import viser

from core.config import Config
from core.errors import SourceError, VGNavError
from core.frame import Frame
from core.lnp import Selection

from .scene.world_layers import WorldLayer
from .session import Session

log = logging.getLogger(__name__)

KEEP_FRAMES = 120   # the live source keeps the latest frames; older indices are dropped


class LiveSource:
    """The simulator's frames so far, as a session source (the last KEEP_FRAMES stay loadable)."""

    def __init__(self, simulator) -> None:
        self.simulator = simulator
        self._frames: deque[Frame] = deque(maxlen=KEEP_FRAMES)
        self._offset = 0
        self._lock = threading.Lock()
        self.append(simulator.observe())

    @classmethod
    def start(cls, scenario: str, config: Config | None = None) -> LiveSource:
        """A source over a new simulator of the shipped world in `scenario` (e.g. paper_hsg)."""
        from core.sim import Simulator

        return cls(Simulator(config=config or Config(), scenario=scenario))

    def append(self, frame: Frame) -> int:
        """Add a frame; returns its index."""
        with self._lock:
            if len(self._frames) == self._frames.maxlen:
                self._offset += 1
            self._frames.append(frame)
            return self._offset + len(self._frames) - 1

    def clear(self) -> None:
        """Forget every frame (after a reset) but keep the index counting up."""
        with self._lock:
            self._offset += len(self._frames)
            self._frames.clear()

    def __len__(self) -> int:
        with self._lock:
            return self._offset + len(self._frames)

    def __getitem__(self, index: int) -> Frame:
        with self._lock:
            position = index - self._offset
            if not 0 <= position < len(self._frames):
                raise SourceError(f"live frame {index} is no longer kept (the last {len(self._frames)} are)",
                                  frame=index)
            return self._frames[position]

    def describe(self) -> dict[str, Any]:
        """Kind, scenario, frames so far."""
        sim = self.simulator
        return {"kind": "live-sim", "world": sim.world.spec.name, "scenario": sim.scenario, "frames": len(self)}


class LiveSim:
    """Runs the closed loop in a thread: observe, plan through the session, track the selection, advance."""

    def __init__(self, session: Session, source: LiveSource) -> None:
        self.session, self.source = session, source
        self.sim = source.simulator
        self.speed = 1.0
        self.track: list[tuple[float, float]] = [(self.sim.state.x, self.sim.state.y)]
        self.outcome = ""
        self._target: Selection | None = None
        self._run = threading.Event()
        self._stop = False
        self._lock = threading.Lock()
        self._listeners: list = []
        self._thread = threading.Thread(target=self._loop, name="vgnav-livesim", daemon=True)
        self._thread.start()

    def on_step(self, listener) -> None:
        """Call `listener()` after every planning step (from the driver thread)."""
        self._listeners.append(listener)

    @property
    def running(self) -> bool:
        """True while the loop runs on its own."""
        return self._run.is_set()

    def start(self) -> None:
        """Run continuously."""
        self.outcome = ""
        self._run.set()

    def pause(self) -> None:
        """Stop after the current step."""
        self._run.clear()

    def step(self) -> None:
        """One planning period (plan, then drive until the next plan), when paused."""
        if not self.running:
            threading.Thread(target=self._step_guarded, name="vgnav-livesim-step", daemon=True).start()

    def reset(self, seed: int = 0) -> None:
        """Back to the start with a new simulator state (sim.* config changes take effect here)."""
        self.pause()
        with self._lock:
            from core.sim import Simulator

            config = self.session.config
            self.sim = Simulator(self.sim.world, config, scenario=self.sim.scenario, scene=self.sim.scene
                                 if _same_mesh(self.sim.config, config) else None)
            self.source.simulator = self.sim
            self.source.clear()
            index = self.source.append(self.sim.observe())
            self.track = [(self.sim.state.x, self.sim.state.y)]
            self._target, self.outcome = None, ""
        self.session.set_source(self.source, name=self.session.source_name, frame_index=index)
        self._notify()

    def close(self) -> None:
        """Stop the thread."""
        self._stop = True
        self._run.set()
        self._thread.join(timeout=5)

    # ------------------------------------------------------------------ loop
    def _loop(self) -> None:
        while not self._stop:
            self._run.wait()
            if self._stop:
                return
            started = time.monotonic()
            simulated = self._step_guarded()
            if self.speed > 0 and simulated > 0:
                left = simulated / self.speed - (time.monotonic() - started)
                if left > 0:
                    time.sleep(left)

    def _step_guarded(self) -> float:
        try:
            return self._step()
        except VGNavError as exc:
            self.outcome = f"stopped: {exc}"
        except Exception as exc:   # a simulator failure must not take the server down
            log.exception("live simulation step failed")
            self.outcome = f"stopped: internal error: {type(exc).__name__}: {exc}"
        self.pause()
        self._notify()
        return 0.0

    def _step(self) -> float:
        """Plan on a new frame and drive one planning period; returns the simulated seconds advanced."""
        from core.sim.trials import track

        with self._lock:
            sim, config = self.sim, self.session.config
            frame = sim.observe()
            generation = self.session.select_frame(self.source.append(frame))
            update = self.session.wait(generation, timeout=120.0)
            result = update.result
            if update.error is None and result is not None and result.frame is frame:
                selected = result.selected
                if selected is not None and selected.kind in ("lnp", "goal"):
                    self._target = selected
                elif selected is not None and selected.kind == "reached":
                    self._target = None
            ticks = max(1, round(config.sim.control_rate_hz / config.sim.plan_rate_hz))
            for _ in range(ticks):
                sim.advance(track(sim, self._target, config))
                self.track.append((sim.state.x, sim.state.y))
            self._check_end(config)
        self._notify()
        return ticks * sim.dt

    def _check_end(self, config: Config) -> None:
        sim = self.sim
        goal_distance = math.dist(self.track[-1], sim.goal)
        if goal_distance <= config.planner.goal_tolerance_m:
            self.outcome = f"goal reached after {sim.time:.1f} s"
            self.pause()
        elif sim.time >= config.sim.time_limit_s:
            self.outcome = f"time limit {config.sim.time_limit_s:g} s"
            self.pause()

    def _notify(self) -> None:
        for listener in list(self._listeners):
            try:
                listener()
            except Exception:
                log.exception("live simulation listener failed")

    def status(self) -> str:
        """Markdown: simulated time, pose, distance to goal, mud / slope so far, outcome."""
        sim, world = self.sim, self.sim.world
        xy = np.asarray(self.track)
        mud = bool(world.in_mud(xy[:, 0], xy[:, 1]).any())
        steep = bool((world.slope_deg(xy[:, 0], xy[:, 1]) > self.session.config.sim.high_slope_deg).any())
        path = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
        state = "running" if self.running else "paused"
        return (f"**{state}** &middot; t = {sim.time:.1f} s &middot; pose ({sim.state.x:.2f}, {sim.state.y:.2f}) m, "
                f"yaw {sim.state.yaw:+.2f} rad\n\ngoal ({sim.goal[0]:.1f}, {sim.goal[1]:.1f}) at "
                f"{math.dist(self.track[-1], sim.goal):.2f} m &middot; path {path:.1f} m &middot; "
                f"entered mud: {'yes' if mud else 'no'} &middot; high slope: {'yes' if steep else 'no'}"
                + (f"\n\n{self.outcome}" if self.outcome else ""))


def _same_mesh(old: Config, new: Config) -> bool:
    """True when the terrain mesh settings did not change (the ray-casting scene can be reused)."""
    names = ("terrain_max_cell_m", "terrain_min_cell_m", "terrain_slope_tol_deg", "raycast_threads")
    return all(getattr(old.sim, n) == getattr(new.sim, n) for n in names)


class SimPanel:
    """Start / pause / step / reset, speed, status, and the sim.* settings."""

    def __init__(self, gui: viser.GuiApi, live: LiveSim, add_param) -> None:
        self.live = live
        self.buttons = gui.add_button_group("Simulation", ("start", "pause", "step", "reset"))
        self.speed = gui.add_slider("Speed (x real time, 0 = max)", 0.0, 8.0, 0.5, 1.0,
                                    hint="Simulated seconds per wall second; 0 runs as fast as the machine can.")
        self.info = gui.add_markdown(live.status())
        with gui.add_folder("Simulator settings (apply on reset)", expand_by_default=False):
            from core.config import iter_params

            for spec in iter_params(live.session.config):
                if spec.path.startswith("sim."):
                    add_param(spec.path)

        @self.buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = self.buttons.value
            if choice == "start":
                live.start()
            elif choice == "pause":
                live.pause()
            elif choice == "step":
                live.step()
            else:
                threading.Thread(target=live.reset, name="vgnav-livesim-reset", daemon=True).start()
            self.info.content = live.status()

        @self.speed.on_update
        def _(event: viser.GuiEvent) -> None:
            live.speed = float(self.speed.value)


def attach_live_sim(workbench, scenario: str) -> LiveSim:
    """Give a workbench over a LiveSource its simulator controls, world layer and trajectory."""
    session = workbench.session
    source = session.source
    if not isinstance(source, LiveSource):
        raise SourceError(f"--sim {scenario}: the session's source is not the live simulator")
    live = LiveSim(session, source)
    server, panels = workbench.server, workbench.panels
    world_layer = WorldLayer(server.scene, source.simulator.world, high_slope_deg=session.config.sim.high_slope_deg)
    world_layer.show_start(*source.simulator.start[:2])
    workbench.scene.grid.visible = False
    with panels.tabs.add_tab("Simulation"):
        panel = SimPanel(server.gui, live, panels.params.add)
    panels.params.sync(session.config)

    def stepped() -> None:
        world_layer.show_trajectory(np.asarray(live.track))
        panel.info.content = live.status()

    live.on_step(stepped)
    workbench.on_close(live.close)
    return live
