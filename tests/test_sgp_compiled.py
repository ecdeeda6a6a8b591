"""The compiled CPU kernels (core/sgp/compiled.py) against the references: the dense float64 sums, the Python
selected inversion, torch's block loop, and the float64 dense SGPR (the oracle: relative error <= 2e-3)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from core.sgp import SGPR, RQKernel, banded, kernels_cpu
from core.sgp.blocks import CrossCovariance

compiled = pytest.importorskip("core.sgp.compiled")
REFERENCE = RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0)


def _scan(seed: int = 0, step_deg: float = 0.6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 16-beam scan as the G-SGP sees it ((a, b) rad -> 8 - r m: flat ground, walls 3 m left and right, a box
    ahead), azimuth-major, and the display grid with the threshold rows."""
    rng = np.random.default_rng(seed)
    b, a = np.meshgrid(np.deg2rad(np.arange(-15.0, 16.0, 2.0)), np.deg2rad(np.arange(0.0, 360.0, step_deg)) - np.pi)
    r = np.where(b < 0, 0.322 / np.sin(np.maximum(-b, 1e-3)), np.inf)
    side = np.maximum(np.abs(np.sin(a)), 0.7)
    r = np.where(side > 0.7, np.minimum(r, 3.0 / side / np.cos(b)), r)
    r = np.where((np.abs(a) < 0.3) & (b < 0.1), np.minimum(r, 2.0 / np.cos(a)), r)
    r = r + rng.normal(0.0, 0.01, r.shape)
    keep = r < 8.0
    grid = np.stack(np.meshgrid(np.linspace(-np.pi, np.pi, 126, endpoint=False), np.linspace(-0.27, 0.27, 25),
                                indexing="ij"), -1).reshape(-1, 2)
    return np.stack([a[keep], b[keep]], 1), 8.0 - r[keep], grid


def _dense_reference(monkeypatch, kernel: RQKernel, x: np.ndarray, y: np.ndarray, **options) -> SGPR:
    """The float64 dense SGPR on the torch path, every pair kept (the oracle)."""
    with monkeypatch.context() as patch:
        patch.setattr(banded, "BAND_FRACTION", 0.0)
        return SGPR(kernel, dtype=torch.float64, truncation=0.0, compiled=False, **options).fit(x, y)


