"""The bound's factors on the band: banded Cholesky of Kuu and Sigma^-1, and the band of Kuu^-1 and P.

With the inducing points sorted along the sort axis (`blocks.CrossCovariance`), Kuu and Sigma^-1 = Kuu + C / s_n
are banded: beyond a half-bandwidth b (about a quarter of M on a scan) their entries are negligible. Their
Cholesky factors then have the same band (LAPACK's pbtrf, O(M b^2) instead of O(M^3)), and the posterior needs
Kuu^-1 and Sigma = (Sigma^-1)^-1 only on a band B >= b: P = Kuu^-1 - Sigma is read by predict only between
inducing points that one query point reaches (`CrossCovariance.index_band`), Kuu^-1 by the trace term only where
C is non-zero. Those entries of the inverse come from the factor alone (Takahashi et al. 1973, here blocked):

    Z = (L L^T)^-1,   Z_RJ = -Z_RK L_KJ L_JJ^-1,   Z_JJ = L_JJ^-T L_JJ^-1 - Z_KJ^T L_KJ L_JJ^-1

where:
    J       a block of columns, taken from the last to the first
    K       the rows below J where L_KJ is non-zero (within b of J)
    R       the rows below J where Z is wanted (within B of J; R contains K, and Z_RK is already known)

Which band: both matrices have every eigenvalue >= floor = white + jitter s2 (C / s_n is positive semi-definite).
Dropping entries E whose row sums are <= BAND_TOL floor perturbs the matrix by |E|_2 <= BAND_TOL floor, so its
inverse moves by at most about BAND_TOL relative (2-norm), whatever the conditioning. The dense factorisation
(`bound.factorize`) stays the reference, and the path taken where the band is wide (BAND_FRACTION), where there
is no floor (white = jitter = 0) or on another device than the CPU.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import torch
from numpy.lib.stride_tricks import as_strided
from torch import Tensor

from ..errors import EngineError
from .bound import DataStats, Factors
from .host import one_blas_thread

BAND_TOL = 1e-5
"""Relative 2-norm change of Kuu^-1 and Sigma allowed by dropping entries beyond the band. On the bench scan (M =
422, float32 model) 1e-4, 1e-5, 1e-6 gave half-bandwidths 69, 80, 92 (Kuu) and 117, 124, 133 (Sigma^-1 at noise
0.01) and moved the mean by 8e-7, 5e-7, 2e-7 m (float32 rounding; float32 differs from float64 by 2e-5)."""

BAND_FRACTION = 0.4
"""The banded path is taken where the widest band (of the factors and of the inverse) is at most this fraction
of M: above it O(M b B) no longer beats the dense O(M^3) with its better-tuned kernels."""

BLOCK = 48
"""Columns per step of the selected inversion (a flat optimum between 32 and 96 on one thread)."""


def half_bandwidth(matrix: np.ndarray, budget: float) -> int:
    """The least b such that the entries of a symmetric matrix [M, M] beyond b of the diagonal sum to at most
    `budget` in every row (a bound: twice the tail sum of each diagonal's largest |a_{j+k, j}|)."""
    m = len(matrix)
    largest = np.abs(_diagonals(_padded(matrix), m)).max(axis=1)  # [M] per diagonal k
    tail = 2.0 * np.cumsum(largest[::-1])[::-1]  # [M] tail[k]: bound on a row's sum over diagonals >= k
    within = np.flatnonzero(tail > budget)
    return int(within[-1]) if len(within) else 0


def factorize(kuu: Tensor, stats: DataStats, noise: Tensor, *, band: int,
              floor: float) -> tuple[Factors, Tensor] | None:
    """The factors and P [M, M] (on `band` and zero beyond it) by banded Cholesky; None where a band is too wide.

    kuu [M, M], stats and noise as for `bound.factorize` (float64, CPU); `band` is the band of P and Kuu^-1 that
    is wanted (at least the bands of the factors, measured here); `floor` > 0 bounds the eigenvalues of Kuu and
    Sigma^-1 from below (the white and jitter terms on Kuu's diagonal).
    """
    m = len(kuu)
    if band > BAND_FRACTION * m:
        return None
    with one_blas_thread():
        return _factorize(kuu.numpy(), stats, noise, band=band, floor=floor)


def _factorize(a_uu: np.ndarray, stats: DataStats, noise: Tensor, *, band: int,
               floor: float) -> tuple[Factors, Tensor] | None:
    m = len(a_uu)
    a_ss = a_uu + stats.kuf_kfu.numpy() / float(noise)  # [M, M] Sigma^-1
    b_uu, b_ss = half_bandwidth(a_uu, BAND_TOL * floor), half_bandwidth(a_ss, BAND_TOL * floor)
    band = max(band, b_uu, b_ss)
    if band > BAND_FRACTION * m:
        return None
    l_uu, l_ss = _cholesky(a_uu, b_uu, "Kuu"), _cholesky(a_ss, b_ss, "Kuu + Kuf Kfu / noise")
    w = scipy.linalg.cho_solve_banded((l_ss, True), stats.kuf_y.numpy(), check_finite=False) / float(noise)  # [M]
    dense_uu, dense_ss = _dense_lower(l_uu), _dense_lower(l_ss)  # [M, M]
    kuu_inv = _selected_inverse(dense_uu, b_uu, band)  # [M, M] on the band
    p = kuu_inv - _selected_inverse(dense_ss, b_ss, band)  # [M, M] on the band
    as_tensor = torch.from_numpy
    factors = Factors(L=as_tensor(dense_uu), L_sigma=as_tensor(dense_ss), kuu_inv=as_tensor(kuu_inv),
                      w=as_tensor(w), noise=noise)
    return factors, as_tensor(p)


def _padded(matrix: np.ndarray) -> np.ndarray:
    """matrix [M, C] below M zero rows: [2M, C], so that every diagonal view stays inside."""
    return np.concatenate([matrix, np.zeros_like(matrix)])


def _diagonals(padded: np.ndarray, count: int) -> np.ndarray:
    """View [count, M] of the lower diagonals of padded [2M, M]: [k, j] = a_{j+k, j} (zero below the matrix)."""
    rows, cols = padded.strides
    return as_strided(padded, shape=(count, padded.shape[1]), strides=(rows, rows + cols))


def _cholesky(matrix: np.ndarray, b: int, what: str) -> np.ndarray:
    """Lower banded Cholesky factor [b + 1, M] (LAPACK storage) of the band b of matrix [M, M]."""
    lower = _diagonals(_padded(matrix), b + 1)  # [b + 1, M]
    try:
        return scipy.linalg.cholesky_banded(lower, lower=True, check_finite=False)
    except np.linalg.LinAlgError as exc:
        raise EngineError(f"{what} is not positive definite ({exc}): raise white_variance or jitter, use float64, "
                          "or use fewer / more distinct inducing points") from None


def _dense_lower(factor: np.ndarray) -> np.ndarray:
    """The lower triangular [M, M] of a banded factor [b + 1, M]."""
    b1, m = factor.shape
    padded = np.zeros((2 * m, m))
    _diagonals(padded, b1)[...] = factor
    return padded[:m]


def _selected_inverse(lower: np.ndarray, b: int, band: int) -> np.ndarray:
    """Entries of (L L^T)^-1 [M, M] within `band` of the diagonal (and a few beyond), zero elsewhere.

    lower [M, M] is a Cholesky factor with half-bandwidth b <= band.
    """
    m = len(lower)
    z = np.zeros((m, m))
    for j0 in range((m - 1) // BLOCK * BLOCK, -1, -BLOCK):
        j1 = min(j0 + BLOCK, m)
        k1, r1 = min(m, j1 + b), min(m, j1 + band)
        l_jj_inv = scipy.linalg.solve_triangular(lower[j0:j1, j0:j1], np.eye(j1 - j0), lower=True,
                                                 check_finite=False)  # [J, J]
        z_jj = l_jj_inv.T @ l_jj_inv  # [J, J]
        if k1 > j1:
            g = lower[j1:k1, j0:j1] @ l_jj_inv  # [K, J]
            z_rj = -(z[j1:r1, j1:k1] @ g)  # [R, J]
            z[j1:r1, j0:j1] = z_rj
            z[j0:j1, j1:r1] = z_rj.T
            z_jj -= z_rj[: k1 - j1].T @ g
        z[j0:j1, j0:j1] = (z_jj + z_jj.T) / 2
    return z
