"""app/source_paths.confine_source: the one rule for paths a client may open (REST and the scene's Open path)."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.source_paths import NAME_MAX, SourcePathRefused, confine_source


@pytest.fixture
def data(tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    (folder / "runs").mkdir(parents=True)
    (folder / "runs" / "a.bag").write_bytes(b"")
    return folder


def test_relative_and_absolute_paths_inside_resolve_to_the_same_file(data: Path) -> None:
    assert confine_source("runs/a.bag", data) == (data / "runs" / "a.bag").resolve()
    assert confine_source(str(data / "runs" / "a.bag"), data) == (data / "runs" / "a.bag").resolve()


@pytest.mark.parametrize("path", ["", "../x", "runs/../../x", "/etc/shadow", ".incoming-1/a.bag", "a\\b", "a\x00b"])
def test_paths_that_leave_or_hide_are_refused(data: Path, path: str) -> None:
    with pytest.raises(SourcePathRefused):
        confine_source(path, data)


def test_a_name_longer_than_the_file_system_allows_is_refused_not_an_os_error(data: Path) -> None:
    confine_source("x" * NAME_MAX, data)                          # the longest name: a path (that does not exist)
    for path in ("0" * (NAME_MAX + 1), f"runs/{'é' * (NAME_MAX // 2 + 1)}"):   # bytes, not characters, count
        with pytest.raises(SourcePathRefused, match=f"over {NAME_MAX} bytes"):
            confine_source(path, data)
