"""core.sgp against an external SGPR: GPyTorch's InducingPointKernel (Titsias' bound with its trace term).

Same data, kernel, noise and inducing points. GPyTorch has no White kernel, so `_GPflowWhite` adds GPflow's:
its variance on the diagonal of K(A, A) when both arguments are the same input set (Kuu, and the diagonals of
Kff and Kss), zero between different sets (Kuf, Kus). Our relative jitter goes on that full-matrix diagonal only,
as GPflow adds its jitter to Kuu alone.

GPyTorch's `sgpr_diagonal_correction` (on by default) adds diag(K - Q) to the train covariance at prediction, a
FITC-like change that moves the mean; it is switched off. Its latent variance is then that of the low-rank
process, Qss - Qsf (Qff + s_n I)^-1 Qfs; Titsias' (and GPflow's) predictive adds the Nystrom residual
k(s, s) - Qss, which we take from GPyTorch too: the base kernel's diagonal minus its prior Qss.
"""

from __future__ import annotations

import gpytorch
import numpy as np
import pytest
import torch

from core.sgp import SGPR, RQKernel

KERNEL = RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0)
WHITE, JITTER = 0.005, 1e-6


class _GPflowWhite(gpytorch.kernels.Kernel):
    """GPflow's White kernel: `variance` I on K(A, A) (plus `extra` on full matrices), zero for K(A, B)."""

    def __init__(self, variance: float, extra: float) -> None:
        super().__init__()
        self.variance, self.extra = variance, extra

    def forward(self, x1, x2, diag=False, **params):
        if diag:
            return torch.full(x1.shape[:-1], self.variance, dtype=x1.dtype, device=x1.device)
        if x1.shape == x2.shape and torch.equal(x1, x2):
            return (self.variance + self.extra) * torch.eye(x1.shape[-2], dtype=x1.dtype, device=x1.device)
        return torch.zeros(x1.shape[-2], x2.shape[-2], dtype=x1.dtype, device=x1.device)


class _GPyTorchSGPR(gpytorch.models.ExactGP):
    def __init__(self, x, y, z, noise: float) -> None:
        like = {"dtype": x.dtype}
        likelihood = gpytorch.likelihoods.GaussianLikelihood().to(**like)
        super().__init__(x, y, likelihood)
        rq = gpytorch.kernels.RQKernel(ard_num_dims=2).to(**like)    # in the data's dtype before setting values
        scaled = gpytorch.kernels.ScaleKernel(rq).to(**like)
        base = scaled + _GPflowWhite(WHITE, JITTER * KERNEL.variance)
        self.mean_module = gpytorch.means.ZeroMean()
        self.covar_module = gpytorch.kernels.InducingPointKernel(base, inducing_points=z.clone(),
                                                                 likelihood=likelihood)
        likelihood.noise = torch.tensor(noise, **like)
        rq.lengthscale = torch.tensor(KERNEL.lengthscales, **like)
        rq.alpha = torch.tensor(KERNEL.alpha, **like)
        scaled.outputscale = torch.tensor(KERNEL.variance, **like)

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def _gpytorch(x, y, z, xs, noise: float) -> tuple[float, np.ndarray, np.ndarray]:
    """GPyTorch's ELBO (its exact MLL times N, trace term included) and latent mean and variance at xs."""
    model = _GPyTorchSGPR(x, y, z, noise)
    with gpytorch.settings.fast_computations(False, False, False), gpytorch.settings.max_cholesky_size(10**6), \
            gpytorch.settings.sgpr_diagonal_correction(False):
        model.train()
        mll = gpytorch.mlls.ExactMarginalLogLikelihood(model.likelihood, model)
        with torch.no_grad():
            elbo = float(mll(model(x), y)) * len(x)
        model.eval()
        with torch.no_grad():
            f = model(xs)
            kss = model.covar_module.base_kernel(xs, diag=True)        # k(s, s) + white
            qss = model.covar_module(xs).diagonal()                    # the low-rank prior Qss
            var = kss - qss + f.variance
            return elbo, f.mean.double().numpy(), var.double().numpy()


def _scan_like(dtype: torch.dtype, n: int = 800):
    """(azimuth, elevation) inputs on beams over a half circle and a smooth range-like target."""
    g = torch.Generator().manual_seed(7)
    beams = torch.linspace(-0.26, 0.26, 8, dtype=torch.float64)
    a = torch.rand(n, generator=g, dtype=torch.float64) * 3.0 - 1.5
    b = beams[torch.randint(8, (n,), generator=g)]
    x = torch.stack([a, b], 1)
    y = 3.0 + 2.0 * torch.sin(2 * a) * (b + 0.3) + 0.05 * torch.randn(n, generator=g, dtype=torch.float64)
    xs = torch.stack(torch.meshgrid(torch.linspace(-1.6, 1.6, 40, dtype=torch.float64),
                                    torch.linspace(-0.3, 0.35, 10, dtype=torch.float64), indexing="ij"), -1)
    return x.to(dtype), y.to(dtype), xs.reshape(-1, 2).to(dtype)


def _relative(ours: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(ours - ref).max() / np.abs(ref).max())


@pytest.mark.parametrize("noise", [1.0, 0.01])
def test_float64_agrees_with_gpytorch(noise):
    x, y, xs = _scan_like(torch.float64)
    gp = SGPR(KERNEL, noise_variance=noise, white_variance=WHITE, jitter=JITTER, num_inducing=120,
              dtype=torch.float64).fit(x, y)
    z = torch.as_tensor(gp.inducing_points)
    elbo, mean, var = _gpytorch(x, y, z, xs, noise)
    m, v = gp.predict(xs)
    assert _relative(m, mean) < 1e-8                                  # the requirement is 1e-4; we see ~1e-12
    assert float(np.max(np.abs(v - var) / var)) < 1e-8
    assert gp.elbo() == pytest.approx(elbo, rel=1e-8)


@pytest.mark.parametrize("noise", [1.0, 0.01])
def test_float32_agrees_with_gpytorch_float64(noise):
    """Our float32 against GPyTorch in float64 (the stricter reference) within 1e-3."""
    x, y, xs = _scan_like(torch.float64)
    gp = SGPR(KERNEL, noise_variance=noise, white_variance=WHITE, jitter=JITTER, num_inducing=120,
              dtype=torch.float32).fit(x.float(), y.float())
    z = torch.as_tensor(gp.inducing_points).double()
    elbo, mean, var = _gpytorch(x.float().double(), y.float().double(), z, xs.float().double(), noise)
    m, v = gp.predict(xs.float())
    assert _relative(m, mean) < 1e-3
    assert float(np.max(np.abs(v - var) / var)) < 1e-3
    assert gp.elbo() == pytest.approx(elbo, rel=1e-3)
