"""Safe by default, against real servers: token on every call and on the scene's websocket (the proxy's and
viser's own port), no share tunnel, no path traversal (REST and the scene's Open path), loopback-only binding,
Host and cross-site checks."""

from __future__ import annotations

import asyncio
import html
import os
import re
import shutil
import socket
from pathlib import Path

import browser_harness as bh
import httpx
import msgspec
import pytest
import viser
import websockets
from api_support import local_addresses, module_session, reset, running  # noqa: F401  (module_session is the `session` fixture)
from waiting import until

TOKEN = "test-token-0123456789"


@pytest.fixture(scope="module")
def exposed(session, tmp_path_factory: pytest.TempPathFactory):
    """An exposed server (all interfaces) with the viser scene behind it and a known token."""
    with running(session, host="0.0.0.0", token=TOKEN, scene=True,
                 data_dir=tmp_path_factory.mktemp("data")) as handle:
        yield handle


def _base(handle) -> str:
    return f"http://127.0.0.1:{handle.port}"


def _routes(handle) -> list[tuple[str, str]]:
    spec = httpx.get(_base(handle) + "/openapi.json", headers={"Authorization": f"Bearer {TOKEN}"}).json()
    return [(method.upper(), path) for path, item in spec["paths"].items() for method in item]


async def _scene_messages(url: str, headers: dict[str, str], send: bytes | None = None, until: bytes = b"",
                          seconds: float = 8.0, origin: str | None = None, **connect) -> list[bytes]:
    """Connect to the scene websocket, optionally send one message, collect what arrives (until `until`)."""
    received: list[bytes] = []
    async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"], origin=origin,
                                  additional_headers=headers, max_size=None, **connect) as ws:
        if send is not None:
            await ws.send(send)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + seconds
        while loop.time() < deadline:
            try:
                message = await asyncio.wait_for(ws.recv(), deadline - loop.time())
            except TimeoutError:
                break
            received.append(message if isinstance(message, bytes) else message.encode())
            if until and until in received[-1]:
                break
    return received


def _refused(url: str, headers: dict[str, str] | None = None, origin: str | None = None, **connect) -> int:
    """The HTTP status that refused the websocket handshake (AssertionError when it was accepted)."""
    try:
        asyncio.run(_scene_messages(url, headers or {}, origin=origin, seconds=0.5, **connect))
    except websockets.InvalidStatus as refused:
        return refused.response.status_code
    raise AssertionError(f"the websocket to {url} was accepted (origin {origin}, headers {headers})")


def test_every_route_refuses_a_request_without_the_token(exposed) -> None:
    routes = _routes(exposed) + [("GET", "/"), ("GET", "/docs"), ("GET", "/openapi.json"),
                                 ("GET", "/static/app.js"), ("GET", "/scene/")]
    assert len(routes) > 15
    for method, path in routes:
        url = _base(exposed) + path.replace("{path}", "x")
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Cookie": "vgnav_token=wrong"}):
            response = httpx.request(method, url, headers=headers, content=b"{}")
            assert response.status_code == 401, (method, path, headers, response.status_code)
        response = httpx.request(method, url, params={"token": "wrong"}, content=b"{}")
        assert response.status_code == 401
    ok = httpx.get(_base(exposed) + "/api/health", headers={"Authorization": f"Bearer {TOKEN}"})
    assert ok.status_code == 200 and ok.json()["scene"] is True


def test_the_token_in_the_url_sets_a_strict_cookie(exposed) -> None:
    response = httpx.get(_base(exposed) + f"/?token={TOKEN}", headers={"accept": "text/html"})
    assert response.status_code == 303 and response.headers["location"] == "/"
    cookie = response.headers["set-cookie"]
    assert f"vgnav_token={TOKEN}" in cookie and "HttpOnly" in cookie and "samesite=strict" in cookie.lower()
    page = httpx.get(_base(exposed) + "/", headers={"Cookie": f"vgnav_token={TOKEN}"})
    assert page.status_code == 200 and "/static/app.js" in page.text


def test_scene_websocket_upgrade_needs_the_token(exposed) -> None:
    url = f"ws://127.0.0.1:{exposed.port}/scene"
    for headers in ({}, {"Cookie": "vgnav_token=wrong"}, {"Authorization": "Bearer nope"}):
        with pytest.raises(websockets.InvalidStatus) as refused:
            asyncio.run(_scene_messages(url, headers))
        assert refused.value.response.status_code in (401, 403)
    received = asyncio.run(_scene_messages(url, {"Cookie": f"vgnav_token={TOKEN}"}, seconds=3))
    assert received                                   # the scene's state came through the proxy


