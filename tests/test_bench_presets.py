"""vgnav bench --presets: the VG frame of each preset measured alternately (no timing is asserted)."""

from __future__ import annotations

from app.benchmark import compare_vg_frames
from app.cli import main
from core.presets import preset_config
from core.synthetic import make_frame


def test_compare_measures_each_preset_with_its_own_stages():
    out = compare_vg_frames(make_frame(), {"reference": preset_config("reference"),
                                           "evidence": preset_config("evidence")}, repeats=2, warmup=0)
    assert out["ratios"]["reference"] == 1.0 and out["ratios"]["evidence"] > 0.0
    assert "n_sgp" in out["reference"]["stages"] and "n_sgp" not in out["evidence"]["stages"]
    assert {"ground", "memory", "evidence"} <= set(out["evidence"]["stages"])
    assert out["evidence"]["spread"][0] <= out["evidence"]["vg_frame"] <= out["evidence"]["spread"][1]


def test_an_unknown_preset_is_one_line_and_exit_2(capsys):
    assert main(["bench", "--presets", "reference,nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["vgnav bench: unknown preset 'nope' (known: reference, before_issue22, evidence)"]
