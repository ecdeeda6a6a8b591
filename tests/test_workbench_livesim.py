"""Live simulation through the workbench: frames become the session's source, the robot drives on the
session's config (a GUI change applies at the next planning step), the trajectory is drawn, reset restarts."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.livesim import LiveSource, attach_live_sim
from app.session import Session
from app.workbench import start_workbench

pytestmark = pytest.mark.slow


def test_live_sim_steps_drives_and_resets(tmp_path):
    source = LiveSource.start("paper_hsg")
    session = Session(source, source_name="sim:paper_hsg", state_dir=tmp_path)
    handle = start_workbench(session, port=0)
    try:
        session.wait(timeout=300)
        live = attach_live_sim(handle.workbench, "paper_hsg")
        start = np.array(live.track[0])
        for _ in range(3):
            live._step()
        assert len(source) == 4 and session.frame_index == 3 and session.result.frame is source[3]
        assert len(live.track) == 1 + 3 * 2                       # control 10 Hz, plan 5 Hz: 2 ticks per plan
        assert np.linalg.norm(np.array(live.track[-1]) - start) > 0.05  # it moved
        session.update({"planner.mode": "G"})
        live._step()
        assert session.result.mode_used == "G" and session.result.frame is source[len(source) - 1]
        deadline = time.monotonic() + 10
        while handle.workbench.draws < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        world = live.sim.world
        assert "t = " in live.status() and "goal" in live.status()
        assert live.track and world.inside(*live.track[-1])
        live.reset()
        assert live.track == [tuple(live.track[0])] and np.allclose(live.track[0], start, atol=1e-6)
        assert session.frame_index == len(source) - 1
    finally:
        handle.stop()
        session.close()
