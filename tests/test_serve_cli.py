"""`vgnav serve` start-up: a busy port is said (or refused with --strict-port), a state dir serves one server, and a
saved config with a bad value starts with every other value and keeps the user's file."""

from __future__ import annotations

import json
import os
import socket
import threading
from pathlib import Path
from types import SimpleNamespace

import httpx
import pytest
import yaml
from api_support import running, sample_session
from waiting import until

import app.cli as cli
from app.commands import serve_cmd
from app.state_dir import CONFIG_FILE, LOCK_FILE, StateDirLock


@pytest.fixture
def gate(monkeypatch: pytest.MonkeyPatch) -> threading.Event:
    """What `vgnav serve` waits on after it started: set it to stop the server."""
    event = threading.Event()
    monkeypatch.setattr(serve_cmd, "threading", SimpleNamespace(Event=lambda: event))
    return event


def _holder(state: Path) -> dict:
    try:
        return json.loads((state / LOCK_FILE).read_text() or "{}")
    except (OSError, ValueError):
        return {}


def test_serve_says_a_busy_port_keeps_a_bad_saved_config_and_holds_its_state_dir(
        tmp_path: Path, gate: threading.Event, capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "state"
    state.mkdir()
    (state / CONFIG_FILE).write_text(saved := "planner: {k_nav: 0.77, k_dst: 50.0}\ngeometry: {var_km: 0.7}\n")
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    status: list[int] = []
    first = threading.Thread(target=lambda: status.append(
        cli.main(["serve", "sample", "--state-dir", str(state), "--port", str(port)])))
    first.start()
    try:
        url = until(lambda: _holder(state).get("url") or not first.is_alive(), 180)
        assert first.is_alive(), capsys.readouterr().err
        assert _holder(state)["pid"] == os.getpid()
        with httpx.Client(base_url=url, timeout=30) as client:
            assert client.get("/api/config").json()["planner"]["k_nav"] == 0.77
            assert client.patch("/api/config", json={"planner": {"k_dir": 0.2}}).status_code == 200
            assert client.post("/api/upload", params={"name": "notes.bin", "open": "false"},
                               content=b"x").status_code == 200
        assert (state / "data" / "notes.bin").read_bytes() == b"x"             # where --data-dir's help says
        on_disk = yaml.safe_load((state / CONFIG_FILE).read_text())
        assert (on_disk["planner"]["k_nav"], on_disk["planner"]["k_dst"], on_disk["planner"]["k_dir"],
                on_disk["geometry"]["var_km"]) == (0.77, 0.99, 0.2, 0.7)   # the user's values, the bad one mended
        assert [p.read_text() for p in state.glob("config.invalid-*.yaml")] == [saved]
        startup = capsys.readouterr().err
        assert cli.main(["serve", "sample", "--state-dir", str(state), "--port", "0"]) == 2
        err = capsys.readouterr().err
        assert err == (f"vgnav serve: error: state dir {state} is in use by another vgnav session (pid {os.getpid()}, "
                       f"{url}): stop it, or pass another --state-dir\n")
        assert cli.main(["serve", "sample", "--state-dir", str(tmp_path / "other"), "--port", str(port),
                         "--strict-port"]) == 2
        err = capsys.readouterr().err
        assert err == (f"vgnav serve: error: port {port} on 127.0.0.1: cannot listen (Address already in use); "
                       "leave out --strict-port to take the next free one\n")
        StateDirLock(tmp_path / "other").release()               # the refused server freed its state dir
    finally:
        gate.set()
        first.join(timeout=60)
        busy.close()
    assert status == [0] and capsys.readouterr().err == "vgnav serve: stopped\n"
    bound = int(url.rsplit(":", 1)[1].strip("/"))
    assert f"vgnav serve: port {port} is busy: serving on {bound} (--strict-port fails instead)\n" in startup
    assert f"vgnav serve: warning: {state / CONFIG_FILE}: planner.k_dst = 50.0: " in startup
    assert "vgnav serve: kept the saved config as " in startup


def test_data_dir_help_names_the_folders_uploads_go_to(tmp_path: Path) -> None:
    serve = cli.build_parser()._subparsers._group_actions[0].choices["serve"]
    options = {action.dest: action for action in serve._actions}
    assert options["state_dir"].metavar == "STATE_DIR" and options["data_dir"].metavar == "DATA_DIR"
    assert "from the dashboard and the REST API: DATA_DIR/NAME" in options["data_dir"].help   # as the serve test
    assert "from the 3D scene: DATA_DIR/uploads/NAME" in options["data_dir"].help            # finds them
    assert "(default STATE_DIR/data)" in options["data_dir"].help
    session = sample_session()
    try:
        with running(session, scene=True, data_dir=tmp_path / "data") as handle:
            assert handle.scene.workbench.panels.frames.upload_dir == (tmp_path / "data").resolve() / "uploads"
    finally:
        session.close()
