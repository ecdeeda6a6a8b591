"""The banded factorisation (core/sgp/banded.py) against the dense reference (bound.factorize) on a real-shaped
scan: mean, variance, the ELBO and each of its terms; and the cases that must stay dense."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from threadpoolctl import ThreadpoolController

from core.sgp import SGPR, RQKernel, banded
from core.sgp.host import one_blas_thread

REFERENCE = RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0)


def _scan(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 16-beam scan (0.6 deg azimuth steps, returns inside 8 m) as the G-SGP sees it: (a, b) rad -> 8 - r m,
    azimuth-major; and the display grid to predict on."""
    rng = np.random.default_rng(seed)
    b, a = np.meshgrid(np.deg2rad(np.arange(-15.0, 16.0, 2.0)), np.deg2rad(np.arange(0.0, 360.0, 0.6)) - np.pi)
    r = np.where(b < 0, 0.322 / np.sin(np.maximum(-b, 1e-3)), np.inf)  # flat ground
    side = np.maximum(np.abs(np.sin(a)), 0.7)
    r = np.where(side > 0.7, np.minimum(r, 3.0 / side / np.cos(b)), r)  # walls left and right, 3 m away
    r = r + rng.normal(0.0, 0.01, r.shape)
    keep = r < 8.0
    x, y = np.stack([a[keep], b[keep]], 1), 8.0 - r[keep]
    grid = np.stack(np.meshgrid(np.linspace(-np.pi, np.pi, 126, endpoint=False), np.linspace(-0.27, 0.27, 25),
                                indexing="ij"), -1).reshape(-1, 2)
    return x, y, grid


def _pair(monkeypatch, kernel: RQKernel, **options) -> tuple[SGPR, SGPR]:
    x, y, _ = _scan()
    fitted = SGPR(kernel, **options).fit(x, y)
    with monkeypatch.context() as patch:
        patch.setattr(banded, "BAND_FRACTION", 0.0)  # every band too wide: the dense path
        dense = SGPR(kernel, **options).fit(x, y)
    return fitted, dense


@pytest.mark.parametrize(("noise", "variance", "dtype", "truncation", "tol"), [
    (1.0, 0.7, torch.float32, None, 2e-6), (0.01, 0.7, torch.float32, None, 2e-6),
    (0.01, 0.7, torch.float64, 1e-6, 2e-6),
    # cond(Sigma^-1) ~ 1e12: the banded path's 2-norm guarantee is relative to |Sigma| (and to s2 for the
    # variance, kss - k^T P k), while the float32 dense mean is itself 0.8 m from the float64 one here (measured)
    (1.0, 1e5, torch.float32, None, 1e-4)],
    ids=["reference", "noise-0.01", "float64", "variance-1e5"])
def test_banded_equals_dense(monkeypatch, noise, variance, dtype, truncation, tol):
    kernel = RQKernel(lengthscales=(0.09, 0.11), variance=variance, alpha=10.0)
    options = {"noise_variance": noise, "white_variance": 0.005, "num_inducing": 400, "dtype": dtype,
               "truncation": truncation}
    fitted, dense = _pair(monkeypatch, kernel, **options)
    assert fitted.factorization == "banded" and dense.factorization == "dense"
    _, _, grid = _scan()
    (m_band, v_band), (m_dense, v_dense) = fitted.predict(grid), dense.predict(grid)
    scale = np.abs(m_dense).max()
    if tol > 2e-6:   # ill-conditioned: float32 rounding (which changes with the thread count) moves both paths by
        # more than they differ; the banded one must be as close to the float64 dense posterior as the dense one is
        with monkeypatch.context() as patch:
            patch.setattr(banded, "BAND_FRACTION", 0.0)
            exact = SGPR(kernel, **{**options, "dtype": torch.float64, "truncation": 1e-6}).fit(*_scan()[:2])
        m_ref, v_ref = exact.predict(grid)
        for band_value, dense_value, ref in ((m_band, m_dense, m_ref), (v_band, v_dense, v_ref)):
            error_band, error_dense = np.abs(band_value - ref).max(), np.abs(dense_value - ref).max()
            assert error_band <= 1.25 * error_dense + tol * np.abs(ref).max(), (error_band, error_dense)
    else:
        np.testing.assert_allclose(m_band, m_dense, rtol=0, atol=tol * scale)
        np.testing.assert_allclose(v_band, v_dense, rtol=tol, atol=0.0)
    assert fitted.elbo() == pytest.approx(dense.elbo(), rel=1e-8)
    terms_abs = 1e-6 if tol <= 2e-6 else fitted.num_inducing_used * banded.BAND_TOL  # log-det moves <= M tol
    for name, value in dense.elbo_terms().items():
        assert fitted.elbo_terms()[name] == pytest.approx(value, rel=1e-7, abs=terms_abs), name


