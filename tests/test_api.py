"""app.rest.api over one shared Session: config GET/PUT/PATCH with named errors, result, frames, exchange, health."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from api_support import client_for, module_session, reset  # noqa: F401  (module_session is the `session` fixture)

from app.results_json import ResultOut
from core.config import Config, with_changes
from core.export import export_config


@pytest.fixture
def client(session, tmp_path: Path):
    """A client of a fresh app over the shared session, with its own data folder."""
    reset(session)
    return client_for(session, tmp_path / "data", upload_limit_bytes=1 << 20)


def test_get_config_is_the_sessions_config(client, session) -> None:
    body = client.get("/api/config").json()
    assert Config.model_validate(body) == session.config == Config()


def test_patch_changes_one_field_and_the_session_sees_it(client, session) -> None:
    response = client.patch("/api/config", json={"planner": {"k_nav": 0.7}, "geometry": {"kernel": {"alpha": 5}}})
    assert response.status_code == 200
    assert session.config == with_changes(Config(), {"planner.k_nav": 0.7, "geometry.kernel.alpha": 5.0})
    assert response.json()["config"]["planner"]["k_nav"] == 0.7
    assert response.json()["generation"] == session.generation


def test_a_change_made_in_the_session_shows_in_the_api(client, session) -> None:
    session.update({"planner.k_nav": 0.9})          # what a viser slider does
    assert client.get("/api/config").json()["planner"]["k_nav"] == 0.9
    envelope = client.get("/api/result", params={"wait": 1}).json()
    assert envelope["pending"] is False and envelope["generation"] == session.generation


@pytest.mark.parametrize(("body", "field", "allowed"), [
    ({"planner": {"k_nav": 1.5}}, "planner.k_nav", "[0.5, 0.99]"),
    ({"geometry": {"kernel": {"lengthscale_azimuth_rad": 0}}}, "geometry.kernel.lengthscale_azimuth_rad",
     "[0.001, 3.0] rad"),
    ({"planner": {"mode": "X"}}, "planner.mode", "VG, G, V"),
    ({"geometry": {"num_inducing": "many"}}, "geometry.num_inducing", "[4, 5000]"),
])
def test_invalid_values_are_422_naming_field_and_range(client, session, body, field, allowed) -> None:
    for method in ("patch", "put"):
        response = getattr(client, method)("/api/config", json=body)
        assert response.status_code == 422
        data = response.json()
        assert field in data["detail"] and allowed in data["detail"]
        assert [e["field"] for e in data["errors"]] == [field] and data["errors"][0]["allowed"] == allowed
    assert session.config == Config()                  # nothing applied


def test_unknown_keys_wrong_shapes_and_bad_json_are_4xx(client, session) -> None:
    response = client.patch("/api/config", json={"planner": {"k_navv": 0.7}})
    assert response.status_code == 422 and "planner.k_navv: unknown parameter" in response.json()["detail"]
    response = client.patch("/api/config", json={"planner": 3})
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "planner"
    assert client.patch("/api/config", json=[1, 2]).status_code == 422
    response = client.put("/api/config", content=b"{not json", headers={"content-type": "application/json"})
    assert response.status_code == 400 and "not valid JSON" in response.json()["detail"]
    response = client.put("/api/config", content=b"[" * 100_000, headers={"content-type": "application/json"})
    assert response.status_code == 400
    assert session.config == Config()


def test_patch_is_checked_against_the_current_config(client, session) -> None:
    # b_min_s < b_max_s is a cross-field rule: a patch that is valid only with the current values must pass
    session.update({"geometry.b_min_s_rad": -0.6})
    response = client.patch("/api/config", json={"geometry": {"b_max_s_rad": -0.5}})
    assert response.status_code == 200, response.json()
    assert session.config.geometry.b_max_s_rad == -0.5


def test_put_replaces_the_whole_config(client, session) -> None:
    session.update({"planner.k_dst": 0.5})
    response = client.put("/api/config", json={"planner": {"k_nav": 0.6}})
    assert response.status_code == 200
    assert session.config == with_changes(Config(), {"planner.k_nav": 0.6})   # k_dst back to its default


def test_result_reports_the_sessions_result(client, session) -> None:
    envelope = client.get("/api/result", params={"wait": 1}).json()
    result = session.result
    data = envelope["result"]
    ResultOut.model_validate(data)
    assert data["selected"]["index"] == result.selected.index
    assert data["command"]["v"] == pytest.approx(result.command.v)
    assert data["mode_used"] == result.mode_used and data["surfaces"] is None
    costs = [lnp["cost"] for lnp in data[data["lnps"]]["lnps"]]
    assert len(costs) == len(result.lnps) and costs == pytest.approx(list(result.lnps.cost))
    surfaces = client.get("/api/result", params={"surfaces": 1}).json()["result"]["surfaces"]
    assert len(surfaces["surface"]["var"]) == result.surface.var.shape[0]


def test_result_waits_for_a_generation(client, session) -> None:
    generation = client.patch("/api/config", json={"planner": {"k_nav": 0.75}}).json()["generation"]
    envelope = client.get("/api/result", params={"generation": generation, "timeout": 60}).json()
    assert envelope["done_generation"] >= generation and not envelope["pending"]
    assert envelope["result"]["selected"] is not None
    assert session.result.config.planner.k_nav == 0.75


def test_frames_list_and_select(client, session) -> None:
    frames = client.get("/api/frames").json()
    assert frames["count"] == 8 and frames["current"] == 0 and len(frames["frames"]) == 8
    assert frames["frames"][1]["stamp"] == pytest.approx(session.source[1].stamp)       # the shipped sample's
    assert client.put("/api/frames/current", json={"index": 5}).status_code == 200
    assert session.frame_index == 5
    response = client.put("/api/frames/current", json={"index": 8})
    assert response.status_code == 422 and response.json()["errors"][0] == {
        "field": "index", "message": "frame 8 is out of range: the source has frames 0 .. 7", "allowed": "0 .. 7"}
    assert client.put("/api/frames/current", json={"index": -1}).status_code == 422
    assert session.frame_index == 5


@pytest.mark.parametrize("fmt", ["ros1", "ros2", "reconfigure", "config"])
def test_export_is_a_download_of_core_export(client, session, fmt) -> None:
    session.update({"planner.k_nav": 0.8})
    response = client.get("/api/export", params={"format": fmt, "node": "robot_1"})
    assert response.status_code == 200 and "attachment" in response.headers["content-disposition"]
    assert response.text == export_config(session.config, fmt, node="robot_1").text


def test_export_errors_name_the_parameter(client) -> None:
    response = client.get("/api/export", params={"format": "ros3"})
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "format"
    response = client.get("/api/export", params={"format": "ros2", "node": "bad node!"})
    assert response.status_code == 422 and "bad node!" in response.json()["detail"]


def test_import_applies_a_reference_file_all_or_nothing(client, session) -> None:
    good = "k_nav: 0.8\noc_srfc_rds: 7.0\ngp_nav_indpts_sz: 300\n"
    response = client.post("/api/import", content=good, headers={"content-type": "text/plain"},
                           params={"filename": "vg_nav.yaml"})
    assert response.status_code == 200 and response.json()["format"] == "ros1"
    assert (session.config.planner.k_nav, session.config.geometry.rho_g_m, session.config.geometry.num_inducing) \
        == (0.8, 7.0, 300)
    before = session.config
    bad = "k_nav: 0.6\noc_srfc_rds: 500\nnot_a_key: 1\n"
    response = client.post("/api/import", content=bad, headers={"content-type": "text/plain"})
    detail = response.json()["detail"]
    assert response.status_code == 422 and "oc_srfc_rds" in detail and "not_a_key" in detail
    assert session.config == before                   # k_nav was not half-applied
    assert client.post("/api/import", content=b"\xff\xfe", headers={"content-type": "text/plain"}).status_code == 422
    ros2 = yaml.safe_dump({"robot": {"ros__parameters": {"k_nav": 0.66}}})
    assert client.post("/api/import", content=ros2, headers={"content-type": "text/plain"}).status_code == 200
    assert session.config.planner.k_nav == 0.66


def test_fit_applies_the_fitted_kernel(client, session) -> None:
    session.update({"geometry.fit.iterations": 2, "geometry.fit.optimizer": "adam"})
    response = client.post("/api/fit")
    assert response.status_code == 200
    out = response.json()
    assert len(out["history"]) == 3 and out["elbo_after"] >= out["elbo_before"]
    kernel = session.config.geometry.kernel
    assert out["applied"]["geometry.kernel.alpha"] == pytest.approx(kernel.alpha)
    assert kernel != Config().geometry.kernel                # the fitted values are the config now


def test_undo_redo(client, session) -> None:
    client.patch("/api/config", json={"planner": {"k_nav": 0.7}})
    assert client.post("/api/config/undo").json()["changed"] is True and session.config.planner.k_nav == 0.5
    assert client.post("/api/config/redo").json()["changed"] is True and session.config.planner.k_nav == 0.7


def test_health_docs_and_schema_are_local(client, session) -> None:
    health = client.get("/api/health").json()
    assert health["status"] == "ok" and health["frames"] == 8 and health["source"] == "sample"
    docs = client.get("/docs")
    assert docs.status_code == 200 and "/static/docs.js" in docs.text and "http" not in docs.text.split("<body>")[0]
    assert "default-src 'self'" in docs.headers["content-security-policy"]
    assert client.get("/api/config/schema").json()["$defs"]["PlannerParams"]["properties"]["k_nav"]["maximum"] == 0.99
    assert "Config" in client.get("/openapi.json").json()["components"]["schemas"]


def test_cors_is_closed_unless_configured(session, tmp_path: Path) -> None:
    closed = client_for(session, tmp_path / "a")
    preflight = {"Origin": "http://other.example", "Access-Control-Request-Method": "PATCH"}
    assert "access-control-allow-origin" not in closed.options("/api/config", headers=preflight).headers
    assert "access-control-allow-origin" not in closed.get("/api/health",
                                                           headers={"Origin": "http://other.example"}).headers
    opened = client_for(session, tmp_path / "b", cors_origins=("http://other.example",))
    response = opened.options("/api/config", headers=preflight)
    assert response.headers["access-control-allow-origin"] == "http://other.example"


def test_upload_a_frame_folder_and_a_bag_then_reopen(session, tmp_path: Path) -> None:
    from core.io import sample_path

    reset(session)
    client = client_for(session, tmp_path / "data", upload_limit_bytes=64 << 20)
    folder = sample_path()
    files = [("file", (f"seq/{p.name}", p.read_bytes())) for p in sorted(folder.glob("frame_*.npz"))[:3]]
    response = client.post("/api/upload", files=files)
    assert response.status_code == 200, response.text
    assert response.json() | {"generation": 0} == {"path": "seq", "frames": 3, "generation": 0,
                                                   "bytes": sum(len(f[1][1]) for f in files), "files": 3}
    assert session.source_name == "seq" and session.num_frames == 3
    assert client.post("/api/upload", files=files).status_code == 409          # never overwritten
    bag = folder.parent / "sample_ros1.bag"
    response = client.post("/api/upload", params={"name": "run.bag"}, content=bag.read_bytes(),
                           headers={"content-type": "application/octet-stream"})
    assert response.status_code == 200, response.text
    assert session.source_name == "run.bag" and session.num_frames == response.json()["frames"] > 0
    assert [e["name"] for e in client.get("/api/data").json()] == ["run.bag", "seq"]
    assert client.post("/api/source", json={"path": "seq", "frame_index": 2}).status_code == 200
    assert (session.source_name, session.frame_index) == ("seq", 2)
    assert client.post("/api/source", json={"path": "sample"}).json()["frames"] == 8
    broken = client.post("/api/upload", params={"name": "broken.npz"}, content=b"not a zip")
    assert broken.status_code == 422 and broken.json()["errors"][0]["field"] == "name"
    assert "broken.npz" not in [e["name"] for e in client.get("/api/data").json()]   # not kept
    assert str(tmp_path) not in broken.json()["detail"]                                 # no server paths
