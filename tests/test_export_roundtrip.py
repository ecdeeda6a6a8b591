"""core.export round trips: ROS 1 and ROS 2 files, the segmenter's dump, our config YAML, reference files."""

from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.config import Config, get_path, iter_params, with_changes
from core.export import FORMATS, KeyMap, detect_format, export_config, import_config, reference_keys

NODE_KEYS = reference_keys("ros1")
SEGMENTER_KEYS = reference_keys("reconfigure")

# The reference node's parameter file as its vg_nav.yaml writes it (key names, spacing, ints for floats,
# Python-style True/False), typed here by hand.
REFERENCE_NODE_FILE = """\
# pose and cloud
proj_lfrq: 0.0
oc_srfc_rds : 8
org_oc_srfc_rds_viz: 9
velodyne_frame: "velodyne"
scan_frame: "velodyne"
log_data: False
sim: False
gmtry_nav_mode: True
v_nvgblti_th: 16.5
# goal
gl_x: 12
gl_y: 6
# navigation
pcl_skp: 3
gp_nav_indpts_sz   : 400
var_km : 0.5
var_kv : 0.03
sb_gl_dst     : 5
k_dir       : 0.0
k_dst       : 0.99
k_nav       : 0.5
gp_oc_srfc_rds_viz : 8
gp_nav_var_viz     : 8
grad_rds_viz       : 8
nav_gp_rds_viz : 8
gp_nav_var_img_viz : False
gp_nav_aug_data    : False
gp_nav_lcl         : False
gp_nav_glbl        : True
# diff_drive controller
KP   : 0.2
KA   : 0.5
KB   : -0.1
rate : 5
forwardMovementOnly     : True
max_linear_speed  : 0.8
min_linear_speed  : -0.8
max_angular_speed : 1.0
min_angular_speed : -1.0
linear_tolerance  : 0.1
angular_tolerance : 0.1
max_linear_acceleration : 0.1
max_angular_acceleration: 0.1
"""

# The segmenter's `dynparam dump` as the reference ships it (cfg/rgb_min_max_values), typed here by hand.
REFERENCE_DUMP = """\
!!python/object/new:dynamic_reconfigure.encoding.Config
dictitems:
  groups: !!python/object/new:dynamic_reconfigure.encoding.Config
    dictitems:
      groups: !!python/object/new:dynamic_reconfigure.encoding.Config
        state: []
      id: 0
      max_threshold_blue: 175.95
      max_threshold_green: 255.0
      max_threshold_red: 255.0
      min_threshold_blue: 107.10000000000001
      min_threshold_green: 188.7
      min_threshold_red: 155.55
      name: Default
      parameters: !!python/object/new:dynamic_reconfigure.encoding.Config
        state: []
      parent: 0
      state: true
      threshold_blue: 0.0
      threshold_green: 0.0
      threshold_red: 0.0
      type: ''
    state: []
  max_threshold_blue: 175.95
  max_threshold_green: 255.0
  max_threshold_red: 255.0
  min_threshold_blue: 107.10000000000001
  min_threshold_green: 188.7
  min_threshold_red: 155.55
  threshold_blue: 0.0
  threshold_green: 0.0
  threshold_red: 0.0
state: []
"""


def _values(config: Config, maps: tuple[KeyMap, ...]) -> dict[str, object]:
    return {m.path: get_path(config, m.path) for m in maps}


def _bounds(path: str) -> tuple[float | None, float | None, bool, bool]:
    model, info = Config, None
    for part in path.split("."):
        info = model.model_fields[part]
        model = info.annotation
    low = high = None
    open_low = open_high = False
    for meta in info.metadata:
        if getattr(meta, "ge", None) is not None:
            low = meta.ge
        if getattr(meta, "gt", None) is not None:
            low, open_low = meta.gt, True
        if getattr(meta, "le", None) is not None:
            high = meta.le
        if getattr(meta, "lt", None) is not None:
            high, open_high = meta.lt, True
    return low, high, open_low, open_high


FRAME_NAMES = st.sampled_from(["velodyne", "true", "null", "1.0", "yes", "~", "0x10", "os1/lidar"]) | \
    st.from_regex(r"[A-Za-z_][A-Za-z0-9_/]{0,15}", fullmatch=True)


def _strategy(entry: KeyMap) -> st.SearchStrategy:
    if entry.kind == "float":
        low, high, open_low, open_high = _bounds(entry.path)
        return st.floats(low, high, exclude_min=open_low, exclude_max=open_high, allow_nan=False)
    if entry.kind == "int":
        low, high, _, _ = _bounds(entry.path)
        return st.integers(int(low), int(high))
    if entry.kind == "bool":
        return st.booleans()
    if entry.kind == "mode":
        return st.sampled_from(["VG", "G"])         # V has no reference value (see test_mode_v_is_noted)
    return FRAME_NAMES


