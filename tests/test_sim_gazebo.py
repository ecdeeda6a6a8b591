"""Gazebo SDF worlds in the simulator: each import rule on a small hand-written world, then the shared worlds."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

import app.cli as cli
from core.config import Config
from core.errors import ConfigError
from core.sim.gazebo import import_world, load_gazebo_world
from core.sim.simulator import scene_for
from core.sim.world import load_world, world_from_dict

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "worlds" / "grass_mud"
GAZEBO = SHARED / "gazebo"
needs_shared = pytest.mark.skipif(not (GAZEBO / "postoffice_with_mud12.world").is_file(),
                                  reason="the reference's worlds are kept outside the project (../shared/worlds)")

GROUND = """<model name='ground'><static>1</static><link name='link'><collision name='c'><geometry>
  <plane><normal>0 0 1</normal><size>40 40</size></plane></geometry></collision></link></model>"""


def _box(name: str, size: str, pose: str, material: str = "") -> str:
    script = f"<visual name='v'><material><script><name>{material}</name></script></material></visual>" \
        if material else ""
    return (f"<model name='{name}'><static>1</static><pose>{pose}</pose><link name='link'><collision name='c'>"
            f"<geometry><box><size>{size}</size></box></geometry></collision>{script}</link></model>")


def _world(tmp_path: Path, body: str, *, state: str = "", name: str = "w.world") -> Path:
    path = tmp_path / name
    path.write_text(f"<?xml version='1.0'?><sdf version='1.6'><world name='default'>{body}"
                    f"{f'<state world_name={chr(39)}default{chr(39)}>{state}</state>' if state else ''}"
                    "</world></sdf>")
    return path


def _down(scene, x: float, y: float, z0: float = 5.0) -> float:
    """Height (m) where a downward ray from (x, y, z0) first hits the scene."""
    hit = scene.cast(np.array([[x, y, z0, 0.0, 0.0, -1.0]], dtype=np.float32))
    return z0 - float(hit["t_hit"][0])


def test_state_pose_overrides_the_models_own(tmp_path):
    path = _world(tmp_path, GROUND + _box("b", "1 1 1", "5 5 0 0 0 0"),
                  state="<model name='b'><pose>-2 3 0.5 0 0 0.3</pose></model>")
    (solid,) = import_world(path).solids
    assert solid.model_pose == (-2.0, 3.0, 0.5, 0.0, 0.0, 0.3)
    assert np.allclose(solid.vertices.mean(0), (-2.0, 3.0, 0.5))
    scene = scene_for(load_gazebo_world(path), Config())
    hit = scene.cast(np.array([[-6.0, 3.0, 0.5, 1.0, 0.0, 0.0], [2.0, 5.0, 0.5, 1.0, 0.0, 0.0]], dtype=np.float32))
    assert float(hit["t_hit"][0]) == pytest.approx(4.0 - 0.5 / math.cos(0.3), abs=1e-4)   # the state's pose
    assert float(hit["t_hit"][1]) > 10.0                                                   # not the model's own


def test_tilted_box_corners_in_the_world_frame(tmp_path):
    # Box 2 x 1 x 0.4 at (1, 2, 3), roll 90 deg then yaw 90 deg: R = Rz(90) Rx(90) sends the local corner
    # (x, y, z) to Rz(90) (x, -z, y) = (z, x, y); so corners are (1 +- 0.2, 2 +- 1, 3 +- 0.5).
    path = _world(tmp_path, GROUND + _box("b", "2 1 0.4", f"1 2 3 {math.pi / 2} 0 {math.pi / 2}"))
    (solid,) = import_world(path).solids
    expected = {(1 + sz * 0.2, 2 + sx * 1.0, 3 + sy * 0.5) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)}
    got = {tuple(np.round(v, 9) + 0.0) for v in solid.vertices}
    assert got == {tuple(np.round(v, 9) + 0.0) for v in expected}


def test_downward_ray_and_robot_ground_on_a_pitched_box(tmp_path):
    # Box 4 x 4 x 0.2 at z 0.05, pitch 0.1 rad: the top's point at local (u, 0, 0.1) lies at world
    # x = u cos p + 0.1 sin p, z = 0.05 - u sin p + 0.1 cos p (Ry(p): x' = x c + z s, z' = -x s + z c).
    p = 0.1
    world = load_gazebo_world(_world(tmp_path, GROUND + _box("mud_box", "4 4 0.2", f"0 0 0.05 0 {p} 0")))
    scene = scene_for(world, Config())
    for u in (-1.0, 0.0, 1.0):
        x, z = u * math.cos(p) + 0.1 * math.sin(p), 0.05 - u * math.sin(p) + 0.1 * math.cos(p)
        assert float(world.height(x, 0.3)) == pytest.approx(z, abs=1e-6)
        assert _down(scene, x, 0.3) == pytest.approx(z, abs=1e-5)
        assert bool(world.in_mud(x, 0.3))
    gx, _ = world.gradient(0.0, 0.3)
    assert float(gx) == pytest.approx(-math.tan(p), abs=1e-4)
    assert not bool(world.in_mud(3.0, 0.3)) and float(world.height(3.0, 0.3)) == 0.0


def test_camera_hits_on_box_tops_are_mud_by_the_patch_planes_as_by_downward_rays(tmp_path):
    # A tilted box overlapping a flat one, and a grass box: with a hit's height the patches' top planes decide
    # (no rays cast); the robot's query casts a ray down. Both agree away from the tops' edges (3 cm: from above
    # a tilted box also shows its side, a sliver 0.2 sin(0.08) = 1.6 cm wide, that rays find and planes do not).
    body = (GROUND + _box("mud_box", "4 4 0.2", "0 0 0.05 0.05 -0.08 0.4") + _box("mud_box_2", "3 3 0.2", "2 1 0 0 0 0")
            + _box("crate", "1 1 0.5", "-1 -1 0.25 0 0 0", "Gazebo/Grey"))
    world = load_gazebo_world(_world(tmp_path, body))
    assert world.spec.mud.patches[0].pitch_rad == pytest.approx(-0.08, abs=1e-9)
    x, y = np.meshgrid(np.linspace(-4, 5, 181), np.linspace(-4, 4, 161))
    x, y = x.ravel(), y.ravel()
    ground = world.height(x, y)
    by_planes = world.in_mud(x, y, ground)
    top, mud, _ = world._tops(x, y)
    by_rays = mud & (ground <= top + 1e-3)
    edge = np.zeros(x.shape, dtype=bool)
    for dx, dy in ((0.03, 0), (-0.03, 0), (0, 0.03), (0, -0.03)):                # a top's edge: its height jumps
        t, m, _ = world._tops(x + dx, y + dy)
        edge |= (m != mud) | ~np.isclose(t, top, atol=0.01)
    assert by_rays.sum() > 1000 and edge.mean() < 0.05
    assert np.array_equal(by_planes[~edge], by_rays[~edge])
    assert world.in_mud(-1.0, -1.0, float(world.height(-1.0, -1.0)))
    assert not world.in_mud(-1.0, -1.0, 0.5)                          # a hit above the box's top (the crate's)


def test_lidar_ray_hits_a_cylinder_at_the_expected_range(tmp_path):
    cylinder = ("<model name='post'><static>1</static><pose>5 0 1 0 0 0</pose><link name='l'><collision name='c'>"
                "<geometry><cylinder><radius>0.5</radius><length>2</length></cylinder></geometry></collision>"
                "</link></model>")
    world = load_gazebo_world(_world(tmp_path, GROUND + cylinder))
    scene = scene_for(world, Config())
    hit = scene.cast(np.array([[0.0, 0.0, 0.5, 1.0, 0.0, 0.0]], dtype=np.float32))
    assert float(hit["t_hit"][0]) == pytest.approx(4.5, abs=0.01)       # 24-gon: within r (1 - cos(7.5 deg))
    assert int(hit["geometry_ids"][0]) == scene.trunk_id
    assert float(world.trunk_clearance(3.0, 0.0)) == pytest.approx(1.5, abs=0.02)   # hull edges: a bit less
    assert float(world.trunk_clearance(5.0, 0.0)) < 0


def _heightmap_world(tmp_path: Path, pixels: np.ndarray, size: str = "8 4 2", pos: str = "1 -1 -0.1") -> Path:
    (tmp_path / "maps").mkdir()
    assert cv2.imwrite(str(tmp_path / "maps" / "h.png"), pixels)
    terrain = (f"<model name='terrain'><static>1</static><link name='link'><collision name='c'><geometry><heightmap>"
               f"<uri>maps/h.png</uri><size>{size}</size><pos>{pos}</pos></heightmap></geometry></collision>"
               "</link></model>")
    return _world(tmp_path, terrain)


@pytest.mark.parametrize("dtype", [np.uint16, np.uint8])
def test_heightmap_height_at_pixels(tmp_path, dtype):
    top = np.iinfo(dtype).max
    pixels = (np.random.default_rng(0).random((5, 5)) * top).astype(dtype)
    pixels[2, 3] = top
    grid = import_world(_heightmap_world(tmp_path, pixels)).terrain
    assert grid.source["bit_depth"] == 8 * np.dtype(dtype).itemsize
    for i in range(5):
        for j in range(5):
            # Gazebo: column j at x = pos_x - size_x / 2 + j size_x / (n - 1), row i (from the image's top) at
            # y = pos_y + size_y / 2 - i size_y / (n - 1); z = pos_z + size_z * pixel / max.
            x, y = 1 - 4 + j * 8 / 4, -1 + 2 - i * 4 / 4
            assert float(grid.height(x, y)) == pytest.approx(-0.1 + 2 * float(pixels[i, j]) / top, abs=1e-9)
    assert grid.bounds == (-3.0, 5.0, -3.0, 1.0)
    scene = scene_for(load_gazebo_world(tmp_path / "w.world"), Config())
    for i, j in ((0, 0), (2, 3), (4, 1), (1, 4)):
        expected = -0.1 + 2 * float(pixels[i, j]) / top
        assert _down(scene, 1 - 4 + j * 2.0, 1 - i * 1.0) == pytest.approx(expected, abs=1e-5)


def test_heightmap_scales_its_brightest_pixel_to_size_z(tmp_path):
    pixels = np.array([[0, 50], [100, 100]], dtype=np.uint8)
    grid = import_world(_heightmap_world(tmp_path, pixels, size="2 2 3", pos="0 0 0")).terrain
    assert float(grid.height(-1.0, -1.0)) == pytest.approx(3.0)           # bottom-left: pixel 100 = the max
    assert float(grid.height(1.0, 1.0)) == pytest.approx(1.5)             # top-right: 50 / 100 of size_z


def _model_dir(root: Path, name: str, sdf: str) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "model.config").write_text(f"<?xml version='1.0'?><model><name>{name}</name><sdf version='1.6'>"
                                         "model.sdf</sdf></model>")
    (folder / "model.sdf").write_text(f"<?xml version='1.0'?><sdf version='1.6'>{sdf}</sdf>")
    return folder


def _include(uri: str, name: str, pose: str) -> str:
    return f"<include><uri>{uri}</uri><name>{name}</name><pose>{pose}</pose></include>"


def test_include_resolves_model_uri_in_the_model_path_and_gazebo_model_path(tmp_path, monkeypatch):
    models = tmp_path / "models"
    _model_dir(models, "crate", _box("crate", "1 2 3", "9 9 9 0 0 0"))
    path = _world(tmp_path, GROUND + _include("model://crate", "crate_1", "4 0 1.5 0 0 0"))
    imported = import_world(path, model_path=(f"/nowhere:{models}",))
    (solid,) = imported.solids
    assert solid.name == "crate_1" and solid.model_pose[:3] == (4.0, 0.0, 1.5)
    assert np.allclose(solid.vertices.min(0), (3.5, -1.0, 0.0)) and imported.skipped == []
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(models))
    world = load_gazebo_world(path)
    assert [s.name for s in world.imported.solids] == ["crate_1"]
    assert _down(scene_for(world, Config()), 4.2, 0.5) == pytest.approx(3.0, abs=1e-5)     # the crate's top


def test_mesh_through_trimesh_scaled_and_posed(tmp_path):
    folder = _model_dir(tmp_path / "models", "rock", "<model name='rock'><static>1</static><link name='l'>"
                        "<collision name='c'><geometry><mesh><uri>model://rock/meshes/rock.stl</uri>"
                        "<scale>2 2 2</scale></mesh></geometry></collision></link></model>")
    (folder / "meshes").mkdir()
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(str(folder / "meshes" / "rock.stl"))
    path = _world(tmp_path, GROUND + _include("model://rock", "rock", "3 4 1 0 0 0"))
    world = load_gazebo_world(path, model_path=(str(tmp_path / "models"),))
    (solid,) = world.imported.solids
    assert solid.shape == "mesh" and solid.size == pytest.approx([2.0, 2.0, 2.0])
    assert _down(scene_for(world, Config()), 3.0, 4.0) == pytest.approx(2.0, abs=1e-5)


def test_unresolved_models_are_left_out_with_one_warning_each_unless_a_stand_in_covers_them(tmp_path):
    bad_mesh = ("<model name='statue'><link name='l'><collision name='c'><geometry><mesh><uri>meshes/gone.dae"
                "</uri></mesh></geometry></collision></link></model>")
    path = _world(tmp_path, GROUND + _include("model://mailbox", "Mailbox", "1 1 0 0 0 0")
                  + _include("model://construction_barrel", "barrel", "2 2 0 0 0 0") + bad_mesh)
    lines: list[str] = []
    imported = import_world(path, warn=lines.append)
    assert [s["name"] for s in imported.skipped] == ["Mailbox", "statue"]
    assert len(lines) == 2 and "model://mailbox found nowhere" in lines[0] and "gone.dae" in lines[1]
    (barrel,) = imported.solids                                          # the shipped stand-in
    assert barrel.shape == "cylinder" and barrel.size == [0.30, 1.19] and barrel.cls == "obstacle"
    assert barrel.vertices[:, 2].min() == pytest.approx(0.0) and barrel.vertices[:, 2].max() == pytest.approx(1.19)
    mine = tmp_path / "stand_ins.yaml"
    mine.write_text("stand_ins:\n  - match: 'model://mailbox'\n    shapes: [{shape: box, size_m: [0.5, 0.5, 1.2], "
                    "pose: [0, 0, 0.6, 0, 0, 0]}]\n")
    covered = import_world(path, stand_ins=mine)
    assert [s["name"] for s in covered.skipped] == ["statue"]
    assert {s.name: s.shape for s in covered.solids} == {"Mailbox": "box", "barrel": "cylinder"}
    mine.write_text(mine.read_text() + "classes: {names: {'barr*': tree}, default: sign}\n")
    classes = {s.name: s.cls for s in import_world(path, stand_ins=mine).solids}
    assert classes == {"Mailbox": "sign", "barrel": "tree"}


def test_a_mesh_that_will_not_load_is_left_out_naming_the_file(tmp_path):
    (tmp_path / "junk.stl").write_text("junk")
    (tmp_path / "barrel.dae").write_text("<?xml version='1.0'?><COLLADA version='1.4.1'></COLLADA>")
    meshes = "".join(f"<model name='{n}'><link name='l'><collision name='c'><geometry><mesh><uri>{n}</uri></mesh>"
                     "</geometry></collision></link></model>" for n in ("junk.stl", "barrel.dae"))
    imported = import_world(_world(tmp_path, GROUND + meshes))
    why = {s["name"]: s["why"] for s in imported.skipped}
    assert "junk.stl holds no triangles" in why["junk.stl"] and "collision 'l/c'" in why["junk.stl"]
    if importlib.util.find_spec("collada") is None:
        assert "COLLADA needs pycollada, which is not installed" in why["barrel.dae"]


def test_a_model_far_below_the_terrain_is_dropped_with_a_warning(tmp_path):
    path = _world(tmp_path, GROUND + _box("crate", "1 1 1", "0 0 0.5 0 0 0") + _box("fell", "1 1 1", "3 3 0 0 0 0"),
                  state="<model name='fell'><pose>3 3 -45393300 0 0 0</pose></model>")
    lines: list[str] = []
    imported = import_world(path, warn=lines.append)
    assert [s.name for s in imported.solids] == ["crate"]
    assert imported.skipped[0]["name"] == "fell" and "fell through" in imported.skipped[0]["why"]
    assert len(lines) == 1 and "'fell'" in lines[0]


def test_nested_model_poses_compose_and_foreign_frames_are_refused(tmp_path):
    nested = ("<model name='cart'><pose>10 0 0 0 0 1.5707963267948966</pose><model name='wheel'><pose>1 0 0 0 0 0"
              "</pose><link name='l'><pose>0 0 0.5 0 0 0</pose><collision name='c'><geometry><sphere><radius>0.5"
              "</radius></sphere></geometry></collision></link></model></model>")
    (solid,) = import_world(_world(tmp_path, GROUND + nested)).solids
    assert np.allclose(solid.vertices.mean(0), (10.0, 1.0, 0.5), atol=1e-9)       # yaw 90 deg sends x 1 to y 1
    foreign = _box("b", "1 1 1", "0 0 0 0 0 0").replace("<pose>", "<pose relative_to='other'>")
    with pytest.raises(ConfigError, match="relative to 'other' is not supported"):
        import_world(_world(tmp_path, GROUND + foreign, name="f.world"))


def test_a_ground_plane_beside_a_heightmap_is_ground_not_an_obstacle(tmp_path):
    world_file = _heightmap_world(tmp_path, np.full((3, 3), 255, dtype=np.uint8), size="4 4 1", pos="0 0 -2")
    text = world_file.read_text().replace("</world>", GROUND + "</world>")
    world_file.write_text(text)
    world = load_gazebo_world(world_file)
    (plane,) = world.imported.solids
    assert plane.cls == "grass" and plane.ground
    assert float(world.height(0.5, 0.5)) == pytest.approx(0.0) and np.isinf(world.trunk_clearance(0.5, 0.5))


def test_classes_by_material_then_name_then_default(tmp_path):
    path = _world(tmp_path, GROUND + _box("patch", "2 2 0.2", "0 0 0 0 0 0", "vrc/mud")
                  + _box("oak_tree_3", "1 1 4", "5 5 2 0 0 0") + _box("shed", "1 1 1", "-5 5 0.5 0 0 0"))
    assert {s.name: s.cls for s in import_world(path).solids} == {"patch": "mud", "oak_tree_3": "tree",
                                                                  "shed": "obstacle"}


@pytest.mark.parametrize(("body", "message"), [
    ("<model name='x'>", "not valid XML"),
    ("<model name='t'><link name='l'><collision name='c'><geometry><heightmap><uri>none.png</uri></heightmap>"
     "</geometry></collision></link></model>", "<heightmap><uri> none.png is not found"),
    (GROUND + "<model name='odd'><link name='l'><collision name='c'><geometry><capsule/></geometry></collision>"
     "</link></model>", "model 'odd' collision 'l/c': unknown geometry <capsule>"),
    (GROUND + _box("b", "1 1", "0 0 0 0 0 0"), "<box><size> '1 1' is not 3 number(s)"),
    ("", "no <heightmap> or <plane> ground"),
])
def test_bad_world_files_are_one_line_errors_naming_the_file(tmp_path, body, message):
    path = tmp_path / "bad.world"
    path.write_text(f"<sdf version='1.6'><world name='w'>{body}</world></sdf>")
    with pytest.raises(ConfigError, match="bad.world") as info:
        import_world(path)
    assert message in str(info.value) and "\n" not in str(info.value)


HEIGHTMAP = ("<model name='t'><link name='l'><collision name='c'><geometry><heightmap><uri>{uri}</uri></heightmap>"
             "</geometry></collision></link></model>")


@pytest.mark.parametrize(("body", "message"), [
    ("<model name='x'>", "bad.world: not valid XML"),
    (HEIGHTMAP.format(uri="none.png"), "bad.world: model 't' <heightmap><uri> none.png is not found"),
    (HEIGHTMAP.format(uri="notes.png"), "bad.world: cannot read heightmap image"),
    (GROUND + "<model name='odd'><link name='l'><collision name='c'><geometry><capsule/></geometry></collision>"
     "</link></model>", "bad.world: model 'odd' collision 'l/c': unknown geometry <capsule>"),
])
def test_cli_bad_world_exits_2_with_one_line_naming_file_and_element(tmp_path, capsys, monkeypatch, body, message):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    (tmp_path / "notes.png").write_text("not an image")
    path = tmp_path / "bad.world"
    path.write_text(f"<sdf version='1.6'><world name='w'>{body}</world></sdf>")
    assert cli.main(["sim", "--world", str(path), "--describe"]) == 2
    err = capsys.readouterr().err
    (line,) = err.splitlines()
    assert line.startswith("vgnav sim: error: ") and message in line and "Traceback" not in err


def test_cli_models_it_cannot_build_are_one_warning_line_each(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    (tmp_path / "junk.stl").write_bytes(b"solid junk\n\x00\xff not a mesh\nendsolid")
    junk = ("<model name='rock'><link name='l'><collision name='c'><geometry><mesh><uri>junk.stl</uri></mesh>"
            "</geometry></collision></link></model>")
    path = _world(tmp_path, GROUND + junk + _include("model://nowhere", "ghost", "1 1 0 0 0 0")
                  + _box("crate", "1 1 1", "4 4 0.5 0 0 0"))
    assert cli.main(["sim", "--world", str(path), "--describe", "--json"]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 2 and "Traceback" not in captured.err
    assert all(line.startswith(f"vgnav sim: warning: {path}: model ") for line in lines)
    assert "'rock' left out" in lines[0] and "junk.stl" in lines[0] and "collision 'l/c'" in lines[0]
    assert "'ghost' left out: <include> model://nowhere found nowhere" in lines[1]
    data = json.loads(captured.out)
    assert [o["name"] for o in data["objects"]] == ["crate"]
    assert [s["name"] for s in data["skipped"]] == ["rock", "ghost"]


def test_cli_describe_passes_model_path_and_stand_ins(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    _model_dir(tmp_path / "models", "crate", _box("crate", "1 2 3", "0 0 0 0 0 0"))
    path = _world(tmp_path, GROUND + _include("model://crate", "crate_1", "4 0 1.5 0 0 0")
                  + _include("model://mailbox", "Mailbox", "1 1 0 0 0 0"))
    mine = tmp_path / "stand_ins.yaml"
    mine.write_text("stand_ins: [{match: 'model://mailbox', shapes: [{shape: sphere, radius_m: 0.4}]}]\n"
                    "classes: {names: {'crate*': tree}}\n")
    args = ["sim", "--world", str(path), "--model-path", str(tmp_path / "models"), "--stand-ins", str(mine),
            "--describe", "--json"]
    assert cli.main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["terrain"]["kind"] == "plane"                             # the plane model is the terrain
    assert [(o["name"], o["class"], o["shape"], o["size"]) for o in data["objects"]] == [
        ("crate_1", "tree", "box", [1.0, 2.0, 3.0]), ("Mailbox", "obstacle", "sphere", [0.4])]
    assert data["objects"][0]["pose"] == [4.0, 0.0, 1.5, 0.0, 0.0, 0.0] and data["skipped"] == []


def test_cli_describe_of_our_yaml_world(capsys, monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    assert cli.main(["sim", "--describe", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    spec = load_world().spec
    assert data["terrain"]["kind"] == "hills"
    assert sum(o["class"] == "mud" for o in data["objects"]) == len(spec.mud.patches)
    assert sum(o["shape"] == "cylinder" for o in data["objects"]) == len(spec.trees.trunks)


def test_imported_world_survives_the_trial_workers_round_trip(tmp_path):
    world = load_gazebo_world(_world(tmp_path, GROUND + _box("mud_box", "4 4 0.2", "0 0 0.05 0 0 0")))
    again = world_from_dict(world.spec.model_dump(mode="json"), source=world.path)
    assert type(again) is type(world) and float(again.height(0.0, 0.0)) == pytest.approx(0.15)
    assert world.spec.scenarios.keys() == load_world().spec.scenarios.keys()


# -- the reference's worlds (../shared) ---------------------------------------------------------------------------
@needs_shared
def test_mud12_mud_box_tops_above_the_heightmap_zero():
    imported = import_world(GAZEBO / "postoffice_with_mud12.world")
    mud = [s for s in imported.solids if s.cls == "mud"]
    assert len(mud) == 7 and all(s.shape == "box" and s.size == [8.0, 10.0, 0.2] for s in mud)
    tops = {s.name: s.model_pose[2] + 0.1 - (-0.1) for s in mud}                 # heightmap zero at pos z -0.1
    tilted = next(s for s in mud if s.name == "mud_box_clone_0_clone_clone")
    assert tilted.model_pose[3:5] == (0.029581, -0.066563)
    assert tops.pop("mud_box_clone_0_clone_clone") == pytest.approx(0.265, abs=5e-4)
    assert min(tops.values()) == pytest.approx(0.0014, abs=1e-4)
    assert max(tops.values()) == pytest.approx(0.0355, abs=1e-4)
    assert {s["name"] for s in imported.skipped} == {"Mailbox", "Stop Sign", "post_office"}


@needs_shared
def test_launch_world_describe_json_matches_the_state_poses(capsys, monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("sim",))
    assert cli.main(["sim", "--world", str(GAZEBO / "postoffice_with_mud_view.world"), "--describe", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    facts = json.loads((GAZEBO / "reference_worlds.json").read_text())["layouts"]["launch_world"]
    objects = {o["name"]: o for o in data["objects"]}
    for kind, expected_count in (("mud_box", 10), ("construction_barrel", 16)):
        present = [f for f in facts[kind] if not f.get("fell_through")]
        assert len(present) == expected_count
        for fact in present:
            assert np.allclose(objects[fact["name"]]["pose"], fact["pose"], atol=1e-3)
    assert sum(o["class"] == "mud" for o in data["objects"]) == 10
    skipped = {s["name"]: s["why"] for s in data["skipped"]}
    assert "fell through" in skipped["Construction Barrel_clone_0"]
    assert data["terrain"]["bounds_m"] == [-32.5, 32.5, -32.5, 32.5]


@needs_shared
def test_heightmap_follows_gazebos_formula_and_our_hill_fit():
    grid = import_world(GAZEBO / "postoffice_with_mud12.world").terrain
    pixels = cv2.imread(str(SHARED / "heightmap.png"), cv2.IMREAD_UNCHANGED)[..., 2].astype(float)
    i, j = np.meshgrid(np.arange(65), np.arange(65), indexing="ij")
    x, y = -32.5 + j * 65 / 64, 32.5 - i * 65 / 64
    assert np.abs(grid.height(x, y) - (-0.1 + 2.0 * pixels / 255)).max() < 1e-3
    # The shipped world's hills were fitted to this map (mean error 0.047 m); a flipped or transposed grid is off
    # by about 0.8 m on average.
    xs = np.linspace(-32, 32, 129)
    gx, gy = np.meshgrid(xs, xs)
    assert np.abs(grid.height(gx, gy) + 0.1 - load_world().height(gx, gy)).mean() < 0.06


def test_reference_gazebo_sensor_profile_caps_the_lidar_at_6_m_and_renders_640_by_480(tmp_path):
    from core.config import with_changes
    from core.sim.profiles import sensor_profile
    from core.sim.simulator import Simulator

    config = with_changes(Config(), sensor_profile("reference_gazebo"))
    assert (config.sim.camera_hfov_deg, config.sim.camera_vfov_deg) == pytest.approx((87.0, 58.0))
    world = load_gazebo_world(_world(tmp_path, GROUND))
    frame = Simulator(world, config, scenario="paper_hsg", start=(0.0, 0.0, 0.0), goal=(5.0, 0.0)).observe()
    ranges = np.linalg.norm(frame.lidar_points, axis=1)
    assert frame.meta["lidar_shape"] == (16, 1000) and frame.rgb.shape == (480, 640, 3)
    assert np.nanmax(ranges) <= 6.0 and np.isnan(ranges).sum() > 8 * 1000       # no ground beyond 6 m
    assert np.nanmax(frame.depth) <= 8.0
    with pytest.raises(ConfigError, match="unknown sensor profile 'gazebo'"):
        sensor_profile("gazebo")


def test_serve_sim_runs_the_live_simulator_in_a_gazebo_world(tmp_path):
    import argparse

    from app.commands.serve_cmd import build_session
    from core.sim.gazebo import GazeboWorld

    path = _world(tmp_path, GROUND + _box("mud_box", "4 4 0.2", "0 -5 0 0 0 0"))
    args = argparse.Namespace(source=None, config=None, sim="paper_hsg", world=str(path), model_path=[],
                              stand_ins=None, state_dir=str(tmp_path / "state"))
    session, _ = build_session(args)
    try:
        world = session.source.simulator.world
        assert isinstance(world, GazeboWorld) and bool(world.in_mud(0.0, -5.0))
    finally:
        session.close()
