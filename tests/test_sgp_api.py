"""core.sgp's public behaviour: inducing choices, fallbacks, typed errors, outputs, config constructor, devices."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from core.config import Config
from core.errors import EngineError
from core.sgp import SGPR, RQKernel, select_inducing
from core.sgp.inducing import stride_indices

KERNEL = RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0)


def _scan(n: int = 900, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.stack([rng.uniform(-np.pi, np.pi, n), rng.choice(np.linspace(-0.26, 0.26, 16), n)], 1)
    return x, 4.0 + np.sin(3 * x[:, 0]) + 2 * x[:, 1]


def _gp(**kwargs) -> SGPR:
    options = {"noise_variance": 1.0, "white_variance": 0.005, "num_inducing": 100} | kwargs
    return SGPR(KERNEL, **options)


def test_stride_is_the_reference_rule():
    x, y = _scan(n=950)
    gp = _gp().fit(x, y)
    expected = x[list(range(0, 950, max(1, int(950 / 100))))]             # vg_nav_node.py, SGP2D
    np.testing.assert_array_equal(gp.inducing_points, expected.astype(np.float32))
    assert gp.num_inducing_used == len(expected) == 106                    # ceil(950 / 9): a few more than M
    assert list(stride_indices(10, 4)) == [0, 2, 4, 6, 8]


def test_fewer_points_than_inducing_uses_all_points():
    x, y = _scan(n=30)
    for method in ("stride", "kmeans", "grid"):
        gp = _gp(inducing=method).fit(x, y)
        assert gp.num_inducing_used == 30
        np.testing.assert_array_equal(gp.inducing_points, x.astype(np.float32))


def test_kmeans_is_deterministic_per_seed_and_grid_covers_the_box():
    x, _ = _scan()
    xt = torch.as_tensor(x)
    a = select_inducing(xt, 50, "kmeans", lengthscales=KERNEL.lengthscales, seed=1)
    b = select_inducing(xt, 50, "kmeans", lengthscales=KERNEL.lengthscales, seed=1)
    c = select_inducing(xt, 50, "kmeans", lengthscales=KERNEL.lengthscales, seed=2)
    assert a.shape == (50, 2) and torch.equal(a, b) and not torch.equal(a, c)
    g = select_inducing(xt, 200, "grid", lengthscales=KERNEL.lengthscales)
    assert 150 <= len(g) <= 250
    assert torch.allclose(g.min(0).values, xt.min(0).values) and torch.allclose(g.max(0).values, xt.max(0).values)
    azimuths, elevations = g[:, 0].unique(), g[:, 1].unique()
    assert len(azimuths) * len(elevations) == len(g) and len(azimuths) > len(elevations)



def test_set_state_conditions_again_as_a_fresh_fit():
    """set_state (the optimiser's way in) keeps the data and gives what a fresh fit with that state gives."""
    x, y = _scan()
    z = x[::15] + 0.003
    other = RQKernel(lengthscales=(0.2, 0.05), variance=1.3, alpha=2.5)
    moved = _gp().fit(x, y).set_state(kernel=other, white_variance=0.01, noise_variance=0.5, inducing_points=z)
    fresh = SGPR(other, noise_variance=0.5, white_variance=0.01, num_inducing=100).fit(x, y, inducing_points=z)
    assert moved.hyperparameters == fresh.hyperparameters
    np.testing.assert_array_equal(moved.inducing_points, fresh.inducing_points)
    np.testing.assert_array_equal(moved.predict(x[:40])[1], fresh.predict(x[:40])[1])
    assert moved.elbo() == fresh.elbo()
    data = moved.data
    assert data.x.shape == (len(x), 2) and data.y.shape == (len(x),) and data.z.shape == (len(z), 2)
    with pytest.raises(EngineError, match="fit"):
        _gp().set_state(noise_variance=0.5)
    with pytest.raises(ValueError, match="noise_variance > 0"):
        moved.set_state(noise_variance=0.0)
    assert moved.noise_variance == 0.5   # a refused state changes nothing

def test_explicit_inducing_points_and_outputs():
    x, y = _scan()
    z = x[::20]
    gp = _gp().fit(torch.as_tensor(x), torch.as_tensor(y), inducing_points=z)
    np.testing.assert_array_equal(gp.inducing_points, z.astype(np.float32))
    xs = x[:7] + 0.01
    mean, var = gp.predict(xs)
    assert isinstance(mean, np.ndarray) and mean.shape == var.shape == (7,) and mean.dtype == np.float32
    np.testing.assert_array_equal(gp.predict_mean(xs), mean)
    tmean, tvar = gp.predict(xs, as_numpy=False)
    assert isinstance(tmean, torch.Tensor) and tmean.dtype == torch.float32
    np.testing.assert_array_equal(tvar.numpy(), var)
    empty_mean, empty_var = gp.predict(np.zeros((0, 2)))
    assert empty_mean.shape == empty_var.shape == (0,)
    assert gp.predict_mean(np.zeros((0, 2))).shape == (0,)


def test_float32_follows_float64():
    x, y = _scan()
    xs = _scan(n=200, seed=5)[0]
    g32, g64 = _gp(dtype=torch.float32).fit(x, y), _gp(dtype="float64").fit(x, y)
    (m32, v32), (m64, v64) = g32.predict(xs), g64.predict(xs)
    assert np.abs(m32 - m64).max() / np.abs(m64).max() < 1e-4
    assert (np.abs(v32 - v64) / v64).max() < 1e-3
    assert g32.elbo() == pytest.approx(g64.elbo(), rel=1e-5)


def test_bad_input_is_a_typed_error():
    x, y = _scan()
    with pytest.raises(EngineError, match="empty"):
        _gp().fit(np.zeros((0, 2)), np.zeros(0))
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(EngineError, match="non-finite"):
        _gp().fit(bad, y)
    with pytest.raises(EngineError, match="non-finite"):
        _gp().fit(x, np.where(np.arange(len(y)) == 5, np.inf, y))
    with pytest.raises(EngineError, match=r"shape \(n, 2\)"):
        _gp().fit(x[:, :1], y)
    with pytest.raises(EngineError, match="rows but y has"):
        _gp().fit(x, y[:-1])
    with pytest.raises(EngineError, match="fit"):
        _gp().predict(x)
    with pytest.raises(EngineError, match="fit"):
        _ = _gp().inducing_points
    with pytest.raises(EngineError, match="not positive definite"):     # duplicated Z, no white, no jitter
        _gp(white_variance=0.0, jitter=0.0).fit(x, y, inducing_points=np.repeat(x[:5], 2, axis=0))
    with pytest.raises(ValueError, match="inducing must be one of"):
        _gp(inducing="random")
    with pytest.raises(ValueError, match="dtype"):
        _gp(dtype=torch.float16)


def test_from_params_reads_the_config():
    cfg = Config()
    gp = SGPR.from_params(cfg.visual.n_kernel, num_inducing=cfg.visual.n_num_inducing, inducing="stride",
                          device=cfg.engine.device, dtype=cfg.engine.dtype, jitter=cfg.engine.jitter)
    assert gp.hyperparameters == {"lengthscales": (0.11, 0.15), "variance": 0.7, "alpha": 10.0,
                                  "white_variance": 0.005, "noise_variance": 1.0}
    assert gp.num_inducing == 300 and gp.dtype == torch.float32 and gp.jitter == 1e-6


def test_tiny_float32_kernel_values_are_flushed():
    """A block whose values can fall below 1e-18 is thresholded (subnormal products slow BLAS threads)."""
    x, y = _scan()
    kernel = RQKernel(lengthscales=(0.09, 0.002), variance=0.7, alpha=10.0)   # elevation pairs decay fast
    gp = SGPR(kernel, white_variance=0.005, num_inducing=100).fit(x, y)
    cross = gp._posterior.cross
    u, _ = cross._sorted(torch.as_tensor(x, dtype=torch.float32))
    plan = cross._plan(u)
    assert any(flush for _, _, flush in plan.blocks)
    values = torch.cat([kb.flatten() for _, _, kb in cross._blocks(u)])
    assert not bool(((values > 0) & (values < 1e-18)).any())
    assert np.isfinite(gp.predict(x[:50])[1]).all()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    x, y = _scan()
    cpu = _gp().fit(x, y)
    gpu = _gp(device="cuda").fit(x, y)
    (mc, vc), (mg, vg) = cpu.predict(x[:100]), gpu.predict(x[:100])
    np.testing.assert_allclose(mg, mc, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(vg, vc, rtol=1e-3)
    assert gpu.predict(x[:5], as_numpy=False)[0].device.type == "cuda"


def test_points_beyond_every_inducing_window_get_the_prior():
    x, _ = _scan()
    x = x[np.abs(x[:, 0]) < 1.0]
    gp = _gp().fit(x, 4.0 + np.sin(3 * x[:, 0]))
    far = np.array([[3.0, 0.0], [-3.0, 0.1]])                           # 2 rad (22 lengthscales) away
    mean, var = gp.predict(far)
    np.testing.assert_allclose(mean, 0.0, atol=1e-6)
    np.testing.assert_allclose(var, KERNEL.variance + 0.005, rtol=1e-6)