@pytest.fixture(scope="module")
def loopback(session, tmp_path_factory: pytest.TempPathFactory):
    """A loopback server (no token) with the viser scene, its data folder holding one frame file."""
    data = tmp_path_factory.mktemp("scene-data")
    shutil.copy(Path(__file__).resolve().parents[1] / "samples" / "sequence" / "frame_000000.npz", data / "one.npz")
    with running(session, scene=True, data_dir=data) as handle:
        yield handle, data


def test_viser_port_refuses_a_foreign_origin_and_accepts_its_own(loopback) -> None:
    handle, _ = loopback
    url = f"ws://127.0.0.1:{handle.scene_port}/"
    for foreign in ("http://attacker.example", f"http://attacker.example:{handle.scene_port}", "null",
                    f"http://127.0.0.1:{handle.scene_port + 7}", f"https://127.0.0.1:{handle.scene_port}"):
        assert _refused(url, origin=foreign) == 403, foreign
    for own in (f"http://127.0.0.1:{handle.scene_port}", f"http://localhost:{handle.scene_port}",
                f"http://127.0.0.1:{handle.port}", f"http://localhost:{handle.port}"):   # the scene's, the dashboard's
        assert asyncio.run(_scene_messages(url, {}, origin=own, seconds=2)), own    # viser sent the scene
    rebound = f"attacker.example:{handle.scene_port}"                       # DNS rebinding onto 127.0.0.1
    assert _refused(f"ws://{rebound}/", origin=f"http://{rebound}", host="127.0.0.1", port=handle.scene_port) == 403
    assert _refused(url, {"Origin": own}, origin=own) == 400                     # two Origin headers
    page = httpx.get(f"http://127.0.0.1:{handle.scene_port}/")
    assert page.status_code == 200 and "<html" in page.text.lower()              # viser's own page still loads
    assert httpx.get(f"http://127.0.0.1:{handle.scene_port}/",
                     headers={"Host": f"attacker.example:{handle.scene_port}"}).status_code == 403


def test_exposed_viser_port_needs_the_token_as_the_api_takes_it(exposed) -> None:
    port = exposed.scene_port
    url, own = f"ws://127.0.0.1:{port}/", f"http://127.0.0.1:{port}"
    for headers in ({}, {"Cookie": "vgnav_token=wrong"}, {"Authorization": "Bearer nope"}):
        assert _refused(url, headers, origin=own) == 401, headers
    assert _refused(url + "?token=wrong", origin=own) == 401
    assert _refused(url, {"Cookie": f"vgnav_token={TOKEN}"}, origin="http://attacker.example") == 403
    for where, headers in ((url, {"Cookie": f"vgnav_token={TOKEN}"}), (url, {"Authorization": f"Bearer {TOKEN}"}),
                           (url + f"?token={TOKEN}", {})):
        assert asyncio.run(_scene_messages(where, headers, origin=own, seconds=2)), (where, headers)
    assert httpx.get(f"http://127.0.0.1:{port}/").status_code == 401                 # the page too
    opened = httpx.get(f"http://127.0.0.1:{port}/?token={TOKEN}", headers={"accept": "text/html"})
    assert opened.status_code == 303 and opened.headers["location"] == "/"
    assert f"vgnav_token={TOKEN}" in opened.headers["set-cookie"] and "HttpOnly" in opened.headers["set-cookie"]
    assert httpx.get(f"http://127.0.0.1:{port}/", headers={"Cookie": f"vgnav_token={TOKEN}"}).status_code == 200


