"""What a world file may make the loader read (issue 24 items 3 and 4): a heightmap's size is checked from its
header before a pixel is decoded, and a world from the network names files in the data folder only, refused with
the same words whether a file outside exists or not."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from world_files_support import heightmap_world, png

import app.cli as cli
from core.errors import ConfigError
from core.sim.gazebo import import_world

ROOT = Path(__file__).resolve().parents[1]


def _describe(capsys, world: Path) -> tuple[int, list[str]]:
    rc = cli.main(["sim", "--world", str(world), "--describe"])
    return rc, capsys.readouterr().err.splitlines()


@pytest.mark.parametrize("side", [100_000, 12_000])
def test_a_heightmap_over_the_pixel_limit_is_one_line_from_its_header(tmp_path, capsys, monkeypatch, side) -> None:
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    png(tmp_path / "maps" / "h.png", side, side, pixels=False)       # only the header: it is never decoded
    rc, err = _describe(capsys, heightmap_world(tmp_path / "w.world", "maps/h.png"))
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("vgnav sim: error: ") and f"{side} x {side} px" in err[0] and "over the limit" in err[0]


def test_a_heightmap_within_the_limit_reads_as_before(tmp_path) -> None:
    png(tmp_path / "maps" / "h.png", 65, 33)
    grid = import_world(heightmap_world(tmp_path / "w.world", "maps/h.png")).terrain
    assert grid.z.shape == (33, 65) and float(np.abs(grid.z).max()) == 0.0


def _peak_growth_mb(code: str) -> dict:
    """Run `code` in a fresh interpreter that prints {"before": VmHWM kB, ...}; its JSON line."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


PEAK = "def peak():\n    return int(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')).split()[1])\n"


def test_describe_refuses_a_12000_px_png_with_no_memory_spike(tmp_path) -> None:
    """The issue's case: a 140 KB PNG of 12000 x 12000 px; the process's peak memory grows by under 100 MB."""
    world = heightmap_world(tmp_path / "w.world", str(png(tmp_path / "maps" / "h.png", 12_000, 12_000)))
    code = PEAK + (
        "import json, sys\nimport app.cli as cli, core.sim.gazebo, cv2\nbefore = peak()\n"
        f"rc = cli.main(['sim', '--world', {str(world)!r}, '--describe'])\n"
        "print(json.dumps({'rc': rc, 'growth_mb': (peak() - before) / 1024}))\n")
    result = _peak_growth_mb(code)
    assert result["rc"] == 2 and result["growth_mb"] < 100, result


def test_post_tune_refuses_a_12000_px_png_with_no_memory_spike(tmp_path) -> None:
    """The same world through POST /api/tune (a server's session in a fresh process): 422, under 100 MB more."""
    data = tmp_path / "data"
    png(data / "maps" / "h.png", 12_000, 12_000)
    heightmap_world(data / "w.world", "maps/h.png")
    code = PEAK + (
        "import json, sys\nsys.path.insert(0, 'tests')\nfrom pathlib import Path\n"
        "from api_support import client_for, sample_session\nimport core.sim.gazebo, cv2\n"
        f"session = sample_session(Path({str(tmp_path / 'state')!r}))\nsession.wait(timeout=120)\n"
        f"client = client_for(session, Path({str(data)!r}))\nbefore = peak()\n"
        "r = client.post('/api/tune', json={'params': ['planner.k_nav=0.5:0.9'], 'world': 'w.world', 'budget': 1, "
        "'seeds': 1, 'scenarios': ['paper_hsg']})\n"
        "growth = (peak() - before) / 1024\n"
        "print(json.dumps({'status': r.status_code, 'detail': r.json()['detail'], 'growth_mb': growth}))\n"
        "session.close()\n")
    result = _peak_growth_mb(code)
    assert result["status"] == 422 and "12000 x 12000 px" in result["detail"] and result["growth_mb"] < 100, result


# -- the files a world from the network may name ------------------------------------------------------------------
@pytest.fixture
def data(tmp_path) -> Path:
    folder = tmp_path / "data"
    png(folder / "maps" / "h.png", 65, 65)
    png(tmp_path / "outside" / "real.png", 65, 65)            # a PNG that exists outside the data folder
    (tmp_path / "outside" / "notes.txt").write_text("not an image")
    return folder


def _rule(data: Path):
    from app.source_paths import world_file_rule

    return world_file_rule(data)


def test_a_world_from_the_network_reads_its_own_heightmap_in_the_data_folder(data) -> None:
    from core.sim.world import load_world

    world = load_world(heightmap_world(data / "ok.world", "maps/h.png"), files=_rule(data))
    assert world.grid.z.shape == (65, 65)


@pytest.mark.parametrize("outside", ["outside/real.png", "outside/notes.txt", "outside/missing.png", "/etc/passwd",
                                     "/no/such/file.png"])
def test_a_heightmap_outside_the_data_folder_is_refused_with_the_same_words_exists_or_not(data, outside) -> None:
    from core.sim.world import load_world

    uri = outside if outside.startswith("/") else str(data.parent / outside)
    for given in (uri, f"file://{uri}"):
        with pytest.raises(ConfigError) as caught:
            load_world(heightmap_world(data / "probe.world", given), files=_rule(data))
        message = str(caught.value).replace(given, "URI").replace(uri, "URI").replace(str(data), "DATA")
        assert message == "DATA/probe.world: model 'terrain' <heightmap><uri> URI: not inside the data folder (a " \
                          "world from the network names files in it only)", message


def test_a_relative_heightmap_leading_out_is_refused(data) -> None:
    from core.sim.world import load_world

    with pytest.raises(ConfigError, match="'..' is not allowed"):
        load_world(heightmap_world(data / "probe.world", "../outside/real.png"), files=_rule(data))


def test_a_yaml_world_naming_an_sdf_world_outside_is_refused(data, tmp_path) -> None:
    import yaml

    from core.sim.world import DEFAULT_WORLD, load_world

    spec = yaml.safe_load(DEFAULT_WORLD.read_text())
    for outside in (str(heightmap_world(tmp_path / "outside" / "real.world", str(tmp_path / "outside" / "real.png"))),
                    str(tmp_path / "outside" / "none.world")):
        spec["gazebo"] = {"world_file": outside}
        (data / "probe.yaml").write_text(yaml.safe_dump(spec))
        with pytest.raises(ConfigError) as caught:
            load_world(data / "probe.yaml", files=_rule(data))
        assert str(caught.value).endswith(f"gazebo.world_file {outside}: not inside the data folder (a world from "
                                          "the network names files in it only)"), caught.value


def test_post_tune_with_a_world_probing_outside_is_the_same_422(tmp_path, data) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from api_support import client_for, sample_session

    session = sample_session(tmp_path / "state")
    try:
        client = client_for(session, data)
        details = set()
        for uri in ("/etc/passwd", "/no/such/file.png", str(data.parent / "outside" / "real.png")):
            heightmap_world(data / "probe.world", uri)
            r = client.post("/api/tune", json={"params": ["planner.k_nav=0.5:0.9"], "world": "probe.world",
                                               "budget": 1, "seeds": 1})
            assert r.status_code == 422, r.text
            details.add(r.json()["detail"].replace(uri, "URI"))
        assert len(details) == 1 and "not inside the data folder" in details.pop()
    finally:
        session.close()
