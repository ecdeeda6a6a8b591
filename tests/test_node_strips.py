"""The reference preset's strip scores against the independent GPflow re-implementation of the node's visual steps
(benchmarks/node_visual_gpflow.py), on synthetic frames and at the plan where the mud12 trial enters mud.

Needs the GPflow venv (`bash scripts/install_gpflow.sh` makes .venv-gpflow/, or VGNAV_GPFLOW_PYTHON names one);
skipped with the reason without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from node_strips import WORLD, compare, node_inputs  # noqa: E402

GPFLOW = Path(os.environ.get("VGNAV_GPFLOW_PYTHON", ROOT / ".venv-gpflow" / "bin" / "python"))
needs_gpflow = pytest.mark.skipif(not GPFLOW.exists(), reason=f"no GPflow venv at {GPFLOW} (bash "
                                                              "scripts/install_gpflow.sh, or set VGNAV_GPFLOW_PYTHON)")


def _node(result, tmp_path: Path) -> dict:
    node_inputs(result, tmp_path / "inputs.npz")
    script = ROOT / "benchmarks" / "node_visual_gpflow.py"
    out = subprocess.run([str(GPFLOW), str(script), str(tmp_path / "inputs.npz")], capture_output=True, text=True,
                         check=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


@needs_gpflow
def test_synthetic_frames_score_as_the_node(frame, tmp_path):
    from core.pipeline import Pipeline
    from core.synthetic import Scene, make_frame

    for f in (frame, make_frame(Scene(mud_ahead=False), yaw=0.3)):
        result = Pipeline().run(f)
        node = _node(result, tmp_path)
        rows = compare(result, node)
        assert len(rows) == 11 and (result.n_gp.num_data, result.n_gp.num_inducing) == (node["n"], node["m"])
        assert max(r["difference"] for r in rows) <= 0.25
        assert all(r["ours_columns"] == r["node_columns"] for r in rows)


@pytest.mark.slow
@needs_gpflow
@pytest.mark.skipif(not WORLD.exists(), reason=f"no reference world at {WORLD}")
def test_mud12_plan_scores_as_the_node():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "node_strips.py"), "--gpflow", str(GPFLOW),
                          "--json"], capture_output=True, text=True, timeout=1800, cwd=ROOT)
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert out.returncode == 0, out.stderr[-2000:]
    assert summary["lnps"] and summary["max_difference"] <= 0.25
    assert summary["engine_n"] == summary["node_n"] and summary["engine_m"] == summary["node_m"]
