"""The config model: defaults are the reference's, ranges are enforced with the range in the message."""

from __future__ import annotations

import pytest
from pydantic import BaseModel

from core.config import (
    Config,
    ConfigError,
    c_vg_rule,
    config_from_dict,
    diff_from_defaults,
    flatten,
    get_path,
    iter_params,
    load_config,
    merge,
    param_folders,
    salvage_config,
    save_config,
    section_hash,
    set_path,
    with_changes,
)


def test_reference_defaults():
    c = Config()
    assert c.geometry.rho_g_m == 8.0 and c.geometry.azimuth_stride == 1 and c.geometry.num_inducing == 400
    assert c.ros.pcl_skip == 3             # the node reads pcl_skp = 3 but never applies it
    assert (c.geometry.var_km, c.geometry.var_kv, c.geometry.subgoal_distance_m) == (0.5, 0.03, 5.0)
    k = c.geometry.kernel
    assert (k.lengthscale_azimuth_rad, k.lengthscale_elevation_rad, k.variance, k.alpha) == (0.09, 0.11, 0.7, 10.0)
    assert (k.white_variance, k.noise_variance) == (0.005, 1.0)
    n = c.visual.n_kernel
    assert (n.lengthscale_azimuth_rad, n.lengthscale_elevation_rad) == (0.11, 0.15)
    assert c.visual.n_num_inducing == 300 and c.visual.nav_threshold == 120 and c.visual.nav_rows_threshold == 16.5
    assert (c.planner.k_dst, c.planner.k_dir, c.planner.k_nav) == (0.99, 0.0, 0.5)
    assert (c.motion.k_a, c.motion.k_c, c.motion.k_heading) == (0.2, 0.5, -0.1)


def test_every_parameter_has_help_and_numeric_ones_a_range():
    for spec in iter_params():
        assert spec.help, spec.path
        if spec.annotation in (int, float) and spec.path != "version":
            assert spec.ge is not None and spec.le is not None, spec.path


def test_out_of_range_names_field_and_range():
    with pytest.raises(ConfigError) as err:
        with_changes(Config(), {"planner.k_nav": 0.3})
    assert "planner.k_nav" in str(err.value) and "[0.5, 0.99]" in str(err.value)
    with pytest.raises(ConfigError, match=r"geometry.rho_g_m.*\[0.5, 100.0\] m"):
        config_from_dict({"geometry": {"rho_g_m": -1}})


def test_unknown_and_crossed_parameters_rejected():
    with pytest.raises(ConfigError, match="unknown parameter"):
        config_from_dict({"geometry": {"rho_gg": 3}})
    with pytest.raises(ConfigError, match="unknown parameter"):
        with_changes(Config(), {"planner.nope": 1})
    with pytest.raises(ConfigError, match="b_max_s_rad"):
        with_changes(Config(), {"geometry.b_min_s_rad": 0.3, "geometry.b_max_s_rad": 0.1})


def test_with_changes_leaves_original_and_diff(tmp_path):
    base = Config()
    changed = with_changes(base, {"planner.k_nav": 0.7, "geometry.kernel.alpha": 2.0})
    assert base.planner.k_nav == 0.5 and changed.planner.k_nav == 0.7
    assert diff_from_defaults(changed) == {"planner.k_nav": (0.5, 0.7), "geometry.kernel.alpha": (10.0, 2.0)}
    assert get_path(changed, "geometry.kernel.alpha") == 2.0
    assert section_hash(base, "planner") != section_hash(changed, "planner")
    assert section_hash(base, "visual") == section_hash(changed, "visual")
    path = tmp_path / "cfg.yaml"
    save_config(changed, path)
    assert load_config(path) == changed


def test_get_path_reads_one_leaf_or_section_and_names_an_unknown_path():
    config = with_changes(Config(), {"visual.n_kernel.alpha": 3.0})
    assert get_path(config, "visual.n_kernel.alpha") == 3.0
    assert get_path(config, "planner") is config.planner
    for bad in ("visual.n_kernel.alpha.x", "visual.nope", "", "planner."):
        with pytest.raises(ConfigError, match="unknown parameter"):
            get_path(config, bad)


def test_set_path_sets_an_existing_key_in_place_and_refuses_a_new_one():
    data = {"a": {"b": {"c": 1, "d": 2}}, "e": 3}
    set_path(data, "a.b.c", 10)
    set_path(data, "e", [4])
    assert data == {"a": {"b": {"c": 10, "d": 2}}, "e": [4]}
    for bad in ("a.b.x", "a.x.c", "e.f", "x"):
        with pytest.raises(ConfigError, match=f"unknown parameter '{bad}'"):
            set_path(data, bad, 0)
    assert data == {"a": {"b": {"c": 10, "d": 2}}, "e": [4]}


