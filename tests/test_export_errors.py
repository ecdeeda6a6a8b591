"""core.export on bad files: every problem named, with the allowed range, and nothing applied."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.config import Config, with_changes
from core.errors import ConfigError
from core.export import export_config, import_config, import_file


def _error(text: str, **kwargs: object) -> str:
    base = kwargs.pop("base", None) or with_changes(Config(), {"planner.k_nav": 0.6})
    before = base.model_copy(deep=True)
    with pytest.raises(ConfigError) as info:
        import_config(text, base=base, source="robot.yaml", **kwargs)
    assert base == before                       # the base object is never modified
    message = str(info.value)
    assert "\n" not in message and message.startswith("robot.yaml: ")
    return message


@pytest.mark.parametrize(("text", "expected"), [
    ("k_nav: 0.7\nfoo_bar: 1\n", ["foo_bar: unknown key"]),
    ("k_nv: 0.7\n", ["k_nv: unknown key (did you mean k_nav?)"]),
    ("k_nav: 1.5\n", ["k_nav (planner.k_nav) = 1.5", "allowed range [0.5, 0.99]"]),
    ("sb_gl_dst: 0\n", ["sb_gl_dst (geometry.subgoal_distance_m) = 0.0", "allowed range (0.0, 100.0] m"]),
    ("oc_srfc_rds: eight\n", ["oc_srfc_rds (geometry.rho_g_m) = 'eight': expected a number"]),
    ("oc_srfc_rds: true\n", ["oc_srfc_rds (geometry.rho_g_m) = True: expected a number"]),
    ("oc_srfc_rds: '8'\n", ["oc_srfc_rds (geometry.rho_g_m) = '8': expected a number"]),
    ("pcl_skp: 2.5\n", ["pcl_skp (ros.pcl_skip) = 2.5: expected an integer"]),
    ("gmtry_nav_mode: 2\n", ["gmtry_nav_mode (planner.mode) = 2: expected true/false (or 0/1)"]),
    ("velodyne_frame: 3\n", ["velodyne_frame (ros.lidar_frame) = 3: expected a string"]),
    ("k_nav: .nan\n", ["k_nav (planner.k_nav) = nan: expected a finite number"]),
    ("gl_x: 1" + "0" * 400 + "\n", ["gl_x (planner.goal_x_m) = 1000", "too large for a number"]),
    ("KP: [1, 2]\n", ["KP (motion.k_a) = [1, 2]: expected a number"]),
    ("min_threshold_red: 3\nk_nav: 0.7\n", ["min_threshold_red: unknown key (a segmenter threshold"]),
])
def test_bad_values_are_named(text: str, expected: list[str]) -> None:
    message = _error(text)
    for part in expected:
        assert part in message
    assert message.endswith("(nothing was applied)")


def test_all_problems_are_reported_at_once_and_none_applied() -> None:
    message = _error("k_nav: 0.7\nk_dst: 20\nKP: x\nwhat: 1\n")
    assert "k_dst (planner.k_dst) = 20.0" in message and "allowed range [0.0, 10.0]" in message
    assert "KP (motion.k_a)" in message and "what: unknown key" in message
    assert "k_nav" not in message                # the good key is not a problem, and is not applied either


@pytest.mark.parametrize(("text", "expected"), [
    ("oc_srfc_rds: [8\nk_nav: 0.5\n", "not valid YAML (line 2"),
    ("k_nav: 0.5\n\tKP: 1\n", "not valid YAML (line 2"),
    ("- oc_srfc_rds: 8\n- k_nav: 0.5\n", "expected a mapping of parameters, got a list"),
    ("just a sentence\n", "expected a mapping of parameters, got a str"),
    ("", "the file is empty"),
    ("k_nav: 0.5\nk_nav: 0.7\n", "duplicate key 'k_nav'"),
    ("a: 1\n---\nb: 2\n", "not valid YAML"),
    ("pcl_skp: " + "1" * 5000 + "\n", "a value cannot be read"),
    ("k_nav: 2001-13-45\n", "a value cannot be read"),
    ("k_nav: " + "[" * 500 + "\n", "not valid YAML"),
])
def test_unreadable_files(text: str, expected: str) -> None:
    assert expected in _error(text)


def test_yaml_merge_keys_are_read() -> None:
    text = "common: &c {k_nav: 0.7}\n"
    assert "common: unknown key" in _error(text)
    imported = import_config("vg_nav:\n  ros__parameters:\n    <<: {k_nav: 0.7}\n    KP: 0.3\n")
    assert (imported.config.planner.k_nav, imported.config.motion.k_a) == (0.7, 0.3)


def test_python_tags_are_refused_not_run(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    text = f"k_nav: !!python/object/apply:os.system ['touch {marker}']\n"
    assert "python/object/apply:os.system" in _error(text)
    assert "python/object/new:os.system" in _error("!!python/object/new:os.system\n  dictitems: {}\n")
    assert not marker.exists()


def test_cross_field_rule_is_named() -> None:
    base = with_changes(Config(), {"geometry.r_min_m": 2.0})
    message = _error("oc_srfc_rds: 1.5\n", base=base)
    assert "geometry: " in message and "r_min_m (2.0) must be < rho_g_m (1.5)" in message


def test_reconfigure_out_of_range_names_the_key() -> None:
    message = _error("min_threshold_red: 300\nmax_threshold_blue: 100\n", fmt="reconfigure")
    assert "min_threshold_red (visual.segmenter.min_red) = 300.0" in message
    assert "allowed range [0, 255]" in message


def test_our_config_yaml_errors_name_the_path() -> None:
    assert "geometry.foo: unknown parameter" in _error("geometry: {foo: 1}\n")
    assert "planner.k_nav = 2.0" in _error("planner: {k_nav: 2.0}\n")
    assert "version = 2" in _error("version: 2\n")
    assert "planner.mode = 'X'" in _error("planner: {mode: X}\n")


def test_ros2_shape_problems() -> None:
    two = "a:\n  ros__parameters: {k_nav: 0.6}\nb:\n  ros__parameters: {k_nav: 0.7}\n"
    assert "several nodes (a, b); choose one with --node" in _error(two)
    assert "no node 'c'" in _error(two, node="c")
    assert "not a ROS 2 parameters file" in _error("k_nav: 0.6\n", fmt="ros2")
    assert "unknown key 'extra'" in _error("n:\n  ros__parameters: {}\n  extra: 1\n")
    with pytest.raises(ConfigError, match="not a ROS 2 node name"):
        export_config(Config(), "ros2", node="bad name")


def test_unknown_format() -> None:
    with pytest.raises(ConfigError, match="unknown format 'ros3'"):
        export_config(Config(), "ros3")  # type: ignore[arg-type]


def test_files_that_cannot_be_read(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        import_file(tmp_path / "missing.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00k_nav")
    with pytest.raises(ConfigError, match="not a text file"):
        import_file(binary)
    big = tmp_path / "big.yaml"
    big.write_text("# padding\n" * 200_000)
    with pytest.raises(ConfigError, match="too large"):
        import_file(big)