def _configs(maps: tuple[KeyMap, ...]) -> st.SearchStrategy:
    return st.fixed_dictionaries({m.path: _strategy(m) for m in maps}).map(lambda ch: with_changes(Config(), ch))


def _other(config: Config, entry: KeyMap) -> object:
    """A valid value of `entry` different from its value in `config`."""
    value = get_path(config, entry.path)
    if entry.kind == "float":
        low, high, _, _ = _bounds(entry.path)
        candidate = (low + high) / 2
        return candidate if candidate != value else (low + candidate) / 2
    if entry.kind == "int":
        return value + 1
    if entry.kind == "bool":
        return not value
    if entry.kind == "mode":
        return "V" if value != "V" else "VG"      # neither of the modes a reference file can hold
    return f"{value}_other"


def _perturbed(maps: tuple[KeyMap, ...]) -> Config:
    base = Config()
    return with_changes(base, {m.path: _other(base, m) for m in maps})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_configs(NODE_KEYS))
def test_ros1_round_trip_is_the_identity(config: Config) -> None:
    exported = export_config(config, "ros1")
    assert set(exported.keys) == {m.path for m in NODE_KEYS}
    imported = import_config(exported.text, base=Config())
    assert imported.format == "ros1"
    assert _values(imported.config, NODE_KEYS) == _values(config, NODE_KEYS)
    assert imported.config == config            # every other field is at its default on both sides
    assert imported.missing == {}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_configs(NODE_KEYS))
def test_ros2_file_holds_the_ros1_values(config: Config) -> None:
    ros1 = yaml.safe_load(export_config(config, "ros1").text)
    text = export_config(config, "ros2", node="vg_nav").text
    assert yaml.safe_load(text) == {"vg_nav": {"ros__parameters": ros1}}
    params = yaml.safe_load(text)["vg_nav"]["ros__parameters"]
    for m in NODE_KEYS:                          # ROS 2 types parameters strictly: 8.0, never 8
        assert type(params[m.key]) is {"float": float, "int": int, "bool": bool, "mode": bool, "str": str}[m.kind]
    assert import_config(text).config == config


@settings(max_examples=30, deadline=None)
@given(_configs(SEGMENTER_KEYS))
def test_reconfigure_round_trip_is_the_identity(config: Config) -> None:
    exported = export_config(config, "reconfigure")
    assert set(yaml.safe_load(exported.text)) == {m.key for m in SEGMENTER_KEYS}
    imported = import_config(exported.text)
    assert imported.format == "reconfigure"
    assert imported.config == config


def test_config_yaml_round_trip_keeps_every_field() -> None:
    config = _perturbed(NODE_KEYS + SEGMENTER_KEYS)
    config = with_changes(config, {"geometry.kernel.alpha": 3.5, "sensors.class_names": ["a", "b"],
                                   "planner.mode": "V", "geometry.lnp_grid.elevation_min_rad": -0.3})
    exported = export_config(config, "config")
    assert exported.not_carried == ()
    assert yaml.safe_load(exported.text)["version"] == 1
    imported = import_config(exported.text, base=Config())
    assert imported.format == "config"
    assert imported.config == config
    assert imported.unset_paths == ()


@pytest.mark.parametrize("fmt", FORMATS)
def test_header_lists_every_parameter_the_target_lacks(fmt: str) -> None:
    config = Config()
    exported = export_config(config, fmt)
    paths = [spec.path for spec in iter_params(config)]
    assert set(exported.keys) | set(exported.not_carried) == set(paths)
    assert not set(exported.keys) & set(exported.not_carried)
    head = [line for line in exported.text.splitlines() if line.startswith("#")]
    for path in exported.not_carried:
        assert any(line.startswith(f"#   {path} = ") for line in head), path


def test_header_gives_the_polar_angle_of_elevations() -> None:
    text = export_config(Config(), "ros1").text
    line = next(ln for ln in text.splitlines() if ln.startswith("#   geometry.lnp_grid.elevation_min_rad"))
    # Our -0.2292 rad elevation is the reference LNP grid's polar 1.8 rad.
    assert f"pi/2 - b = {math.pi / 2 + 0.2292:.4f} rad" in line and "1.8000" in line