def test_flatten_gives_dotted_leaves_in_order():
    assert flatten({"a": {"b": {"c": 1}, "d": [1, 2]}, "e": None, "f": {}}) == {"a.b.c": 1, "a.d": [1, 2], "e": None}
    assert list(flatten({"z": 1, "a": {"y": 2, "b": 3}})) == ["z", "a.y", "a.b"]
    assert flatten({1: {2: "x"}}) == {"1.2": "x"}                    # YAML keys need not be strings
    flat = flatten(Config().model_dump())
    assert flat["geometry.kernel.alpha"] == 10.0 and set(flat) == {spec.path for spec in iter_params()}


def test_merge_puts_a_partial_dict_in_without_changing_either():
    base = {"a": {"b": 1, "c": {"d": 2}}, "e": 3}
    patch = {"a": {"c": {"d": 20}, "x": 5}, "e": {"f": 6}}
    assert merge(base, patch) == {"a": {"b": 1, "c": {"d": 20}, "x": 5}, "e": {"f": 6}}
    assert base == {"a": {"b": 1, "c": {"d": 2}}, "e": 3} and patch == {"a": {"c": {"d": 20}, "x": 5}, "e": {"f": 6}}
    assert merge(base, {}) == base and merge({}, patch) == patch
    merged = merge(Config().model_dump(), {"planner": {"k_nav": 0.7}})
    assert config_from_dict(merged) == with_changes(Config(), {"planner.k_nav": 0.7})


def test_every_group_a_field_names_is_declared_by_its_section():
    def check(model: type) -> None:
        for name, info in model.model_fields.items():
            group = (info.json_schema_extra or {}).get("group")
            assert group is None or group in model.groups, f"{model.__name__}.{name}: group {group!r}"
            if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel):
                check(info.annotation)

    check(Config)


def test_param_folders_come_from_the_sections_and_groups():
    folders = dict(param_folders())
    assert list(folders)[:3] == [("Mode and costs (II-C, II-D)",), ("Geometry (II-A)",),
                                 ("Geometry (II-A)", "S_g: occupancy surface")]
    assert [t[1] for t in folders if t[0] == "Visual (II-B)" and len(t) == 2] == [
        "Navigable classes", "Segmenter", "Navigability cloud", "N-SGP", "D-SGP", "Camera FoV and LNP navigability"]
    assert folders[("Geometry (II-A)", "G-SGP")] and not folders[("Geometry (II-A)", "Grids")]
    assert list(folders)[-2:] == [("Sensors and engine",), ("Robot export keys",)]
    spec = {s.path: s for s in iter_params()}
    assert spec["planner.k_nav"].folder == ("Mode and costs (II-C, II-D)",)
    alpha = spec["geometry.kernel.alpha"]
    assert alpha.folder == ("Geometry (II-A)", "G-SGP") and alpha.short == "G"
    assert spec["visual.v_lnp_candidates"].folder == ("Visual (II-B)", "D-SGP")       # grouped out of field order
    assert spec["engine.device"].folder == spec["sensors.lidar_x_m"].folder == ("Sensors and engine",)
    assert spec["sim.trials"].folder == () and spec["version"].folder == ()           # not in the parameter panel
    assert {s.folder for s in iter_params() if s.folder} <= set(folders)


def test_the_c_vg_rule_is_in_the_k_nav_help_and_takes_numbers():
    k_nav = next(s for s in iter_params() if s.path == "planner.k_nav")
    assert "C_vg = (1 - k_nav) C_g if navigable, 1 if non-navigable, k_nav C_g outside the FoV" in k_nav.help
    assert c_vg_rule() in k_nav.help
    assert c_vg_rule(0.7) == "C_vg = 0.30 C_g if navigable, 1 if non-navigable, 0.70 C_g outside the FoV"


def test_load_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("geometry: [1, 2")
    with pytest.raises(ConfigError, match="bad.yaml: not valid YAML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")


def test_salvage_keeps_every_valid_value_and_names_each_bad_one(tmp_path):
    path = tmp_path / "saved.yaml"
    path.write_text("version: 9\nplanner: {k_nav: 0.77}\nmotion: 5\n"
                    "sensors: {class_names: [grass, 3, null]}\n"
                    "geometry: {var_km: 0.7, lnp_rule: lowest_free, "
                    "lnp_grid: {elevation_min_rad: 0.2, elevation_max_rad: -1.0}}\n")
    config, problems = salvage_config(path)
    assert config == with_changes(Config(), {"planner.k_nav": 0.77, "geometry.var_km": 0.7,
                                             "geometry.lnp_rule": "lowest_free",
                                             "geometry.lnp_grid.elevation_min_rad": 0.2})
    assert len(problems) == 4 and all(p.startswith(f"{path}: ") for p in problems)   # one line per bad value
    named = "\n".join(problems)
    assert "version = 9" in named and "motion: " in named and "sensors.class_names = 3" in named
    assert "using the default 0.3708 for geometry.lnp_grid.elevation_max_rad" in named     # the grid's own default
    path.write_text("[1, 2]\n")
    assert salvage_config(path) == (Config(), [f"{path}: expected a mapping of sections, got list; using the "
                                               "reference defaults"])
    with pytest.raises(ConfigError, match="cannot read"):
        salvage_config(tmp_path / "missing.yaml")
