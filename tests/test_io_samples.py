"""The shipped samples: small, and the same frames in all three formats."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import app.cli
from core.io import open_source, sample_path

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def test_samples_fit_the_budget() -> None:
    total = sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file())
    assert total <= 10_000_000


def test_sample_opens_by_name_and_by_default() -> None:
    with open_source("sample") as named, open_source() as default:
        assert named.path == default.path == str(sample_path())
        assert len(named) == len(default) >= 5


@pytest.mark.parametrize("name", ["sample_ros1.bag", "sample_ros2"])
def test_bags_hold_the_sequence_frames(name: str) -> None:
    with open_source("sample") as sequence, open_source(SAMPLES / name, progress=False) as bag:
        assert len(bag) == len(sequence)
        np.testing.assert_allclose(bag.stamps, sequence.stamps, rtol=0, atol=1e-9)
        for i in (0, len(bag) - 1):
            want, got = sequence[i], bag[i]
            for field in ("lidar_points", "rgb", "depth", "labels", "intrinsics", "goal"):
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
            np.testing.assert_allclose(got.pose, want.pose, rtol=0, atol=1e-12)
            assert got.meta["lidar_shape"] == want.meta["lidar_shape"] == [16, 1800]
        report = bag.describe()
    assert report["extrinsics"]["lidar"]["source"] == "tf_static" and not report["warnings"]


def test_vgnav_frames_json_on_the_sample_bag(capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(app.cli, "COMMANDS", ("frames",))
    assert app.cli.main(["frames", str(SAMPLES / "sample_ros1.bag"), "--json"]) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert report["frames"] >= 5 and report["streams"]["lidar"]["topic"] == "/mid/points"
    assert report["frame"]["lidar_shape"] == [16, 1800] and "indexing sample_ros1.bag" in err
