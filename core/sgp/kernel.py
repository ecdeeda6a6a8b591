"""The rational-quadratic kernel with one lengthscale per input dimension (GPflow's `RationalQuadratic`).

    k(x, x') = s2 (1 + r2 / (2 alpha))^-alpha,     r2 = sum_d ((x_d - x'_d) / l_d)^2

where:
    s2      signal variance (squared output units)
    l_d     lengthscale of input dimension d (input units, rad for (azimuth, elevation))
    alpha   relative weighting of lengthscales: alpha -> inf gives the RBF kernel

The kernel holds no data. `rq` is the differentiable dense evaluation (used for hyperparameter fitting and as
the reference in tests); `cutoff` tells the fast path in `blocks.py` how far apart along one dimension two
points must be for k / s2 to fall below a tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor


def rq(x1: Tensor, x2: Tensor, lengthscales: Tensor, variance: Tensor, alpha: Tensor) -> Tensor:
    """Dense RQ kernel matrix [N1, N2] from inputs [N1, D], [N2, D] and tensor hyperparameters (autograd-safe)."""
    d = (x1[:, None, :] - x2[None, :, :]) / lengthscales  # [N1, N2, D]
    r2 = (d * d).sum(-1)  # [N1, N2]
    return variance * torch.exp(-alpha * torch.log1p(r2 / (2.0 * alpha)))


@dataclass(frozen=True)
class RQKernel:
    """Rational-quadratic kernel: `lengthscales` l_d (input units), `variance` s2, `alpha` (both > 0)."""

    lengthscales: tuple[float, ...]
    variance: float
    alpha: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "lengthscales", tuple(float(v) for v in self.lengthscales))
        object.__setattr__(self, "variance", float(self.variance))
        object.__setattr__(self, "alpha", float(self.alpha))
        values = (*self.lengthscales, self.variance, self.alpha)
        if not self.lengthscales or not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"RQKernel needs positive finite lengthscales, variance and alpha, got {self}")

    @property
    def input_dim(self) -> int:
        """D, the number of input dimensions (one lengthscale each)."""
        return len(self.lengthscales)

    def K(self, x1: Tensor, x2: Tensor) -> Tensor:
        """Dense kernel matrix [N1, N2] between inputs [N1, D] and [N2, D] (no white term)."""
        like = {"dtype": x1.dtype, "device": x1.device}
        return rq(x1, x2, torch.tensor(self.lengthscales, **like), torch.tensor(self.variance, **like),
                  torch.tensor(self.alpha, **like))

    def cutoff(self, tol: float) -> float:
        """Distance in lengthscales beyond which k / s2 < tol: sqrt(2 alpha (tol^(-1/alpha) - 1)); inf if tol <= 0."""
        if tol <= 0.0:
            return math.inf
        exponent = -math.log(tol) / self.alpha  # log(tol^(-1/alpha))
        return math.inf if exponent > 700.0 else math.sqrt(2.0 * self.alpha * math.expm1(exponent))