def test_fit_sums_equal_dense_float64():
    x, y, _ = _scan(step_deg=3.0)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    z = xt[::7]
    cross = CrossCovariance(REFERENCE, z, tol=0.0, compiled=True)     # every pair: the whole window
    gram, kuf_y = cross.stats(xt, yt)
    kuf = REFERENCE.K(z[cross.order], xt)                               # [M, N] dense float64
    torch.testing.assert_close(gram, kuf @ kuf.T, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(kuf_y, kuf @ yt, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(cross.kuu(), REFERENCE.K(z[cross.order], z[cross.order]), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("alpha", [10.0, 1.5, 3.0])
def test_predictive_sums_equal_dense(alpha):
    kernel = RQKernel(lengthscales=(0.2, 0.15), variance=1.3, alpha=alpha)
    x, _, grid = _scan(step_deg=3.0)
    z = torch.as_tensor(x[::9])
    cross = CrossCovariance(kernel, z, tol=0.0, compiled=True)
    m = len(z)
    rng = np.random.default_rng(1)
    w = torch.as_tensor(rng.normal(size=m))
    a = rng.normal(size=(m, m))
    p = torch.as_tensor(a @ a.T / m)
    xs = torch.as_tensor(grid[::5])
    mean, var = cross.predict(xs, w, p, 2.0)
    ks = kernel.K(xs, z[cross.order])                                    # [S, M]
    torch.testing.assert_close(mean, ks @ w, rtol=1e-11, atol=1e-12)
    torch.testing.assert_close(var, 2.0 - ((ks @ p) * ks).sum(1), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("band", [0, 5, 30])
def test_selected_inverse_matches_python_and_inverse(band):
    rng = np.random.default_rng(2)
    m, b = 130, 12
    a = np.zeros((m, m))
    for k in range(b + 1):        # a banded SPD matrix: diagonally dominant
        values = rng.normal(size=m - k) * 0.3
        a += np.diag(values, -k) + (np.diag(values, k) if k else 0)
    a += np.eye(m) * (2.0 + np.abs(a).sum(1).max())
    factor = banded._cholesky(a, b, "test")
    want = max(band, b)
    z = compiled.selected_inverse(factor, want, 48)
    np.testing.assert_allclose(z, banded._selected_inverse(factor, want, compiled=False), rtol=0, atol=1e-14)
    inverse = np.linalg.inv(a)
    inside = np.abs(np.subtract.outer(np.arange(m), np.arange(m))) <= want
    np.testing.assert_allclose(z[inside], inverse[inside], rtol=0, atol=1e-13)


@pytest.mark.parametrize(("noise", "dtype"), [(1.0, torch.float32), (0.01, torch.float32), (0.01, torch.float64)],
                         ids=["reference", "noise-0.01", "float64"])
def test_compiled_sgpr_meets_the_oracle(monkeypatch, noise, dtype):
    """Relative error <= 2e-3 against the float64 dense reference, and no farther from it than torch's blocks."""
    x, y, grid = _scan()
    options = {"noise_variance": noise, "white_variance": 0.005, "num_inducing": 400}
    exact = _dense_reference(monkeypatch, REFERENCE, x, y, **options)
    m0, v0 = exact.predict(grid)
    fast = SGPR(REFERENCE, dtype=dtype, **options).fit(x, y)
    slow = SGPR(REFERENCE, dtype=dtype, compiled=False, **options).fit(x, y)
    assert fast._posterior.cross.compiled is not None and slow._posterior.cross.compiled is None
    assert fast.factorization == slow.factorization
    (m1, v1), (m2, v2) = fast.predict(grid), slow.predict(grid)
    for got, other, ref in ((m1, m2, m0), (v1, v2, v0)):
        error = np.abs(got - ref).max() / np.abs(ref).max()
        assert error <= 2e-3, error
        assert np.abs(got - ref).max() <= 1.01 * np.abs(other - ref).max() + 1e-9
    assert fast.elbo() == pytest.approx(exact.elbo(), rel=1e-4)


def test_the_g_sgps_truncation_meets_the_oracle_and_keeps_its_lnps(monkeypatch):
    """The G-SGP's float32 truncation (geometry.truncation, 1e-5): the engine's G-SGP takes it (float64 keeps its
    1e-12), its windows are narrower than at 1e-6, and on the scan its mean and variance stay within 2e-3 of the
    float64 dense reference (relative) with the same V_th, free cells and G-LNPs."""
    from core import geometry
    from core.config import Config, with_changes
    from core.grids import grid_axes, grid_points, split_predictions

    cfg = Config()
    geo = cfg.geometry
    assert geo.truncation == 1e-5
    x, y, _ = _scan()
    occ = type("Occupancy", (), {"inputs": x, "occupancy": y})()
    gp = geometry.fit_g_sgp(occ, cfg, tune=False)
    assert gp.truncation == geo.truncation and gp.dtype == torch.float32
    wide = SGPR.from_params(geo.kernel, num_inducing=geo.num_inducing).fit(x, y)
    assert gp._posterior.cross.reach < wide._posterior.cross.reach            # fewer pairs than at 1e-6
    assert geometry.fit_g_sgp(occ, with_changes(cfg, {"engine.dtype": "float64"}), tune=False).truncation == 1e-12
    k = geo.kernel
    kernel = RQKernel((k.lengthscale_azimuth_rad, k.lengthscale_elevation_rad), k.variance, k.alpha)
    exact = _dense_reference(monkeypatch, kernel, x, y, noise_variance=k.noise_variance,
                             white_variance=k.white_variance, num_inducing=geo.num_inducing)
    axes = [grid_axes(g) for g in (geo.surface_grid, geo.threshold_grid, geo.lnp_grid)]
    xs = np.concatenate([grid_points(*a) for a in axes])
    found = []
    for model in (exact, gp):
        mean, var = model.predict(xs)
        grids = split_predictions(axes, np.asarray(mean, np.float64), np.asarray(var, np.float64))
        v_th = geometry.variance_threshold(grids[1], geo)
        lnps, free, _ = geometry.find_g_lnps(grids[2], v_th, geo, np.eye(4))
        found.append((np.asarray(mean, np.float64), np.asarray(var, np.float64), v_th, free, lnps))
    (m0, v0, t0, f0, l0), (m1, v1, t1, f1, l1) = found
    assert np.abs(m1 - m0).max() / np.abs(m0).max() <= 2e-3 and np.abs(v1 - v0).max() / np.abs(v0).max() <= 2e-3
    assert t1 == pytest.approx(t0, rel=1e-4) and np.array_equal(f1, f0) and len(l0) > 0
    assert np.allclose(np.stack([l1.azimuth, l1.elevation, l1.rho]), np.stack([l0.azimuth, l0.elevation, l0.rho]))


def test_background_warm_up_falls_back_to_torch(monkeypatch):
    """While the kernels load in the background, a fit takes torch's block loop instead of waiting."""
    monkeypatch.setattr(kernels_cpu, "_ready", type(kernels_cpu._ready)())     # not ready yet
    monkeypatch.setitem(kernels_cpu._state, "background", True)
    x, y, _ = _scan(step_deg=3.0)
    gp = SGPR(REFERENCE, num_inducing=50).fit(x, y)
    assert gp._posterior.cross.compiled is None
    monkeypatch.setitem(kernels_cpu._state, "background", False)
    assert SGPR(REFERENCE, num_inducing=50).fit(x, y)._posterior.cross.compiled is not None
