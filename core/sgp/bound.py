"""Titsias' collapsed bound (GPflow's `SGPR.elbo`) and the posterior it implies, from M x M statistics.

The data enter the bound only through a few sums, so the N-sized work (kernel matrices and their products,
done blockwise in `blocks.py`) is separate from the M-sized linear algebra here:

    ELBO = log N(y | 0, Qff + s_n I) - tr(Kff - Qff) / (2 s_n),       Qff = Kfu Kuu^-1 Kuf

where:
    y       [N]     targets (zero prior mean)
    s_n     []      likelihood (noise) variance sigma^2
    Kff     [N, N]  prior covariance of f at the data; only its trace enters: N (s2 + white)
    Kuu     [M, M]  k(Z, Z) + (white + jitter) I; GPflow's White kernel adds its variance here ...
    Kuf     [M, N]  k(Z, X); ... but not here: White(Z, X) is zero for distinct input sets
    b       [M]     Kuf y
    C       [M, M]  Kuf Kfu
    L       [M, M]  chol(Kuu)
    L_s     [M, M]  chol(Kuu + C / s_n) = chol(Sigma^-1)
    w       [M]     Sigma b / s_n, the weights of the posterior mean

GPflow writes the same quantities with A = L^-1 Kuf / sigma [M, N], B = I + A A^T and LB = chol(B).
Since L B L^T = Sigma^-1: log|B| = 2 sum log diag L_s - 2 sum log diag L, |LB^-1 A y / sigma|^2 = b^T w / s_n
and tr(A A^T) = tr(Kuu^-1 C) / s_n, so each term below equals GPflow's (its `logdet_term` holds our
`logdet_term + trace_term`). Working from C rather than A avoids the [M, N] triangular solve.

Posterior of the latent f at test inputs s (SGPR `predict_f`, Titsias 2009 eq. 6):

    mean(s) = k_s^T w,        var(s) = k(s, s) + white - k_s^T P k_s,      P = Kuu^-1 - Sigma

where k_s [M] = k(Z, s) without the white term. P and w are computed once per fit and reused by every predict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
import torch
from torch import Tensor

from ..errors import EngineError
from .host import one_blas_thread


@dataclass(frozen=True)
class DataStats:
    """What the bound needs from the data: N, y^T y, tr(Kff), Kuf y [M] and Kuf Kfu [M, M]."""

    n: int
    yy: Tensor          # []
    trace_kff: Tensor   # []
    kuf_y: Tensor       # [M]
    kuf_kfu: Tensor     # [M, M]


@dataclass(frozen=True)
class Factors:
    """The shared factors of one bound evaluation: the diagonals of chol(Kuu) and chol(Sigma^-1), w and s_n, and
    Kuu^-1 (the trace term's and P's): given where the path formed it (banded), else formed from chol(Kuu) when first
    read (dense: a predict of the mean alone, the N-SGP's, never reads it)."""

    L_diag: Tensor                  # [M]     diag chol(Kuu)
    L_sigma_diag: Tensor            # [M]     diag chol(Kuu + C / s_n)
    w: Tensor                       # [M]     Sigma b / s_n
    noise: Tensor                   # []      s_n
    L_sigma: Tensor | None = None   # [M, M]  chol(Kuu + C / s_n), dense path only
    L: Tensor | None = None         # [M, M]  chol(Kuu), dense path only
    inverse: Tensor | None = None   # [M, M]  Kuu^-1 where the path formed it

    @cached_property
    def kuu_inv(self) -> Tensor:
        """Kuu^-1 [M, M] (formed once, from chol(Kuu), where the path did not give it)."""
        if self.inverse is not None:
            return self.inverse
        if self.L is None:
            raise EngineError("Factors: neither Kuu^-1 nor chol(Kuu) was given")
        return _cholesky_inverse(self.L)


def _on_host(matrix: Tensor) -> bool:
    """Whether LAPACK through scipy can take this matrix: float64 on the CPU, outside autograd. Its potri ran
    1.7-1.9x faster than torch's cholesky_inverse (MKL) at M = 311..412 on the 2-core AMD machine measured (issue
    13). (Its potrf too, 1.5-2.9x, but at cond ~ 1e12 its rounding moved the log-det by 3e-3 from MKL's, which
    is the dense reference that the banded path is tested against.)"""
    return matrix.device.type == "cpu" and matrix.dtype == torch.float64 and not (
        matrix.requires_grad and torch.is_grad_enabled())


def _cholesky(matrix: Tensor, what: str) -> Tensor:
    factor, info = torch.linalg.cholesky_ex(matrix)
    if int(info) != 0:
        raise EngineError(f"{what} is not positive definite (Cholesky failed at column {int(info)}): raise "
                          "white_variance or jitter, use float64, or use fewer / more distinct inducing points")
    return factor


def factorize(kuu: Tensor, stats: DataStats, noise: Tensor) -> Factors:
    """The factors L, L_s, Kuu^-1 and w from Kuu [M, M], the data statistics and s_n [] (autograd-safe)."""
    L = _cholesky(kuu, "Kuu")  # [M, M]
    L_sigma = _cholesky(kuu + stats.kuf_kfu / noise, "Kuu + Kuf Kfu / noise")  # [M, M]
    w = torch.cholesky_solve(stats.kuf_y[:, None], L_sigma)[:, 0] / noise  # [M]
    return Factors(L_diag=L.diagonal(), L_sigma_diag=L_sigma.diagonal(), w=w, noise=noise, L_sigma=L_sigma, L=L)


def _cholesky_inverse(factor: Tensor) -> Tensor:
    """(L L^T)^-1 [M, M] from the lower factor L [M, M]."""
    if not _on_host(factor):
        return torch.cholesky_inverse(factor)
    with one_blas_thread():
        inverse, info = scipy.linalg.lapack.dpotri(factor.detach().numpy(), lower=1)  # lower triangle
    if info != 0:
        raise EngineError(f"a Cholesky factor is singular at column {info} (inverse)")
    full = np.tril(inverse)
    full += np.tril(inverse, -1).T
    return torch.from_numpy(full)


def const_term(stats: DataStats) -> float:
    """-N/2 log(2 pi)."""
    return -0.5 * stats.n * math.log(2.0 * math.pi)


def logdet_term(stats: DataStats, f: Factors) -> Tensor:
    """-1/2 log|Qff + s_n I| = -(sum log diag L_s - sum log diag L) - N/2 log s_n."""
    half_logdet_b = f.L_sigma_diag.log().sum() - f.L_diag.log().sum()  # = 1/2 log|B|
    return -half_logdet_b - 0.5 * stats.n * torch.log(f.noise)


def quad_term(stats: DataStats, f: Factors) -> Tensor:
    """-1/2 y^T (Qff + s_n I)^-1 y = -1/2 (y^T y - b^T w) / s_n (Woodbury)."""
    return -0.5 * (stats.yy - stats.kuf_y @ f.w) / f.noise


def trace_term(stats: DataStats, f: Factors) -> Tensor:
    """-1/2 tr(Kff - Qff) / s_n, with tr(Qff) = tr(Kuu^-1 Kuf Kfu)."""
    trace_q = (f.kuu_inv * stats.kuf_kfu).sum()  # Kuu^-1 and C are symmetric
    return -0.5 * (stats.trace_kff - trace_q) / f.noise


def elbo(stats: DataStats, f: Factors) -> Tensor:
    """The collapsed evidence lower bound (nats): const + logdet + quad + trace terms."""
    return const_term(stats) + logdet_term(stats, f) + quad_term(stats, f) + trace_term(stats, f)


def variance_matrix(f: Factors) -> Tensor:
    """P = Kuu^-1 - Sigma [M, M], so that var(s) = k(s, s) + white - k_s^T P k_s (from dense factors)."""
    if f.L_sigma is None:
        raise EngineError("P needs the dense factor of Sigma^-1; the banded path forms P itself")
    return f.kuu_inv - _cholesky_inverse(f.L_sigma)