def test_reference_file_imports_into_the_reference_defaults() -> None:
    # Onto a base where every parameter the file covers differs, so each value must come from the file.
    base = _perturbed(NODE_KEYS)
    imported = import_config(REFERENCE_NODE_FILE, base=base, source="vg_nav.yaml")
    assert imported.format == "ros1"
    assert imported.missing == {}
    assert set(imported.set_paths) == {m.path for m in NODE_KEYS}
    expected = _values(Config(), NODE_KEYS)
    expected["planner.mode"] = "G"                # vg_nav.yaml runs G-Nav (gmtry_nav_mode: True)
    assert _values(imported.config, NODE_KEYS) == expected
    assert imported.config.geometry.r_min_m == base.geometry.r_min_m   # not in the file: kept from base


def test_real_robot_file_with_mode_zero_is_vg_nav_exactly_the_defaults() -> None:
    # vg_gpn_real.yaml (the file the reference's launch loads): gmtry_nav_mode 0, no log_data / sim keys.
    text = REFERENCE_NODE_FILE.replace("gmtry_nav_mode: True", "gmtry_nav_mode: 0")
    text = text.replace("log_data: False\n", "").replace("sim: False\n", "")
    base = _perturbed(NODE_KEYS)
    imported = import_config(text, base=base)
    covered = [m for m in NODE_KEYS if m.key not in ("log_data", "sim")]
    assert _values(imported.config, tuple(covered)) == _values(Config(), tuple(covered))
    assert imported.missing == {"log_data": "ros.log_data", "sim": "ros.simulation"}
    assert imported.config.ros.log_data == base.ros.log_data


def test_reference_dump_imports_without_running_its_tags() -> None:
    imported = import_config(REFERENCE_DUMP, source="rgb_min_max_values")
    assert imported.format == "reconfigure"
    seg = imported.config.visual.segmenter
    assert (seg.min_red, seg.max_red, seg.min_green, seg.max_green, seg.max_blue) == (155.55, 255.0, 188.7,
                                                                                     255.0, 175.95)
    assert seg.min_blue == pytest.approx(107.1, abs=1e-12)          # the dump holds 107.10000000000001
    assert set(imported.ignored_keys) >= {"threshold_red", "threshold_green", "threshold_blue", "groups"}
    assert imported.config.planner == Config().planner              # nothing else touched


def test_partial_file_lands_on_the_base_and_names_what_it_did_not_set() -> None:
    base = with_changes(Config(), {"planner.k_dst": 0.5, "geometry.rho_g_m": 6.0})
    imported = import_config("k_nav: 0.7\nKP: 0.3\n", base=base)
    assert imported.config == with_changes(base, {"planner.k_nav": 0.7, "motion.k_a": 0.3})
    assert imported.set_paths == ("planner.k_nav", "motion.k_a")
    assert imported.missing["k_dst"] == "planner.k_dst" and imported.missing["oc_srfc_rds"] == "geometry.rho_g_m"
    assert len(imported.missing) == len(NODE_KEYS) - 2
    assert "planner.k_nav" not in imported.unset_paths and "planner.k_dst" in imported.unset_paths
    assert base.planner.k_nav == 0.5                                  # the base object is untouched


def test_mode_v_is_noted_and_written_as_vg() -> None:
    config = with_changes(Config(), {"planner.mode": "V"})
    for fmt in ("ros1", "ros2"):
        exported = export_config(config, fmt)
        assert exported.notes and "V-Nav" in exported.notes[0]
        assert "# NOTE: planner.mode = V" in exported.text
        assert import_config(exported.text).config.planner.mode == "VG"
    assert yaml.safe_load(export_config(config, "ros1").text)["gmtry_nav_mode"] is False


@pytest.mark.parametrize("node", ["vg_nav", "/robot1/vg_nav", "/**"])
def test_ros2_node_names(node: str) -> None:
    config = with_changes(Config(), {"planner.k_nav": 0.8})
    text = export_config(config, "ros2", node=node).text
    assert list(yaml.safe_load(text)) == [node]
    assert import_config(text).config.planner.k_nav == 0.8


def test_ros2_file_with_several_nodes_needs_a_node_name() -> None:
    text = "other:\n  ros__parameters: {x: 1}\nvg_nav:\n  ros__parameters:\n    k_nav: 0.6\n"
    assert import_config(text, node="vg_nav").config.planner.k_nav == 0.6


@pytest.mark.parametrize(("text", "fmt"), [
    (REFERENCE_NODE_FILE, "ros1"), ("k_nav: 0.6\n", "ros1"), (REFERENCE_DUMP, "reconfigure"),
    ("min_threshold_red: 10\n", "reconfigure"), ("vg_nav:\n  ros__parameters: {k_nav: 0.6}\n", "ros2"),
    ("version: 1\n", "config"), ("planner: {k_nav: 0.6}\n", "config"), ("sim: false\n", "ros1"),
])
def test_detect_format(text: str, fmt: str) -> None:
    from core.export.common import load_yaml
    assert detect_format(load_yaml(text, source="t")) == fmt
