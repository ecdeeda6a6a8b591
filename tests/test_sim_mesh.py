"""The terrain mesh against the height formula: downward rays, slopes, no cracks; trunks as cylinders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import Config
from core.sim.mesh import build_scene, terrain_mesh
from core.sim.simulator import scene_for


@pytest.fixture(scope="module")
def scene(world):
    return scene_for(world, Config())          # the default mesh


def _down(scene, x, y, z0):
    rays = np.column_stack([x, y, z0, np.zeros_like(x), np.zeros_like(x), -np.ones_like(x)])
    return scene.cast(rays)


def _plateau_kink(world, x, y, reach):
    """Points within `reach` of where the 2 m clip makes the formula's slope jump."""
    near = np.zeros(x.shape, dtype=bool)
    for dx in (-reach, 0.0, reach):
        for dy in (-reach, 0.0, reach):
            *_, s = world._hill_terms(x + dx, y + dy)
            near |= (world._hH * s).sum(-1) >= world.spec.terrain.max_height_m
    return near


def test_downward_ray_from_1m_returns_the_formula_height(world, scene):
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-32.5, 32.5, 50000), rng.uniform(-32.5, 32.5, 50000)
    h = world.height(x, y)
    hit = _down(scene, x, y, h + 1.0)
    assert np.isfinite(hit["t_hit"]).all()                        # no cracks between mesh blocks
    trunk = hit["geometry_ids"] == scene.trunk_id
    error = np.abs((h + 1.0 - hit["t_hit"]) - h)[~trunk]
    assert error.max() < 0.02
    assert error.mean() < 0.002


def test_mesh_slope_matches_the_formula_within_1_degree(world, scene):
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-32.5, 32.5, 400000), rng.uniform(-32.5, 32.5, 400000)
    keep = world.slope_deg(x, y) > 0.5                            # on the hills, where it can go wrong
    x, y = x[keep][:40000], y[keep][:40000]
    hit = _down(scene, x, y, world.height(x, y) + 1.0)
    mesh_slope = np.degrees(np.arccos(np.clip(hit["primitive_normals"][:, 2], -1, 1)))
    error = np.abs(mesh_slope - world.slope_deg(x, y))
    kink = _plateau_kink(world, x, y, Config().sim.terrain_min_cell_m * 1.5)
    terrain = hit["geometry_ids"] == scene.terrain_id
    assert kink.mean() < 0.01
    assert error[terrain & ~kink].max() < 1.0


def test_regular_grid_when_min_equals_max(world):
    mesh = terrain_mesh(world, max_cell_m=0.5, min_cell_m=0.5, slope_tol_deg=1.0)
    assert len(mesh.triangles) == 2 * 130 * 130
    xs = np.unique(mesh.vertices[:, 0])
    assert np.allclose(np.diff(xs), 0.5)
    assert np.allclose(mesh.vertices[:, 2], world.height(mesh.vertices[:, 0], mesh.vertices[:, 1]), atol=1e-5)


def test_adaptive_mesh_is_watertight_along_block_edges(world):
    scene = build_scene(world, max_cell_m=1.0, min_cell_m=0.125, slope_tol_deg=1.0)
    # Rays exactly on block edges and corners, where blocks of different levels meet.
    edges = np.arange(-32.0, 32.5, 1.0)
    x, y = np.meshgrid(edges, np.linspace(-32, 32, 641))
    x, y = np.concatenate([x.ravel(), y.ravel()]), np.concatenate([y.ravel(), x.ravel()])
    hit = _down(scene, x, y, world.height(x, y) + 1.0)
    assert np.isfinite(hit["t_hit"]).all()


def test_trunks_are_upright_cylinders(world, scene):
    cx, cy = world.trunk_centers[12]
    base = world.trunk_base_z[12]
    r = world.spec.trees.radius_m
    ray = np.array([[cx + 3.0, cy, base + 1.0, -1.0, 0.0, 0.0]])
    hit = scene.cast(ray)
    assert hit["geometry_ids"][0] == scene.trunk_id
    assert hit["t_hit"][0] == pytest.approx(3.0 - r, abs=r * (1 - math.cos(math.pi / 16)) + 1e-3)
    above = scene.cast(np.array([[cx + 3.0, cy, base + world.spec.trees.height_m + 0.5, -1.0, 0.0, 0.0]]))
    assert not np.isfinite(above["t_hit"][0])
