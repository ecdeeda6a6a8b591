"""Hyperparameter fitting: the ELBO rises, known lengthscales come back, the best iterate is kept, cancel works."""

from __future__ import annotations

import pytest
import torch

from core.sgp import SGPR, RQKernel, maximize_elbo

F64 = torch.float64
TRUE = RQKernel(lengthscales=(0.3, 0.15), variance=1.0, alpha=3.0)
NOISE = 0.01


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """The objective is many small ops: on a shared 2-core machine two threads mostly wait on each other."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def prior_draw() -> tuple[torch.Tensor, torch.Tensor]:
    """400 points on [0, 2] x [0, 1] and y = f + e with f drawn from the RQ prior TRUE, e ~ N(0, 0.01)."""
    g = torch.Generator().manual_seed(11)
    x = torch.rand(400, 2, generator=g, dtype=F64) * torch.tensor([2.0, 1.0], dtype=F64)
    k = TRUE.K(x, x) + 1e-8 * torch.eye(len(x), dtype=F64)
    f = torch.linalg.cholesky(k) @ torch.randn(len(x), generator=g, dtype=F64)
    return x, f + NOISE ** 0.5 * torch.randn(len(x), generator=g, dtype=F64)


def _wrong_start(x: torch.Tensor, y: torch.Tensor, **kwargs) -> SGPR:
    kernel = RQKernel(lengthscales=(1.0, 1.0), variance=0.3, alpha=1.0)
    return SGPR(kernel, noise_variance=NOISE, num_inducing=80, inducing="kmeans", dtype=F64, **kwargs).fit(x, y)


def test_lbfgs_raises_the_elbo_and_recovers_the_lengthscales(prior_draw):
    gp = _wrong_start(*prior_draw)
    start = gp.elbo()
    history = maximize_elbo(gp, iterations=25, optimizer="lbfgs")
    assert history[0] == pytest.approx(start, rel=1e-8)
    assert gp.elbo() > start + 1000.0                                  # from about -5.5e3 to about +100
    assert gp.elbo() == pytest.approx(max(history), rel=1e-6)          # the model holds the best iterate
    l_azimuth, l_elevation = gp.hyperparameters["lengthscales"]
    assert l_azimuth == pytest.approx(0.3, rel=0.25)
    assert l_elevation == pytest.approx(0.15, rel=0.25)
    assert gp.hyperparameters["noise_variance"] == NOISE               # not fitted unless asked
    # at the optimum, huge Adam steps only make things worse: the model keeps its start
    best, best_params = gp.elbo(), gp.hyperparameters
    history = maximize_elbo(gp, iterations=3, optimizer="adam", learning_rate=3.0)
    assert max(history[1:]) < best
    assert gp.elbo() == pytest.approx(best, rel=1e-12) and gp.hyperparameters == best_params


def test_adam_with_noise_and_inducing_points(prior_draw):
    gp = _wrong_start(*prior_draw, white_variance=0.01)
    z0 = gp.inducing_points.copy()
    history = maximize_elbo(gp, iterations=25, optimizer="adam", learning_rate=0.1, fit_noise=True, fit_inducing=True)
    assert len(history) == 26 and history[-1] > history[0]
    assert gp.elbo() == pytest.approx(max(history), rel=1e-6)
    params = gp.hyperparameters
    assert params["noise_variance"] != NOISE and params["white_variance"] != 0.01
    assert (gp.inducing_points != z0).any()


def test_callback_sees_each_iteration_and_cancels(prior_draw):
    seen: list[tuple[int, float]] = []
    gp = _wrong_start(*prior_draw)
    history = maximize_elbo(gp, iterations=30, callback=lambda i, e: seen.append((i, e)) or i < 3)
    assert [i for i, _ in seen] == [1, 2, 3] and len(history) == 4
    assert [e for _, e in seen] == history[1:]


def test_bad_optimizer_arguments(prior_draw):
    gp = _wrong_start(*prior_draw)
    with pytest.raises(ValueError, match="optimizer must be one of"):
        maximize_elbo(gp, optimizer="sgd")
    with pytest.raises(ValueError, match="learning_rate"):
        maximize_elbo(gp, learning_rate=0.0)
