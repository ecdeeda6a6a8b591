"""core.sgp against a dense GP computed by hand (float64): each term of the bound, the posterior, M = N.

The dense side builds the N x N matrices directly from the definitions (Titsias 2009):
    Qff = Kfu Kuu^-1 Kuf,  ELBO = log N(y | 0, Qff + s_n I) - tr(Kff - Qff) / (2 s_n)
    mean = Qsf (Qff + s_n I)^-1 y,  var = k(s, s) + white - Qsf (Qff + s_n I)^-1 Qfs   (Qss cancels: DTC)
with GPflow's white-term placement: white on Kuu's diagonal and in k(x, x), not in Kuf or Ksu.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from core.sgp import SGPR, RQKernel

F64 = torch.float64
KERNEL = RQKernel(lengthscales=(0.4, 0.7), variance=0.8, alpha=3.0)


def _data(n: int = 80, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 2, generator=g, dtype=F64) * torch.tensor([4.0, 2.0], dtype=F64) - 1.0
    y = torch.sin(2 * x[:, 0]) * torch.cos(x[:, 1]) + 0.1 * torch.randn(n, generator=g, dtype=F64)
    xs = torch.rand(50, 2, generator=g, dtype=F64) * torch.tensor([5.0, 3.0], dtype=F64) - 1.5
    return x, y, xs


def _dense(kernel: RQKernel, x, y, z, xs, *, noise: float, white: float, jitter: float):
    """Dense-by-hand ELBO terms and posterior, float64."""
    kuu = kernel.K(z, z) + (white + jitter * kernel.variance) * torch.eye(len(z), dtype=F64)
    kuf, kus = kernel.K(z, x), kernel.K(z, xs)
    qff = kuf.T @ torch.linalg.solve(kuu, kuf)                         # [N, N]
    qsf = kus.T @ torch.linalg.solve(kuu, kuf)                         # [S, N]
    cov = qff + noise * torch.eye(len(x), dtype=F64)
    n = len(x)
    terms = {"const": -0.5 * n * math.log(2 * math.pi),
             "logdet": float(-0.5 * torch.logdet(cov)),
             "quad": float(-0.5 * y @ torch.linalg.solve(cov, y)),
             "trace": float(-0.5 * (n * (kernel.variance + white) - torch.trace(qff)) / noise)}
    mean = qsf @ torch.linalg.solve(cov, y)
    var = kernel.variance + white - (qsf * torch.linalg.solve(cov, qsf.T).T).sum(1)
    return terms, mean.numpy(), var.numpy()


@pytest.mark.parametrize("white", [0.0, 0.05])
def test_each_bound_term_and_posterior_match_dense(white):
    x, y, xs = _data()
    z = x[::4]                                                         # 20 inducing points
    gp = SGPR(KERNEL, noise_variance=0.3, white_variance=white, jitter=1e-6, dtype=F64).fit(x, y, z)
    terms, mean, var = _dense(KERNEL, x, y, z, xs, noise=0.3, white=white, jitter=1e-6)
    ours = gp.elbo_terms()
    for name, value in terms.items():
        assert ours[name] == pytest.approx(value, rel=1e-10, abs=1e-10), name
    assert gp.elbo() == pytest.approx(sum(terms.values()), rel=1e-12)
    m, v = gp.predict(xs)
    np.testing.assert_allclose(m, mean, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(v, var, rtol=1e-9, atol=1e-11)
    assert v.min() >= white                                            # the white term is part of f's variance


def test_inducing_at_all_data_is_the_exact_gp():
    """Z = X, white = 0: Qff = Kff, the trace term vanishes and SGPR is exact GP regression."""
    x, y, xs = _data(n=40)
    noise = 0.2
    gp = SGPR(KERNEL, noise_variance=noise, white_variance=0.0, jitter=1e-12, dtype=F64,
              num_inducing=40).fit(x, y)
    assert gp.num_inducing_used == 40
    kff = KERNEL.K(x, x) + noise * torch.eye(40, dtype=F64)
    ksf = KERNEL.K(xs, x)
    mean = ksf @ torch.linalg.solve(kff, y)
    var = KERNEL.variance - (ksf * torch.linalg.solve(kff, ksf.T).T).sum(1)
    log_ml = -0.5 * (y @ torch.linalg.solve(kff, y) + torch.logdet(kff) + 40 * math.log(2 * math.pi))
    m, v = gp.predict(xs)
    np.testing.assert_allclose(m, mean.numpy(), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(v, var.numpy(), rtol=1e-6, atol=1e-8)
    assert gp.elbo_terms()["trace"] == pytest.approx(0.0, abs=1e-6)
    assert gp.elbo() == pytest.approx(float(log_ml), rel=1e-8)


@pytest.mark.parametrize(("alpha", "tol"), [(10.0, 1e-8), (2.5, 1e-5)])
def test_truncated_blocks_match_dense(alpha, tol):
    """Azimuth-local blocks (pairs with k < tol s2 dropped) against tol = 0 (every pair); integer and real alpha."""
    g = torch.Generator().manual_seed(3)
    shift = torch.tensor([3.0, 0.25], dtype=F64)
    x = torch.rand(1500, 2, generator=g, dtype=F64) * torch.tensor([6.0, 0.5], dtype=F64) - shift
    y = torch.sin(3 * x[:, 0]) + x[:, 1]
    xs = torch.rand(300, 2, generator=g, dtype=F64) * torch.tensor([6.0, 0.6], dtype=F64) - shift
    kernel = RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=alpha)
    dense = SGPR(kernel, white_variance=0.005, num_inducing=100, dtype=F64, truncation=0.0).fit(x, y)
    local = SGPR(kernel, white_variance=0.005, num_inducing=100, dtype=F64, truncation=tol).fit(x, y)
    scaled_span = 6.0 / (0.09 * math.sqrt(2 * alpha))
    assert local._posterior.cross.reach < scaled_span / 2                      # the local plan really drops pairs
    (m0, v0), (m1, v1) = dense.predict(xs), local.predict(xs)
    np.testing.assert_allclose(m1, m0, rtol=0, atol=20 * tol * np.abs(m0).max())
    np.testing.assert_allclose(v1, v0, rtol=20 * tol)
    assert local.elbo() == pytest.approx(dense.elbo(), rel=tol)


@pytest.mark.parametrize("d", [1, 3])
def test_other_input_dimensions_match_dense(d):
    g = torch.Generator().manual_seed(d)
    x = torch.rand(60, d, generator=g, dtype=F64)
    y = torch.cos(3 * x.sum(1))
    xs = torch.rand(20, d, generator=g, dtype=F64)
    kernel = RQKernel(lengthscales=(0.3,) * d, variance=1.2, alpha=4.0)
    gp = SGPR(kernel, noise_variance=0.1, white_variance=0.01, num_inducing=15, dtype=F64).fit(x, y)
    terms, mean, var = _dense(kernel, x, y, torch.as_tensor(gp.inducing_points), xs, noise=0.1, white=0.01,
                              jitter=1e-6)
    m, v = gp.predict(xs)
    np.testing.assert_allclose(m, mean, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(v, var, rtol=1e-9)
    assert gp.elbo() == pytest.approx(sum(terms.values()), rel=1e-10)
