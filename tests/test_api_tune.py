"""POST/GET/DELETE /api/tune: refusals as 422 naming the problem (storage and world confined), a tiny study that
runs to its budget with the CLI's JSON shape, one study at a time, and a running study cancelled."""

from __future__ import annotations

import pytest
from api_support import client_for, module_session, reset  # noqa: F401  (module_session is the `session` fixture)
from tune_support import QUICK_SETS, tiny_world_file
from waiting import until

REPORT_KEYS = {"study", "storage", "configurations", "best"}
CONFIG_KEYS = {"number", "params", "state", "success_rate", "mud_rate", "slope_rate", "path_m", "profile"}


def _nested(changes: dict) -> dict:
    out: dict = {}
    for path, value in changes.items():
        *parents, last = path.split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return out


@pytest.fixture
def client(session, tmp_path):
    reset(session)
    data = tmp_path / "data"
    data.mkdir()
    tiny_world_file(data)
    return client_for(session, data)


def _body(**changes) -> dict:
    body = {"scenarios": ["ahead"], "mode": "G", "params": ["planner.k_nav=0.5,0.8"], "sampler": "grid",
            "budget": 2, "seeds": 1, "workers": 1, "world": "tiny.yaml", "config": _nested(QUICK_SETS)}
    return body | changes


@pytest.mark.parametrize(("changes", "words"), [
    ({"params": ["planner.k_nav=0.3:0.9"]}, ["outside the parameter's range"]),
    ({"params": ["planner.nope=1:2"]}, ["planner.nope", "unknown parameter"]),
    ({"params": []}, ["search space is empty"]),
    ({"budget": 0}, ["budget = 0", "greater than or equal to 1"]),
    ({"budget": 10_001}, ["budget = 10001", "less than or equal to 10000"]),
    ({"seeds": 0}, ["seeds = 0", "greater than or equal to 1"]),
    ({"seeds": 20_000}, ["seeds = 20000", "less than or equal to 1000"]),
    ({"storage": "sqlite:////etc/evil.db"}, ["storage: only a SQLite file name"]),
    ({"storage": "postgresql://attacker.example/db"}, ["storage: only a SQLite file name"]),
    ({"storage": "../outside.db"}, ["storage: only a SQLite file name"]),
    ({"world": "/etc/passwd"}, ["not inside the data folder"]),
    ({"world": "../tiny.yaml"}, ["'..' is not allowed"]),
    ({"ray": "auto"}, ["ray", "unknown parameter"]),
])
def test_bad_requests_are_422_naming_the_problem(client, changes, words) -> None:
    response = client.post("/api/tune", json=_body(**changes))
    assert response.status_code == 422, response.text
    assert all(w in response.json()["detail"] for w in words), response.json()["detail"]


def test_a_study_runs_to_its_budget_and_reads_like_the_cli(client, session) -> None:
    response = client.post("/api/tune", json=_body(study="api-grid", storage="grid.db"))
    assert response.status_code == 202, response.text
    assert set(response.json()) == REPORT_KEYS and response.headers["X-Tune-Running"] == "true"

    def finished():
        r = client.get("/api/tune/api-grid", params={"storage": "grid.db"})
        return r if r.headers["X-Tune-Running"] == "false" else None

    report = until(finished, 120, poll_s=0.25).json()
    assert set(report) == REPORT_KEYS and report["study"] == "api-grid"
    assert str(session.state_dir / "tune" / "grid.db") in report["storage"]
    assert sorted(c["params"]["planner.k_nav"] for c in report["configurations"]) == [0.5, 0.8]
    assert all(set(c) == CONFIG_KEYS and c["state"] == "complete" for c in report["configurations"])
    assert set(report["best"]) == CONFIG_KEYS
    assert client.get("/api/tune/no-such-study").status_code == 404


def test_one_study_at_a_time_and_a_running_one_is_cancelled(client) -> None:
    body = _body(params=["planner.k_nav=0.5:0.99"], sampler="random", budget=50, study="api-long")
    assert client.post("/api/tune", json=body).status_code == 202
    second = client.post("/api/tune", json=_body(study="api-other"))
    assert second.status_code == 409 and "api-long" in second.json()["detail"]
    until(lambda: any(c["state"] == "complete" for c in client.get("/api/tune/api-long").json()["configurations"]),
          120, poll_s=0.25)
    cancelled = client.delete("/api/tune/api-long")
    assert cancelled.status_code == 200 and cancelled.headers["X-Tune-Running"] == "false"
    states = [c["state"] for c in cancelled.json()["configurations"]]
    assert "complete" in states and "running" not in states and len(states) < 50
    assert client.delete("/api/tune/api-long").status_code == 409              # not running any more


def test_the_storage_a_request_may_name(tmp_path) -> None:
    from app.rest.errors import ApiError
    from app.rest.routes_tune import TuneService

    configured = "postgresql://tuner@db.internal/studies"
    service = TuneService(tmp_path / "tune", configured)
    assert service.storage(None) == service.storage(configured) == configured
    assert service.storage("mine.db") == f"sqlite:///{tmp_path / 'tune' / 'mine.db'}"
    assert service.storage(f"sqlite:///{tmp_path / 'tune' / 'mine.db'}") == service.storage("mine.db")
    for refused in ("postgresql://tuner@db.internal/other", "sqlite:////tmp/x.db", ".hidden.db", "a/b.db", "x.txt"):
        with pytest.raises(ApiError):
            service.storage(refused)
    assert TuneService(tmp_path / "own").storage(None) == f"sqlite:///{tmp_path / 'own' / 'tune.db'}"


def test_the_servers_configured_storage_is_the_one_url_a_request_may_name(session, tmp_path) -> None:
    configured = f"sqlite:///{tmp_path / 'shared' / 'studies.db'}"
    (tmp_path / "shared").mkdir()
    client = client_for(session, tmp_path / "data", tune_storage=configured)
    missing = client.get("/api/tune/none-here", params={"storage": configured})
    assert missing.status_code == 404 and "studies.db" in missing.json()["detail"]     # opened, no such study
    other = client.get("/api/tune/none-here", params={"storage": f"sqlite:///{tmp_path / 'other.db'}"})
    assert other.status_code == 422 and not (tmp_path / "other.db").exists()


def test_a_study_cancelled_right_after_it_starts_stops_and_the_next_one_starts(client) -> None:
    """Issue 24 item 2: DELETE at once after POST, ten times in a row (its largest job, seeds at their bound, took
    the pool's sending thread down with the worker that was still starting): each one is stopped when the DELETE
    answers, and the next POST starts."""
    for i in range(10):
        body = _body(params=["planner.k_nav=0.5:0.9"], sampler="random", budget=1, seeds=1000, study=f"api-quick-{i}")
        started = client.post("/api/tune", json=body)
        assert started.status_code == 202, (i, started.text)
        cancelled = client.delete(f"/api/tune/api-quick-{i}")
        assert cancelled.status_code in (200, 409), (i, cancelled.text)      # 409: it had already ended
        assert client.get(f"/api/tune/api-quick-{i}").headers["X-Tune-Running"] == "false", i
        assert "running" not in [c["state"] for c in client.get(f"/api/tune/api-quick-{i}").json()["configurations"]]
