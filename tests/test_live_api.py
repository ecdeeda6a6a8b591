"""The live robot from the REST API and the CLI, against the fake robot: connect (the token on an exposed server,
ws:// and wss:// only, one line for a refused connection), GET /api/live, pause, record and reopen the
recording with POST /api/source, the parameters diff and push; `vgnav push` with --dry-run, --json and the
exit status of a refused parameter; `vgnav serve --connect` refusing a URL of another scheme."""

from __future__ import annotations

import json
import subprocess
import sys

import httpx
import pytest
from api_support import running, sample_session
from live_support import ROOT, free_port, robot
from waiting import until

from app.cli import main as vgnav
from app.live import live_link

TOKEN = "live-token-0123456789"


@pytest.fixture(scope="module")
def fake():
    server = robot(read_only=("gp_nav_indpts_sz",))
    yield server
    server.stop()


@pytest.fixture
def api(tmp_path):
    session = sample_session(tmp_path / "state")
    session.wait(timeout=300)
    with running(session, data_dir=tmp_path / "data") as handle:
        yield session, f"http://127.0.0.1:{handle.port}"
    live_link(session).close()
    session.close()


def test_an_exposed_server_needs_the_token_to_connect_and_opens_nothing_without_it(tmp_path, fake) -> None:
    session = sample_session(tmp_path / "state")
    try:
        with running(session, host="0.0.0.0", token=TOKEN, data_dir=tmp_path / "data") as handle:
            base = f"http://127.0.0.1:{handle.port}"
            refused = httpx.post(f"{base}/api/live/connect", json={"url": fake.url})
            assert refused.status_code == 401
            assert live_link(session).stream is None                   # no connection was opened
            ok = httpx.post(f"{base}/api/live/connect", json={"url": fake.url},
                            headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
            assert ok.status_code == 200 and ok.json()["connected"]
    finally:
        live_link(session).close()
        session.close()


@pytest.mark.parametrize(("url", "says"), [("http://127.0.0.1:8765", "only ws:// and wss:// are allowed"),
                                           ("file:///etc/passwd", "only ws:// and wss:// are allowed")])
def test_connect_refuses_other_schemes_naming_the_url(api, url, says) -> None:
    _, base = api
    response = httpx.post(f"{base}/api/live/connect", json={"url": url})
    assert response.status_code == 422
    assert says in response.json()["detail"] and response.json()["errors"][0]["field"] == "url"


def test_a_refused_connection_is_one_line_and_the_source_stays(api) -> None:
    session, base = api
    port = free_port()
    response = httpx.post(f"{base}/api/live/connect", json={"url": f"ws://127.0.0.1:{port}"}, timeout=30)
    assert response.status_code == 422
    assert response.json()["detail"] == (f"url: ws://127.0.0.1:{port}: connection refused: nothing listens on "
                                         f"127.0.0.1:{port} (is foxglove_bridge running?)")
    assert session.source_name == "sample"
    assert httpx.get(f"{base}/api/live").json()["state"] == "not connected"


def test_connect_follow_record_reopen_and_push_over_rest(api, fake) -> None:
    _, base = api
    response = httpx.post(f"{base}/api/live/connect", json={"url": fake.url}, timeout=30)
    assert response.status_code == 200, response.text
    status = until(lambda: (s := httpx.get(f"{base}/api/live").json())["shown"] >= 2 and s, 60)
    assert status["connected"] and status["streams"]["lidar"] == "/mid/points" and status["plan"] is None
    assert httpx.get(f"{base}/api/health").json()["source"] == f"live:{fake.url}"
    assert httpx.post(f"{base}/api/live/pause", json={"paused": True}).json()["paused"] is True
    started = httpx.post(f"{base}/api/live/record", json={"action": "start", "seconds": 1.0, "name": "run.mcap"})
    assert started.status_code == 200 and started.json()["recording"]["file"] == "run.mcap"
    until(lambda: httpx.get(f"{base}/api/live").json()["last_recording"] == "run.mcap", 20)
    assert any(e["name"] == "run.mcap" for e in httpx.get(f"{base}/api/data").json())
    opened = httpx.post(f"{base}/api/source", json={"path": "run.mcap"}, timeout=60)
    assert opened.status_code == 200 and opened.json()["frames"] >= 5
    assert httpx.patch(f"{base}/api/config", json={"planner": {"k_nav": 0.77}}).status_code == 200
    dry = httpx.post(f"{base}/api/live/parameters", json={"dry_run": True}, timeout=30).json()
    assert [c["name"] for c in dry["changes"] if c["outcome"] == "to send"] == ["/vg_nav.k_nav"]
    assert fake.parameters["/vg_nav.k_nav"] == 0.5                  # a dry run sends nothing
    done = httpx.post(f"{base}/api/live/parameters", json={}, timeout=30).json()
    assert {c["name"]: c["outcome"] for c in done["changes"]}["/vg_nav.k_nav"] == "accepted"
    assert fake.parameters["/vg_nav.k_nav"] == 0.77
    assert httpx.get(f"{base}/api/live").json()["plan"]["counts"]["accepted"] == 1
    assert httpx.delete(f"{base}/api/live").json()["connected"] is False
    fake.parameters["/vg_nav.k_nav"] = 0.5


def test_vgnav_push_compares_sends_and_reports_refused_parameters(fake, tmp_path, capsys) -> None:
    config = tmp_path / "tuned.yaml"
    config.write_text("planner:\n  k_nav: 0.77\ngeometry:\n  num_inducing: 300\n")
    assert vgnav(["push", "--to", fake.url, "--config", str(config), "--dry-run", "--json"]) == 0
    dry = json.loads(capsys.readouterr().out)
    assert dry["dry_run"] and dry["counts"] == {"to send": 2, "unchanged": 38}
    assert fake.parameters["/vg_nav.k_nav"] == 0.5
    assert vgnav(["push", "--to", fake.url, "--config", str(config)]) == 1      # gp_nav_indpts_sz is refused
    out = capsys.readouterr().out
    assert "1 accepted, 1 refused, 38 unchanged" in out and "reads its parameters once" in out
    assert fake.parameters["/vg_nav.k_nav"] == 0.77
    fake.parameters["/vg_nav.k_nav"] = 0.5


def test_vgnav_push_and_serve_refuse_a_bad_url_with_exit_status_2(tmp_path) -> None:
    for args in (["push", "--to", "http://127.0.0.1:8765", "--defaults"],
                 ["serve", "--connect", "tcp://robot:8765", "--state-dir", str(tmp_path / "s"), "--port", "18500"]):
        done = subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=ROOT, capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines()[-1].endswith("only ws:// and wss:// are allowed, not "
                                                             f"{args[2].split(':')[0]}://")
