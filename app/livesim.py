"""Live simulation: `vgnav serve --sim paper_hsg` drives the grass-mud simulator from the browser.

The simulator's frames become a growing source of the session (`LiveSource`), so every frame runs through
the same pipeline, scene and panels as recorded data, with the session's current config: a GUI change
applies to the running robot at its next planning step. The driver (`LiveSim`) plans at sim.plan_rate_hz and
controls at sim.control_rate_hz in simulated time, as the closed-loop trials do, paced to wall time by the
speed factor (0 = as fast as the machine goes). Each planning period is one step of core/sim/loop.py's
ClosedLoop, the trials' own: the live robot stops at the goal, when stuck or at the time limit by the same
rules. Changes to sim.* settings apply on reset.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from core.config import Config
from core.errors import SourceError, VGNavError
from core.frame import Frame
from core.lnp import Selection
from core.sim.loop import ClosedLoop

from .scene.follow import CameraFollow
from .scene.world_layers import WorldLayer, world_legend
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
        self.loop = ClosedLoop(self.sim, self._plan, session.config)
        self.outcome = ""                  # how the run stopped, in words (the loop's outcome or an error)
        self.panel: SimPanel | None = None  # its controls, once attach_live_sim gave it a workbench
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
    def track(self) -> np.ndarray:
        """(N, 2) base positions x, y (m) since the start: the start, then every control period."""
        return self.loop.trajectory[:, 1:3]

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

    def reset(self, seed: int | Sequence[int] = 0) -> None:
        """Back to the start and goal with a new simulator seeded by `seed` (sim.* config changes take effect here).

        The seed is the simulator's (a trial's is (seed, index)); the first frame is the reset's own render.
        """
        self.pause()
        with self._lock:
            from core.sim import Simulator

            config, old = self.session.config, self.sim
            self.sim = Simulator(old.world, config, scenario=old.scenario, start=old.start, goal=old.goal,
                                 scene=old.scene if _same_mesh(old.config, config) else None)
            frame = self.sim.reset(seed)
            self.source.simulator = self.sim
            self.source.clear()
            index = self.source.append(frame)
            self.loop = ClosedLoop(self.sim, self._plan, config)
            self.outcome = ""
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
        """One step of the closed loop (plan on a new frame, drive a planning period); the simulated s advanced."""
        with self._lock:
            loop, config = self.loop, self.session.config
            ticks = loop.step(config).ticks if loop.outcome is None else 0
            if loop.outcome is not None:
                self.outcome = _ended(loop)
                self.pause()
        self._notify()
        return ticks * self.sim.dt

    def _plan(self, frame: Frame) -> Selection | None:
        """The session's selection for `frame` (appended to the live source), None when its run failed."""
        generation = self.session.select_frame(self.source.append(frame))
        update = self.session.wait(generation, timeout=120.0)
        result = update.result
        if update.error is None and result is not None and result.frame is frame:
            return result.selected
        return None

    def _notify(self) -> None:
        for listener in list(self._listeners):
            try:
                listener()
            except Exception:
                log.exception("live simulation listener failed")

    def status(self) -> str:
        """Markdown: simulated time, pose, distance to goal, mud / slope so far, outcome."""
        sim, loop = self.sim, self.loop
        state = "running" if self.running else "paused"
        return (f"**{state}** &middot; t = {sim.time:.1f} s &middot; pose ({sim.state.x:.2f}, {sim.state.y:.2f}) m, "
                f"yaw {sim.state.yaw:+.2f} rad\n\ngoal ({sim.goal[0]:.1f}, {sim.goal[1]:.1f}) at "
                f"{loop.goal_distance_m:.2f} m &middot; path {loop.path_m:.1f} m &middot; "
                f"entered mud: {'yes' if loop.mud else 'no'} &middot; high slope: {'yes' if loop.high_slope else 'no'}"
                + (f"\n\n{self.outcome}" if self.outcome else ""))


def _ended(loop: ClosedLoop) -> str:
    """The loop's outcome in words, with the simulated time it ended at."""
    p, t = loop.config.sim, loop.sim.time
    if loop.outcome == "goal":
        return f"goal reached after {t:.1f} s"
    if loop.outcome == "stuck":
        return f"stuck after {t:.1f} s (within {p.stuck_radius_m:g} m for {p.stuck_timeout_s:g} s)"
    return f"time limit {p.time_limit_s:g} s"


def _same_mesh(old: Config, new: Config) -> bool:
    """True when the terrain mesh settings did not change (the ray-casting scene can be reused)."""
    names = ("terrain_max_cell_m", "terrain_min_cell_m", "terrain_slope_tol_deg", "raycast_threads")
    return all(getattr(old.sim, n) == getattr(new.sim, n) for n in names)


class SimPanel:
    """Start / pause / step / reset, speed, status, and the sim.* settings."""

    def __init__(self, gui: viser.GuiApi, live: LiveSim, add_param, *, follow: CameraFollow, legend: str) -> None:
        self.live = live
        self.buttons = gui.add_button_group("Simulation", ("start", "pause", "step", "reset"))
        self.speed = gui.add_slider("Speed (x real time, 0 = max)", 0.0, 8.0, 0.5, 1.0,
                                    hint="Simulated seconds per wall second; 0 runs as fast as the machine can.")
        self.follow = gui.add_checkbox("Camera follows the robot", True,
                                       hint="Move the view with the robot (your angle and distance are kept).")
        self.info = gui.add_markdown(live.status())
        self.legend = gui.add_html(legend)
        self.follow.on_update(lambda _: setattr(follow, "enabled", bool(self.follow.value)))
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
    world = source.simulator.world
    world_layer = WorldLayer(server.scene, world, high_slope_deg=session.config.sim.high_slope_deg)
    world_layer.show_start(*source.simulator.start[:2])
    workbench.scene.grid.visible = False
    workbench.scene.set_world(world, high_slope_deg=session.config.sim.high_slope_deg)
    workbench.redraw()                 # the line to the selected LNP shows the world's truth along it
    follow = CameraFollow(lambda: [server.initial_camera, *(c.camera for c in server.get_clients().values())])
    with panels.tabs.add_tab("Simulation"):
        panel = SimPanel(server.gui, live, panels.params.add, follow=follow,
                         legend=world_legend(session.config.sim.high_slope_deg))
    live.panel = panel
    panels.params.sync(session.config)

    def robot_at(xy: np.ndarray) -> np.ndarray:
        return np.array([xy[0], xy[1], float(world.height(xy[0], xy[1]))])

    follow.reset(robot_at(live.track[-1]))

    def stepped() -> None:
        track = np.asarray(live.track)
        world_layer.show_trajectory(track)
        if len(track) == 1:
            follow.reset(robot_at(track[-1]))   # a reset: the robot is back at its start, the cameras stay
        else:
            follow.moved(robot_at(track[-1]))
        panel.info.content = live.status()

    live.on_step(stepped)
    workbench.on_close(live.close)
    return live
