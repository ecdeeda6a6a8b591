"""`vgnav run`: per-frame lines and summary, --json on stdout only, --frames slices, modes, user errors."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

import pytest

import app.cli as cli
from app.commands.run_cmd import frame_range
from app.results_json import ResultOut, frame_summary, result_to_dict
from core.config import Config
from core.io import open_source
from core.pipeline import Pipeline

Run = Callable[..., tuple[int, str, str]]


@pytest.fixture
def vgnav(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Run:
    """`vgnav ARGS...` through the real dispatcher -> (status, stdout, stderr)."""
    monkeypatch.setattr(cli, "COMMANDS", ("run",))

    def run(*argv: str) -> tuple[int, str, str]:
        status = cli.main([str(a) for a in argv])
        out = capsys.readouterr()
        return status, out.out, out.err
    return run


@pytest.fixture(scope="module")
def sample_result():
    """The reference pipeline's result on the first sample frame (what `vgnav run` must report)."""
    return Pipeline(Config()).run(open_source("sample")[0])


@pytest.mark.parametrize(("text", "expected"), [("2:5", [2, 3, 4]), (":2", [0, 1]), ("6:", [6, 7]), ("-1", [7]),
                                                ("3", [3]), ("-3:-1", [5, 6])])
def test_frame_range_is_a_python_slice(text: str, expected: list[int]) -> None:
    assert list(range(8))[frame_range(text)] == expected


@pytest.mark.parametrize("text", ["a:b", "1:2:3", "", "1.5"])
def test_frame_range_refuses_garbage(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="not a frame range"):
        frame_range(text)


def test_json_holds_one_object_with_frames_and_summary(vgnav: Run, sample_result) -> None:
    status, out, err = vgnav("run", "sample", "--frames", "0:2", "--json")
    assert status == 0
    report = json.loads(out)                           # exactly one JSON document on stdout
    assert set(report) == {"frames", "summary"}
    assert [f["index"] for f in report["frames"]] == [0, 1]
    first = report["frames"][0]
    assert {"index", "selected", "command", "timings"} <= set(first)
    assert first["selected"]["index"] == sample_result.selected.index
    assert first["command"]["v"] == pytest.approx(sample_result.command.v)
    assert first["command"]["w"] == pytest.approx(sample_result.command.w)
    assert set(first["timings"]) == set(sample_result.timings)
    summary = report["summary"]
    assert (summary["frames"], summary["ok"], summary["failed"], summary["mode"]) == (2, 2, 0, "VG")
    assert sum(summary["selections"].values()) == 2
    assert "2/2 frames" in err                         # progress goes to stderr


def test_text_lines_and_mode_override(vgnav: Run) -> None:
    status, out, _ = vgnav("run", "sample", "--frames", "-1", "--mode", "G")
    lines = out.strip().splitlines()
    assert status == 0 and len(lines) == 2
    last = len(open_source("sample")) - 1
    assert lines[0].startswith(f"frame {last:>5}") and " G " in lines[0] and "m/s" in lines[0]
    assert lines[1].startswith("summary: 1/1 frames in G-Nav")


def test_user_errors_exit_2_with_one_line(vgnav: Run, tmp_path) -> None:
    status, out, err = vgnav("run", tmp_path / "missing.bag")
    assert (status, out) == (2, "") and err.count("\n") == 1 and "missing.bag" in err
    status, out, err = vgnav("run", "sample", "--frames", "-30:-20")               # a leading minus is a value
    assert (status, out) == (2, "") and "selects no frame" in err
    status, out, err = vgnav("run", "sample", "--frames", "20:30")
    count = len(open_source("sample"))
    assert (status, out) == (2, "") and "selects no frame" in err and f"the source has {count} frame" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner:\n  k_nav: 3\n")
    status, _, err = vgnav("run", "sample", "--config", bad)
    assert status == 2 and "planner.k_nav" in err and "[0.5, 0.99]" in err


def test_result_json_matches_its_schema_and_is_strict_json(sample_result) -> None:
    data = result_to_dict(sample_result, surfaces=True)
    ResultOut.model_validate(data)                       # the API's response schema describes it
    json.dumps(data, allow_nan=False)                    # no NaN / Infinity leak into the JSON
    surface = data["surfaces"]["surface"]
    assert len(surface["mean"]) == len(surface["elevation"]) and len(surface["mean"][0]) == len(surface["azimuth"])
    lnps = data[data["lnps"]]["lnps"]
    assert data["selected"]["kind"] != "lnp" or lnps[data["selected"]["index"]]["cost"] == pytest.approx(
        min(item["cost"] for item in lnps))
    assert frame_summary(sample_result)["selected"] == data["selected"]