async def _open_through_the_scene(handle, paths: list[str], *, refused: bool = True) -> list[str]:
    """As a browser on the scene's own origin does over viser's websocket: type each path into Open path and
    click Open source; the text of the error box each refusal shows (`refused=False`: wait until each opened)."""
    frames, session = handle.scene.workbench.panels.frames, handle.scene.workbench.session
    found: dict[str, str] = {}
    shown: list[str] = []
    async with websockets.connect(f"ws://127.0.0.1:{handle.scene_port}/", subprotocols=[f"viser-v{viser.__version__}"],
                                  origin=f"http://127.0.0.1:{handle.scene_port}", max_size=None) as ws:
        async def messages() -> list[dict]:
            return bh.decode_frame(await asyncio.wait_for(ws.recv(), 30))

        await ws.send(msgspec.msgpack.encode({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
                                              "position": (0.0, 0.0, 5.0), "fov": 1.0, "near": 0.01, "far": 100.0,
                                              "image_height": 600, "image_width": 800, "look_at": (0.0, 0.0, 0.0),
                                              "up_direction": (0.0, 0.0, 1.0)}))    # viser's "client is here"
        while len(found) < 2:
            for m in await messages():
                label = (m.get("props") or {}).get("label")
                if label in ("Open path", "Open source"):
                    found[label] = m["uuid"]
        await asyncio.to_thread(until, lambda: handle.scene.server.get_clients(), 30)
        for path in paths:
            await ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": found["Open path"],
                                                  "updates": {"value": path}}))
            await asyncio.to_thread(until, lambda typed=path: frames.path.value == typed, 30)
            await ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": found["Open source"],
                                                  "updates": {"value": True}}))
            if not refused:
                await asyncio.to_thread(until, lambda typed=path: session.source_name == str(Path(typed).resolve()),
                                        60)
                continue
            text = ""
            while repr(path[:80]) not in text:
                for m in await messages():
                    for value in (m.get("updates") or {}).values():       # the error box's markdown
                        if isinstance(value, str) and 'data-testid="error"' in value:
                            text = html.unescape(re.sub(r"<[^>]+>", "", value))
            shown.append(text)
    return shown


def test_the_scene_opens_sources_only_from_the_data_folder(loopback, session, tmp_path: Path) -> None:
    handle, data = loopback
    secret = tmp_path / "secret.npz"
    shutil.copy(data / "one.npz", secret)                                   # a readable source, outside
    outside = [str(secret), str(tmp_path / "missing.npz"), "/etc/shadow", "/etc/no-such-file",
               "../" + secret.name, f"{data}/../{tmp_path.name}/{secret.name}"]
    shown = asyncio.run(_open_through_the_scene(handle, outside))
    assert session.source_name == "sample"
    neutral = {text.replace(repr(path[:80]), "PATH") for text, path in zip(shown, outside[:4], strict=False)}
    assert neutral == {"path PATH: not inside the data folder (give a path in it, or 'sample')"}, shown
    assert all("'..' is not allowed" in text for text in shown[4:]), shown
    for path in outside[:4]:                                                 # the REST API answers the same
        response = httpx.post(_base(handle) + "/api/source", json={"path": path})
        assert response.status_code == 400 and response.json()["detail"].replace(repr(path), "PATH") in neutral
    inside = str(data / "one.npz")                                          # absolute inside: both accept it
    asyncio.run(_open_through_the_scene(handle, [inside], refused=False))
    response = httpx.post(_base(handle) + "/api/source", json={"path": inside})
    assert response.status_code == 200 and response.json()["path"] == "one.npz" and session.source_name == "one.npz"
    reset(session)


