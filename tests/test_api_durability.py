"""kill -9 of a serving process during config saves and imports through the API leaves a whole config file.

A child process serves the API with its session autosaving to a state folder; the test streams PATCHes and robot
file imports at it and kills it with SIGKILL at a random moment. The config file must then be whole and hold the
last value the server acknowledged (or the one in flight at the kill), never a torn mix, and the next server
starts from it. These spawn torch processes: marked slow. A state folder that stops taking writes leaves memory
and disk agreeing, and the answer names it.
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest
from api_support import client_for, sample_session
from waiting import until

from app.state_dir import CONFIG_FILE, LOCK_FILE, STATE_FILE
from core.config import Config, config_to_yaml, load_config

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
SESSION = {"source": "sample", "frame_index": 0}


@dataclass
class _Writes:
    """What one writer asked of the server: the values answered 200 (on disk before the answer, in order), the
    one sent and not answered when the server died, and any other answer."""

    acked: list[float] = field(default_factory=list)
    pending: float | None = None
    refused: list[str] = field(default_factory=list)


def _writer(port: int, stop: threading.Event, writes: _Writes, rng: random.Random) -> None:
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5) as client:
        while not stop.is_set():
            value = writes.pending = rng.choice(K_NAV)      # asked for: the file may hold it from now on
            try:
                if rng.random() < 0.5:
                    answer = client.patch("/api/config", json={"planner": {"k_nav": value}})
                else:
                    answer = client.post("/api/import", content=f"k_nav: {value}\nvar_km: 0.5\n",
                                         headers={"content-type": "text/plain"})
            except httpx.HTTPError:
                return                                 # the server died with `pending` maybe on disk
            writes.pending = None
            if answer.status_code == 200:
                writes.acked.append(value)
            else:
                writes.refused.append(f"{answer.status_code} {answer.text[:200]}")


def _kill_rounds(tmp_path: Path, rounds: int) -> tuple[int, list[Path]]:
    """Serve, write, kill -9, check the files; (kills, the temp files left by kills that landed mid-write)."""
    rng = random.Random(7)
    state = tmp_path / "state"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    on_disk = Config().planner.k_nav                  # what the config file holds (none yet: the default)
    kills = 0
    for _ in range(rounds):
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(state)], stdout=subprocess.PIPE, env=env,
                                 text=True)
        try:
            port = int(child.stdout.readline())
            served = httpx.get(f"http://127.0.0.1:{port}/api/config", timeout=30).json()
            assert served["planner"]["k_nav"] == on_disk          # restarted from what the last kill left
            stop, writes = threading.Event(), _Writes()
            writer = threading.Thread(target=_writer, args=(port, stop, writes, random.Random(rng.random())))
            writer.start()
            until(lambda: len(writes.acked) >= 5 or not writer.is_alive(), 30)   # noqa: B023 (this round's)
            time.sleep(rng.uniform(0.05, 0.8))        # not a wait: the kill lands at a random point of the stream
            os.kill(child.pid, signal.SIGKILL)
            kills += 1
            stop.set()
            writer.join()
        finally:
            if child.poll() is None:
                child.kill()
            child.wait()
        assert writes.refused == [] and len(writes.acked) >= 5
        text = (state / CONFIG_FILE).read_text()
        config = load_config(state / CONFIG_FILE)   # raises on a torn file
        assert text == config_to_yaml(config)         # whole: every section, as the session writes it
        # The last acknowledged write, or the one in flight when the kill came (it may have reached the disk).
        assert config.planner.k_nav in {writes.acked[-1], writes.pending}
        assert json.loads((state / STATE_FILE).read_text()) == SESSION
        on_disk = config.planner.k_nav
    return kills, sorted(state.glob(".*.tmp"))


@pytest.mark.slow
def test_kill_9_during_saves_and_imports_leaves_a_whole_config(tmp_path: Path) -> None:
    assert _kill_rounds(tmp_path, ROUNDS)[0] == ROUNDS


@pytest.mark.slow
def test_many_kills(tmp_path: Path) -> None:
    """The same with 15 kills (VGNAV_KILL_ROUNDS raises it); a kill mid-write leaves only its hidden temp file."""
    rounds = max(ROUNDS, 15)
    kills, left = _kill_rounds(tmp_path, rounds)
    assert kills == rounds
    assert all(re.fullmatch(r"\.(config\.yaml|session\.json)\.\w+\.tmp", p.name) for p in left), left
    assert {p.name for p in (tmp_path / "state").iterdir()} - {p.name for p in left} <= {
        CONFIG_FILE, STATE_FILE, "data", LOCK_FILE}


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
        assert load_config(state / CONFIG_FILE).planner.k_nav == 0.8
    finally:
        session.close()
