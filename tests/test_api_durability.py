"""kill -9 of a serving process during config saves and imports through the API leaves a whole config file.

A child process serves the API with its session autosaving to a state folder; the test streams PATCHes and robot
file imports at it and kills it with SIGKILL at a random moment. The config file must then load, and hold one of
the configs the requests asked for (the previous one or the new one), never a torn mix. A state folder that
stops taking writes leaves memory and disk agreeing, and the answer names it.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from api_support import client_for, sample_session

from core.config import load_config

CHILD = """
import sys, time, torch
torch.set_num_threads(1)
from app.rest.server import start_server
from app.session import Session
from app.state_dir import restore_state
from core.config import Config, with_changes
from core.io import open_source
state = sys.argv[1]
config = restore_state(state).config
session = Session(open_source("sample", progress=False), source_name="sample", state_dir=state,
                  config=with_changes(config or Config(), {"planner.mode": "G"}))
handle = start_server(session, port=0, scene=False, data_dir=state + "/data")
print(handle.port, flush=True)
time.sleep(3600)
"""
ROUNDS = int(os.environ.get("VGNAV_KILL_ROUNDS", "3"))
K_NAV = [round(0.5 + 0.01 * i, 2) for i in range(50)]


def _writer(port: int, stop: threading.Event, sent: list[float], rng: random.Random) -> None:
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5) as client:
        while not stop.is_set():
            value = rng.choice(K_NAV)
            sent.append(value)                         # asked for: the file may hold it from now on
            try:
                if rng.random() < 0.5:
                    client.patch("/api/config", json={"planner": {"k_nav": value}})
                else:
                    client.post("/api/import", content=f"k_nav: {value}\nvar_km: 0.5\n",
                                headers={"content-type": "text/plain"})
            except httpx.HTTPError:
                return                                 # the server died


def _kill_rounds(tmp_path: Path, rounds: int) -> tuple[int, int]:
    """Serve, write, kill -9, check the file; (kills, kills that landed mid-write: a temp file was left)."""
    rng = random.Random(7)
    state = tmp_path / "state"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    allowed = {0.5}
    kills = 0
    for _ in range(rounds):
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(state)], stdout=subprocess.PIPE, env=env,
                                 text=True)
        try:
            port = int(child.stdout.readline())
            stop, sent = threading.Event(), []
            writer = threading.Thread(target=_writer, args=(port, stop, sent, rng))
            writer.start()
            deadline = time.monotonic() + 30
            while len(sent) < 5 and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(rng.uniform(0.05, 0.8))        # a random point in the stream of writes
            os.kill(child.pid, signal.SIGKILL)
            kills += 1
            stop.set()
            writer.join()
        finally:
            if child.poll() is None:
                child.kill()
            child.wait()
        allowed.update(sent)
        config = load_config(state / "config.yaml")   # raises on a torn or half-written file
        assert config.planner.k_nav in allowed
        assert json.loads((state / "session.json").read_text())["source"] == "sample"
    return kills, len(list(state.glob(".*.tmp")))


def test_kill_9_during_saves_and_imports_leaves_a_whole_config(tmp_path: Path) -> None:
    assert _kill_rounds(tmp_path, ROUNDS)[0] == ROUNDS


@pytest.mark.slow
def test_many_kills(tmp_path: Path) -> None:
    """The same with 15 kills (VGNAV_KILL_ROUNDS raises it)."""
    kills, mid_write = _kill_rounds(tmp_path, max(ROUNDS, 15))
    print(f"{kills} kills, {mid_write} of them mid-write (temp file left); every config file whole")


def test_patch_into_an_unwritable_state_dir_answers_503_and_applies_nothing(tmp_path: Path) -> None:
    state = tmp_path / "state"
    session = sample_session(state)
    try:
        client = client_for(session, tmp_path / "data")
        assert client.patch("/api/config", json={"planner": {"k_nav": 0.7}}).status_code == 200
        os.rename(state, tmp_path / "away")               # unwritable even for root: a regular file takes its name
        state.write_text("not a folder")
        answer = client.patch("/api/config", json={"planner": {"k_nav": 0.8}})
        assert answer.status_code == 503
        assert f"state dir {state}: cannot save the session there (Not a directory)" in answer.json()["detail"]
        assert client.get("/api/config").json()["planner"]["k_nav"] == 0.7
        assert load_config(tmp_path / "away" / "config.yaml").planner.k_nav == 0.7
        state.unlink()
        os.rename(tmp_path / "away", state)
        assert client.patch("/api/config", json={"planner": {"k_nav": 0.8}}).status_code == 200
        assert load_config(state / "config.yaml").planner.k_nav == 0.8
    finally:
        session.close()