def test_scene_uploads_land_in_the_data_folder_and_replace_nothing(session, tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    uploads = tmp_path / "data" / "uploads"
    uploads.mkdir(parents=True)
    (uploads / "kept.npz").write_bytes(b"precious")
    (uploads / "gone.npz").symlink_to(tmp_path / "outside.npz")                      # dangling
    frame = (Path(__file__).resolve().parents[1] / "samples" / "sequence" / "frame_000000.npz").read_bytes()
    with running(session, scene=True, data_dir="data") as handle:                   # relative, as serve's default
        frames = handle.scene.workbench.panels.frames
        for name in ("kept.npz", "gone.npz", "bad.npz", ".."):
            frames._uploaded(name, b"not a zip archive" if name == "bad.npz" else frame)
        assert session.source_name == "sample"
        frames._uploaded("new.npz", frame)
        assert session.source_name == str(uploads / "new.npz")
    assert (uploads / "kept.npz").read_bytes() == b"precious" and not (tmp_path / "outside.npz").exists()
    assert sorted(p.name for p in uploads.iterdir()) == ["gone.npz", "kept.npz", "new.npz"]
    assert (uploads / "new.npz").read_bytes() == frame
    reset(session)


def test_the_viser_shim_refuses_another_viser_version(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib

    import app.viser_shim as shim

    monkeypatch.setattr(viser, "__version__", "1.2.0")
    with pytest.raises(ImportError, match=r"written for viser 1\.1\.1, installed is 1\.2\.0"):
        importlib.reload(shim)
    monkeypatch.undo()
    importlib.reload(shim)


def test_a_clients_share_url_request_opens_nothing(exposed, monkeypatch: pytest.MonkeyPatch,
                                                   caplog: pytest.LogCaptureFixture) -> None:
    import viser._viser as viser_module

    opened: list[tuple] = []

    class RecordingTunnel:
        def __init__(self, *args, **kwargs) -> None:
            opened.append(args)
            raise AssertionError("a share tunnel was opened")

    monkeypatch.setattr(viser_module, "ViserTunnel", RecordingTunnel)
    request = msgspec.msgpack.encode({"type": "ShareUrlRequest"})
    url = f"ws://127.0.0.1:{exposed.port}/scene"
    with caplog.at_level("WARNING", logger="app.workbench"):
        received = asyncio.run(_scene_messages(url, {"Authorization": f"Bearer {TOKEN}"}, send=request,
                                               seconds=3))
    assert any("asked for a share URL: refused" in r.getMessage() for r in caplog.records)   # it was handled
    assert not any(b"ShareUrlUpdated" in m and b"https" in m for m in received)
    server = exposed.scene.server
    assert opened == [] and server._share_tunnel is None
    assert server.request_share_url() is None                      # the server-side entry point is off too


def test_a_generated_token_is_required_and_printed_in_the_url(session, tmp_path: Path) -> None:
    with running(session, host="0.0.0.0", data_dir=tmp_path) as handle:
        assert handle.token and len(handle.token) >= 24 and f"?token={handle.token}" in handle.url
        assert httpx.get(_base(handle) + "/api/health").status_code == 401
        assert httpx.get(_base(handle) + "/api/health", params={"token": handle.token}).status_code == 200


def test_default_server_listens_on_loopback_only(session, tmp_path: Path) -> None:
    others = local_addresses()
    if not others:
        pytest.skip("this machine has no address besides loopback")
    with running(session, data_dir=tmp_path, scene=True) as handle:
        assert handle.token is None and handle.url.startswith("http://127.0.0.1:")
        assert httpx.get(_base(handle) + "/api/health").status_code == 200
        for address in others:
            for port in (handle.port, handle.scene_port):
                with pytest.raises(OSError), socket.create_connection((address, port), timeout=2):
                    pass


def test_exposure_rules_and_busy_ports(session, tmp_path: Path) -> None:
    from app.rest.server import is_loopback

    assert [is_loopback(h) for h in ("127.0.0.1", "127.1.2.3", "::1", "localhost", "0.0.0.0", "::", "10.0.0.5",
                                     "myhost")] == [True, True, True, True, False, False, False, False]
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with running(session, port=port, data_dir=tmp_path) as first, running(session, port=port,
                                                                          data_dir=tmp_path) as second:
        assert first.port == port and second.port > port           # the next free port, as vgnav serve says
        assert httpx.get(_base(second) + "/api/health").status_code == 200


def test_loopback_server_refuses_foreign_hosts_and_cross_site_writes(session, tmp_path: Path) -> None:
    with running(session, data_dir=tmp_path) as handle:
        base = _base(handle)
        rebound = httpx.get(base + "/api/config", headers={"Host": f"attacker.example:{handle.port}"})
        assert rebound.status_code == 403                       # DNS rebinding onto 127.0.0.1
        for odd in (f"127.0.0.1:{handle.port}@attacker.example", f"127.0.0.1@attacker.example:{handle.port}",
                    f"127.0.0.1:{handle.port}/x", "127.0.0.1:port", f"127.0.0.1 :{handle.port}", ""):
            refused = httpx.get(base + "/api/config", headers={"Host": odd})      # issue 24 item 10: not host[:port]
            assert refused.status_code in (400, 403), (odd, refused.status_code)
        for fine in (f"127.0.0.1:{handle.port}", f"localhost:{handle.port}", "127.0.0.1", f"LOCALHOST:{handle.port}"):
            assert httpx.get(base + "/api/health", headers={"Host": fine}).status_code == 200, fine
        cross = httpx.patch(base + "/api/config", json={"planner": {"k_nav": 0.9}},
                            headers={"Origin": "http://attacker.example"})
        assert cross.status_code == 403 and session.config.planner.k_nav == 0.5
        form = httpx.post(base + "/api/import", content="k_nav: 0.9", headers={"Origin": "null",
                                                                               "content-type": "text/plain"})
        assert form.status_code == 403 and session.config.planner.k_nav == 0.5
        same = httpx.patch(base + "/api/config", json={"planner": {"k_nav": 0.6}},
                           headers={"Origin": f"http://127.0.0.1:{handle.port}"})
        assert same.status_code == 200 and session.config.planner.k_nav == 0.6
    reset(session)


@pytest.mark.parametrize("name", ["../evil.bag", "a/../../evil.bag", "/etc/passwd", "..", "a\\..\\b.bag",
                                  ".hidden.bag", "C:/x.bag", "a/./../b.bag", "ok/\x00.bag", "%2e%2e/x.bag/../.."])
def test_upload_names_with_traversal_are_refused(session, tmp_path: Path, name: str) -> None:
    data = tmp_path / "data"
    with running(session, data_dir=data, upload_limit_bytes=1 << 20) as handle:
        raw = httpx.post(_base(handle) + "/api/upload", params={"name": name}, content=b"x" * 10)
        multi = httpx.post(_base(handle) + "/api/upload", files=[("file", (name, b"x" * 10))])
    assert raw.status_code == 400 and multi.status_code == 400, (raw.text, multi.text)
    assert not (tmp_path / "evil.bag").exists() and not Path("/evil.bag").exists()
    assert [p for p in data.rglob("*") if p.is_file()] == []


def test_frame_paths_outside_the_data_folder_are_refused(session, tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    outside = tmp_path / "outside"
    outside.mkdir()
    (data / "link").symlink_to(outside, target_is_directory=True)
    with running(session, data_dir=data) as handle:
        for path in ("../outside", "/tmp", "link", "link/../..", "a/../../outside"):
            response = httpx.post(_base(handle) + "/api/source", json={"path": path})
            assert response.status_code == 400, (path, response.text)
        for path in ("/static/..%2f..%2fapp/rest/api.py", "/static/../app/rest/api.py",
                     "/static/%2e%2e/%2e%2e/pyproject.toml"):
            assert httpx.get(_base(handle) + path).status_code == 404
    assert session.source_name == "sample"


def _rss_bytes() -> int:
    with open(f"/proc/{os.getpid()}/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_upload_over_the_limit_fills_neither_memory_nor_disk(session, tmp_path: Path) -> None:
    data, limit, chunk = tmp_path / "data", 4 << 20, b"\0" * (1 << 20)

    def body(megabytes: int):
        for _ in range(megabytes):
            yield chunk

    with running(session, data_dir=data, upload_limit_bytes=limit) as handle:
        url = _base(handle) + "/api/upload"
        with socket.create_connection(("127.0.0.1", handle.port), timeout=10) as raw:   # 10 GiB announced
            raw.sendall(f"POST /api/upload?name=big.bag HTTP/1.1\r\nHost: 127.0.0.1:{handle.port}\r\n"
                        f"Content-Length: {10 << 30}\r\n\r\n".encode() + b"\0" * 1000)
            answer = b""
            while b"over the limit" not in answer and (part := raw.recv(4096)):     # headers and body may come apart
                answer += part
        assert answer.startswith(b"HTTP/1.1 413") and b"over the limit" in answer    # refused unread
        before = _rss_bytes()
        try:
            streamed = httpx.post(url, params={"name": "big.bag"}, content=body(256), timeout=60)
            status = streamed.status_code
        except (httpx.WriteError, httpx.RemoteProtocolError, httpx.ReadError):
            status = 413                                  # the server stopped reading and closed
        grown = _rss_bytes() - before
        multipart = httpx.post(url, files=[("file", ("big.bag", b"\0" * (limit + 1)))])
        ok = httpx.post(url, params={"name": "small.bin", "open": "false"}, content=b"\0" * 1000)
    assert status == 413 and multipart.status_code == 413
    assert grown < 64 << 20                               # 256 MiB were sent; far less was ever held
    files = [p for p in data.rglob("*") if p.is_file()]
    assert ok.status_code == 200 and files == [data / "small.bin"]
    assert sum(p.stat().st_size for p in files) == 1000
