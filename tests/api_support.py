"""Shared pieces of the API tests: a session on the shipped sample, an in-process client, a real server."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.rest.api import create_app
from app.session import Session
from core.config import Config
from core.io import open_source

BASE = "http://127.0.0.1"


def sample_session(state_dir: Path | None = None) -> Session:
    """A Session on the shipped 8-frame sample sequence."""
    return Session(open_source("sample", progress=False), source_name="sample", state_dir=state_dir)


@pytest.fixture(scope="module", name="session")
def module_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Session]:
    """One session on the sample for a test module (its worker is the slow part); import it to use it."""
    s = sample_session(tmp_path_factory.mktemp("state"))
    yield s
    s.close()


def reset(session: Session) -> None:
    """Back to the reference config on frame 0, and wait for its result."""
    if session.source_name != "sample":
        session.set_source(open_source("sample", progress=False), name="sample")
    session.set_config(Config())
    session.select_frame(0)
    session.wait(timeout=120)


def client_for(session: Session, data_dir: Path, **options) -> TestClient:
    """An in-process client of create_app(session) that talks as a loopback browser would."""
    return TestClient(create_app(session, data_dir=data_dir, **options), base_url=BASE)


def local_addresses() -> list[str]:
    """IPv4 addresses of this machine other than 127.0.0.0/8 (from its interfaces' routes)."""
    found: set[str] = set()
    try:
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.add(info[4][0])
    except OSError:
        pass
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("192.0.2.1", 9))         # TEST-NET-1: no packet is sent by a UDP connect
        found.add(probe.getsockname()[0])
    except OSError:
        pass
    finally:
        probe.close()
    return sorted(a for a in found if not a.startswith("127.") and a != "0.0.0.0")


@contextmanager
def running(session: Session, **options) -> Iterator:
    """app.rest.server.start_server(session, port=0 and scene=False unless given, ...) for the duration of a block."""
    from app.rest.server import start_server

    options.setdefault("scene", False)
    options.setdefault("port", 0)
    handle = start_server(session, **options)
    try:
        yield handle
    finally:
        handle.stop()
