"""Live simulation: frames become the session's source, the robot drives on the session's config (a GUI change
applies at the next planning step), the trajectory is drawn, reset restarts; it steps the trials' closed loop,
so it stops at the goal or stuck as a trial does, on the same trajectory for the same seed, start and goal."""

from __future__ import annotations

import numpy as np
import pytest
from sim_worlds import FLAT_START, flat_world, quick_config, ring
from waiting import until

from app.livesim import LiveSim, LiveSource, attach_live_sim
from app.session import Session
from app.workbench import start_workbench
from core.sim.simulator import Simulator
from core.sim.trials import run_trial, trial_specs

pytestmark = pytest.mark.slow


@pytest.fixture
def paper_hsg_live(tmp_path):
    """(live source, session, workbench handle, live sim) of `vgnav serve --sim paper_hsg`, stopped after the test."""
    source = LiveSource.start("paper_hsg")
    session = Session(source, source_name="sim:paper_hsg", state_dir=tmp_path)
    handle = start_workbench(session, port=0)
    try:
        session.wait(timeout=300)
        yield source, session, handle, attach_live_sim(handle.workbench, "paper_hsg")
    finally:
        handle.stop()
        session.close()


def test_live_sim_steps_drives_and_resets(paper_hsg_live):
    source, session, handle, live = paper_hsg_live
    start = live.track[0].copy()
    for _ in range(3):
        live._step()
    assert len(source) == 4 and session.frame_index == 3 and session.result.frame is source[3]
    assert live.track.shape == (1 + 3 * 2, 2)                  # control 10 Hz, plan 5 Hz: 2 ticks per plan
    assert np.linalg.norm(live.track[-1] - start) > 0.05       # it moved
    session.update({"planner.mode": "G"})
    live._step()
    assert session.result.mode_used == "G" and session.result.frame is source[len(source) - 1]
    until(lambda: handle.workbench.draws >= 2, 10)
    status = live.status()
    assert "t = 0.8 s" in status and "entered mud: no" in status and "high slope: no" in status
    assert live.loop.outcome is None and live.outcome == "" and live.sim.world.inside(*live.track[-1])
    live.reset()
    assert live.track.shape == (1, 2) and np.allclose(live.track[0], start, atol=1e-6)
    assert live.loop.ticks == 0 and session.frame_index == len(source) - 1


@pytest.mark.parametrize(("trunks", "stuck_radius_m", "outcome", "words"), [
    ((), 0.5, "goal", "goal reached after"),
    (tuple(ring(FLAT_START[:2], 1.1, 10)), 1.0, "stuck", "stuck after 3.0 s"),    # free disc 0.83 m across
])
def test_live_sim_ends_as_the_trial_does_on_the_same_trajectory(tmp_path, trunks, stuck_radius_m, outcome, words):
    """Flat ground, the goal 5 m ahead (open, or outside a pen of trunks): the live sim, run to its end, stops
    with the trial's outcome after the trial's trajectory, the seed (0, 0) of trial 0 of seed 0 in both."""
    world = flat_world(trunks=trunks, goal=(FLAT_START[0] + 5.0, FLAT_START[1]))
    config = quick_config(sim__time_limit_s=30.0, sim__stuck_timeout_s=3.0, sim__stuck_radius_m=stuck_radius_m)
    frames = []
    spec = trial_specs(world, mode="G", scenario="ahead", trials=1, seed=0, settings=False)[0]
    trial = run_trial(spec, world, config, on_frame=lambda i, frame: frames.append(frame))   # camera on, as live
    assert trial.outcome == outcome
    source = LiveSource(Simulator(world, config, scenario="ahead"))
    session = Session(source, source_name="sim:flat/ahead", config=config, state_dir=tmp_path)
    live = LiveSim(session, source)
    try:
        session.wait(timeout=120)
        live.reset(seed=(spec.seed, spec.index))
        live.speed = 0.0
        live.start()
        until(lambda: not live.running, 300)
        assert live.loop.outcome == outcome and words in live.outcome and words in live.status()
        assert np.allclose(live.loop.trajectory, trial.trajectory, rtol=0, atol=1e-9)
        assert live.loop.plans == trial.plans and live.loop.mud == trial.mud
        assert live.loop.path_m == pytest.approx(trial.path_m, abs=1e-9)
        last = source[len(source) - 1]
        assert last.stamp == frames[-1].stamp and np.array_equal(last.lidar_points, frames[-1].lidar_points,
                                                                 equal_nan=True)
        ended = live.loop.ticks
        live.start()                                                  # an ended loop does not drive on
        until(lambda: not live.running, 30)
        assert live.loop.ticks == ended and live.loop.outcome == outcome
    finally:
        live.close()
        session.close()


class _Camera:
    def __init__(self, position, look_at) -> None:
        self.position, self.look_at = position, look_at


def test_the_camera_follows_the_robot_keeping_the_users_view():
    """Issue 24 item 7: the live sim's robot drove out of view (under the panel)."""
    from app.scene.follow import CameraFollow

    cameras = [_Camera((0.0, -10.0, 8.0), (0.0, 0.0, 0.0)), _Camera((5.0, 5.0, 20.0), (1.0, 2.0, 0.0))]
    follow = CameraFollow(lambda: cameras)
    follow.reset(np.array([0.0, 0.0, 0.0]))
    follow.moved(np.array([1.5, -0.5, 0.25]))
    follow.moved(np.array([2.0, -1.0, 0.25]))
    assert np.allclose(cameras[0].position, (2.0, -11.0, 8.25)) and np.allclose(cameras[0].look_at, (2.0, -1.0, 0.25))
    assert np.allclose(np.subtract(cameras[1].position, cameras[1].look_at), (4.0, 3.0, 20.0))   # the view kept
    follow.enabled = False                                          # the user turned it off: the cameras stay
    follow.moved(np.array([9.0, 9.0, 0.0]))
    assert np.allclose(cameras[0].look_at, (2.0, -1.0, 0.25))


def test_the_live_sim_follows_the_robot_and_shows_the_terrain_legend(paper_hsg_live):
    _, _, handle, live = paper_hsg_live
    panel = live.panel
    assert panel.follow.value is True and "slope" in panel.legend.content and "mud" in panel.legend.content
    assert "high slope" in panel.legend.content
    before = np.array(handle.workbench.server.initial_camera.look_at)
    for _ in range(3):
        live._step()
    moved = np.array(handle.workbench.server.initial_camera.look_at) - before
    driven = live.track[-1] - live.track[0]
    assert np.allclose(moved[:2], driven, atol=1e-6) and np.linalg.norm(driven) > 0.05
