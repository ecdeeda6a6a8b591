"""`vgnav bench`: the conditions it records, the loaded run beside a busy process, the GPflow comparison's errors."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from app.benchmark import MEASURES, busy_neighbour, gpflow_compare
from app.cli import main
from core.config import Config
from core.errors import VGNavError
from core.synthetic import make_frame


def _cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])   # utime + stime


def test_the_busy_neighbour_spins_during_the_block_and_is_gone_after():
    with busy_neighbour() as proc:
        start = _cpu_ticks(proc.pid)
        while _cpu_ticks(proc.pid) - start < 5:    # it burns CPU (5 ticks = 50 ms at 100 Hz), no sleep needed
            assert proc.poll() is None
    assert proc.returncode is not None
    assert not Path(f"/proc/{proc.pid}").exists()     # killed and reaped


def test_bench_json_records_conditions_and_loaded_ratios(capsys):
    before = torch.get_num_threads()
    assert main(["bench", "--repeats", "1", "--loaded", "--json"]) == 0
    assert torch.get_num_threads() == before                       # the caller's thread count is given back
    out = json.loads(capsys.readouterr().out)
    for key in MEASURES:
        assert out[key] > 0 and out[f"loaded.{key}"] > 0
        assert out[f"loaded_ratio.{key}"] == pytest.approx(out[f"loaded.{key}"] / out[key])
    cond = out["conditions"]
    assert cond["usable_cores"] == len(os.sched_getaffinity(0))
    assert cond["torch_threads"] == Config().engine.threads      # the config's default thread count
    assert cond["omp_wait_policy"] == os.environ["OMP_WAIT_POLICY"] == "PASSIVE"   # conftest imports app first
    assert len(cond["load_average"]) == 3 and "loaded_conditions" in out


def test_gpflow_without_gpflow_says_how_to_get_it(tmp_path):
    with pytest.raises(VGNavError, match="install_gpflow.sh"):
        gpflow_compare(str(tmp_path / "no-python"), make_frame(), Config(), repeats=1)
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\necho 'ModuleNotFoundError: No module named gpflow' >&2\nexit 1\n")
    fake.chmod(0o755)
    with pytest.raises(VGNavError, match="GPflow run failed: ModuleNotFoundError: No module named gpflow"):
        gpflow_compare(str(fake), make_frame(), Config(), repeats=1)


def test_bench_measures_the_preset_asked_for():
    """--preset before_issue22 fits the G-SGP on every third LiDAR column (its azimuth stride), the default on every
    return."""
    from app.benchmark import format_report, run

    node, before = run(repeats=1), run(repeats=1, preset="before_issue22")
    assert node["machine"]["preset"] == "reference" and before["machine"]["preset"] == "before_issue22"
    assert 2 * before["n_g"] < node["n_g"]
    assert "preset before_issue22" in format_report(before)
