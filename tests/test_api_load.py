"""A short run of benchmarks/bench_api_load.py: pollers and writers at once, no errors, memory bounded."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bench_api_load import run_load


@pytest.mark.slow
def test_short_load_has_no_errors() -> None:
    report = run_load(pollers=4, writers=1, seconds=3.0)
    assert report["errors"] == 0, report["first_errors"]
    assert report["requests"]["poll"] > 10 and report["requests"]["write"] > 2
    assert report["rss_mb"]["max"] < 2048