def test_band_is_a_fraction_of_m():
    """On the reference scan the factors' bands are well under M (the reason for the banded path)."""
    x, y, _ = _scan()
    gp = SGPR(REFERENCE, white_variance=0.005, num_inducing=400).fit(x, y)
    post = gp._posterior
    kuu = gp._with_white(post.cross.kuu()).numpy()
    budget = banded.BAND_TOL * (gp.white_variance + gp.jitter * REFERENCE.variance)
    assert gp.factorization == "banded"
    for matrix in (kuu, kuu + post.stats.kuf_kfu.numpy() / gp.noise_variance):
        assert banded.half_bandwidth(matrix, budget) < 0.4 * gp.num_inducing_used


@pytest.mark.parametrize(("kernel", "white"), [
    (RQKernel(lengthscales=(1.0, 1.0), variance=0.7, alpha=10.0), 0.005),  # every inducing point reaches all
    (REFERENCE, 0.0)], ids=["wide-band", "no-floor"])
def test_falls_back_to_dense(kernel, white):
    """A wide band (long lengthscales) and a Kuu without a diagonal floor (white = jitter = 0) stay dense."""
    x, y, grid = _scan()
    gp = SGPR(kernel, white_variance=white, jitter=0.0 if white == 0 else 1e-6, num_inducing=400,
              dtype=torch.float64).fit(x, y)
    assert gp.factorization == "dense"
    mean, var = gp.predict(grid)
    assert np.isfinite(mean).all() and np.isfinite(var).all()


def test_host_blas_runs_on_one_thread_and_is_restored():
    """Inside the engine's host linear algebra OpenBLAS has one thread (its spinning pool cost 20x under load);
    nested holders keep the limit, the last one out restores the user's setting, and a fit leaves it as found."""
    openblas = ThreadpoolController().select(internal_api="openblas")
    before = [info["num_threads"] for info in openblas.info()]
    with one_blas_thread():
        with one_blas_thread():
            assert {info["num_threads"] for info in openblas.info()} == {1}
        assert {info["num_threads"] for info in openblas.info()} == {1}
    assert [info["num_threads"] for info in openblas.info()] == before
    x, y, _ = _scan()
    SGPR(REFERENCE, white_variance=0.005, num_inducing=400).fit(x, y)
    assert [info["num_threads"] for info in openblas.info()] == before


def test_the_limit_holds_in_every_thread_whichever_set_a_limit_first():
    """threadpoolctl (>= 3.8) ignores limits set from any thread but its first "controlling" one; the engine's limit
    must hold when the visual chain's thread is the first holder too, in both chains side by side, and be restored
    by the last one out."""
    import threading

    openblas = ThreadpoolController().select(internal_api="openblas")
    before = [info["num_threads"] for info in openblas.info()]
    openblas.limit(limits=2).restore_original_limits()   # the main thread takes threadpoolctl's control and keeps it
    seen: dict[str, set[int]] = {}
    entered, recorded, done = threading.Event(), threading.Event(), threading.Event()

    def side_chain() -> None:
        with one_blas_thread():             # the first holder: sets the limit from a thread that does not control
            entered.set()
            seen["side"] = {info["num_threads"] for info in openblas.info()}
            recorded.wait(timeout=10)
        done.set()

    other = threading.Thread(target=side_chain)
    other.start()
    assert entered.wait(timeout=10)
    with one_blas_thread():                 # the main chain joins while the side chain holds the limit
        seen["main"] = {info["num_threads"] for info in openblas.info()}
        recorded.set()
        assert done.wait(timeout=10)
        seen["main, side gone"] = {info["num_threads"] for info in openblas.info()}
    other.join()
    assert seen == {"side": {1}, "main": {1}, "main, side gone": {1}}
    assert [info["num_threads"] for info in openblas.info()] == before     # the last one out restored them


def test_half_bandwidth_bounds_what_it_drops():
    """Entries beyond the band returned sum to at most the budget in every row; a wide band reads as M - 1."""
    m = 200
    offset = np.subtract.outer(np.arange(m), np.arange(m))
    matrix = (1.0 + offset**2 / 4.0) ** -3.0  # [M, M] decays with |i - j|
    for budget in (1e-2, 1e-4, 1e-6):
        b = banded.half_bandwidth(matrix, budget)
        assert 0 < b < banded.BAND_FRACTION * m
        assert np.where(np.abs(offset) > b, matrix, 0.0).sum(1).max() <= budget
        assert np.where(np.abs(offset) > b - 4, matrix, 0.0).sum(1).max() > budget  # and not much wider
    assert banded.half_bandwidth(np.where(np.abs(offset) <= 7, matrix, 0.0), 0.0) == 7
    assert banded.half_bandwidth(matrix, 1e-12) == m - 1  # wider than BAND_FRACTION M


def test_host_blas_limit_covers_an_openblas_loaded_after_it():
    """opencv brings its own OpenBLAS; imported after core.sgp.host, it is still held to one thread."""
    script = ("from core.sgp.host import one_blas_thread\nimport cv2\n"
              "from threadpoolctl import ThreadpoolController\n"
              "c = ThreadpoolController().select(internal_api='openblas')\n"
              "with one_blas_thread():\n    print(len(c.info()), sorted({i['num_threads'] for i in c.info()}))\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "2"}).stdout.split()
    assert int(out[0]) >= 3 and out[1:] == ["[1]"]
