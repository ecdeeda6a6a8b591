"""Uploads the workbench cannot read answer 4xx and leave nothing in the data folder; an upload never replaces what
the folder holds; GET /api/data lists links leading out of the folder without following them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from api_support import client_for, module_session, reset  # noqa: F401  (module_session is the `session` fixture)
from test_io_bags import tiny_frame, write_frames
from test_io_errors import BAD_FILES, refuse


@pytest.fixture
def data(tmp_path: Path) -> Path:
    """An empty data folder."""
    folder = tmp_path / "data"
    folder.mkdir()
    return folder


@pytest.fixture
def client(session, data: Path):
    """A client of a fresh app over the shared session."""
    reset(session)
    return client_for(session, data, upload_limit_bytes=1 << 20)


def _raw(client, name: str, content: bytes):
    return client.post("/api/upload", params={"name": name}, content=content,
                       headers={"content-type": "application/octet-stream"})


@pytest.mark.parametrize(("name", "content", "needle"), BAD_FILES, ids=[case[0] for case in BAD_FILES])
def test_a_file_the_workbench_cannot_read_is_refused_and_not_kept(client, session, data: Path, name: str,
                                                                  content: bytes, needle: str) -> None:
    response = _raw(client, name, content)
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    assert detail.startswith(f"name {name!r}: file data/{name}: ") and needle in detail, detail
    assert list(data.iterdir()) == []                    # no file, no staging folder
    assert session.source_name == "sample"


def test_a_bag_folder_with_broken_metadata_is_refused_and_not_kept(client, data: Path, tmp_path: Path) -> None:
    bag = write_frames([tiny_frame(0)], tmp_path / "b2", "sqlite3")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [5\n  : : :\n")
    files = [("file", (f"b2/{p.name}", p.read_bytes())) for p in sorted(bag.iterdir())]
    response = client.post("/api/upload", files=files)
    assert response.status_code == 422, response.text
    assert "metadata.yaml is not valid YAML" in response.json()["detail"]
    assert list(data.iterdir()) == []


def test_an_upload_the_os_refuses_to_read_is_refused(client, data: Path, monkeypatch) -> None:
    refuse(monkeypatch, "open", lambda p, mode="r", *_: p.name == "scan.pcd" and "r" in mode)   # as chmod 000
    response = _raw(client, "scan.pcd", b"anything")
    assert response.status_code == 422 and "cannot read: Permission denied" in response.json()["detail"]
    assert list(data.iterdir()) == []


def test_an_upload_never_replaces_an_entry_of_the_same_name(client, session, data: Path) -> None:
    good = bytes(16 * 30)
    (data / "scan.bin").write_bytes(b"mine" * 4)
    (data / "gone.bin").symlink_to(data / "nowhere")      # a dangling link is an entry too
    assert _raw(client, "scan.bin", good).status_code == 409
    assert _raw(client, "scan.bin", b"bad").status_code == 409
    assert _raw(client, "gone.bin", good).status_code == 409
    assert (data / "scan.bin").read_bytes() == b"mine" * 4
    assert (data / "gone.bin").is_symlink() and os.readlink(data / "gone.bin") == str(data / "nowhere")
    response = _raw(client, "new.bin", good)
    assert response.status_code == 200 and session.source_name == "new.bin"
    assert sorted(p.name for p in data.iterdir()) == ["gone.bin", "new.bin", "scan.bin"]


def test_data_listing_does_not_follow_links_out_of_the_folder(client, data: Path) -> None:
    (data / "root").symlink_to("/", target_is_directory=True)
    (data / "loop").symlink_to(data / "loop")
    (data / "seq").mkdir()
    (data / "seq" / "1.bin").write_bytes(bytes(32))
    (data / "seq" / "up").symlink_to("/", target_is_directory=True)
    (data / "inner").symlink_to(data / "seq", target_is_directory=True)
    response = client.get("/api/data")
    assert response.status_code == 200, response.text
    assert response.json() == [
        {"name": "inner", "folder": True, "bytes": 32, "openable": True},
        {"name": "loop", "folder": False, "bytes": 0, "openable": False},
        {"name": "root", "folder": False, "bytes": 0, "openable": False},
        {"name": "seq", "folder": True, "bytes": 32, "openable": True},
    ]
