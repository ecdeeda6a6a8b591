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
from . import kernels_cpu
from .bound import DataStats, Factors
from .host import one_blas_thread

BAND_TOL = 1e-5
"""Relative 2-norm change of Kuu^-1 and Sigma allowed by dropping entries beyond the band. On the bench scan (M =
422, float32 model) 1e-4, 1e-5, 1e-6 gave half-bandwidths 69, 80, 92 (Kuu) and 117, 124, 133 (Sigma^-1 at noise
0.01) and moved the mean by 8e-7, 5e-7, 2e-7 m (float32 rounding; float32 differs from float64 by 2e-5)."""

BAND_FRACTION = 0.4
"""The banded path is taken where the widest band (of the factors and of the inverse) is at most this fraction
of M. Measured (bench scan, M = 422, one thread, CPU time on a loaded machine): banded 11-18 ms against dense
19-21 ms for bands of 0.28-0.68 M, so the crossover lies above 0.68; 0.4 keeps a margin (the work grows as
M b B) and covers the reference kernel (0.28 M in float32; float64's 1e-12 truncation reaches 0.59 M: dense)."""

BLOCK = 48
"""Columns per step of the selected inversion (a flat optimum between 32 and 96 on one thread)."""


def half_bandwidth(matrix: np.ndarray, budget: float) -> int:
    """The least b such that the entries of a symmetric matrix [M, M] beyond b of the diagonal sum to at most
    `budget` in every row (bounded by twice the tail sum of each diagonal's largest |a_{j+k, j}|); M - 1 where
    that b exceeds BAND_FRACTION M (only the diagonals up to there are read one by one)."""
    m = len(matrix)
    count = min(m, int(BAND_FRACTION * m) + 2)
    largest = np.abs(_lower_band(matrix, count)).max(axis=1)  # [count] per diagonal k
    far = (m - count) * _far_max(matrix, count)  # bound on a row's sum beyond diagonal `count`
    if far > budget:
        return m - 1
    tail = 2.0 * np.cumsum(largest[::-1])[::-1] + far  # [count] tail[k]: bound on a row's sum beyond k - 1
    within = np.flatnonzero(tail > budget)
    return int(within[-1]) if len(within) else 0


def factorize(kuu: Tensor, stats: DataStats, noise: Tensor, *, band: int, floor: float,
              compiled: bool = True) -> tuple[Factors, Tensor] | None:
    """The factors and P [M, M] (on `band` and zero beyond it) by banded Cholesky; None where a band is too wide.

    kuu [M, M], stats and noise as for `bound.factorize` (float64, CPU); `band` is the band of P and Kuu^-1 that
    is wanted (at least the bands of the factors, measured here); `floor` > 0 bounds the eigenvalues of Kuu and
    Sigma^-1 from below (the white and jitter terms on Kuu's diagonal). `compiled`: the selected inversion by
    the compiled routine where it loads (else the Python loop, its reference).
    """
    m = len(kuu)
    if band > BAND_FRACTION * m:
        return None
    with one_blas_thread():
        return _factorize(kuu.numpy(), stats, noise, band=band, floor=floor, compiled=compiled)


def _factorize(a_uu: np.ndarray, stats: DataStats, noise: Tensor, *, band: int, floor: float,
               compiled: bool) -> tuple[Factors, Tensor] | None:
    m = len(a_uu)
    a_ss = stats.kuf_kfu.numpy() / float(noise)  # [M, M] Sigma^-1 ...
    a_ss += a_uu  # ... = Kuu + C / s_n
    b_uu, b_ss = half_bandwidth(a_uu, BAND_TOL * floor), half_bandwidth(a_ss, BAND_TOL * floor)
    band = max(band, b_uu, b_ss)
    if band > BAND_FRACTION * m:
        return None
    l_uu, l_ss = _cholesky(a_uu, b_uu, "Kuu"), _cholesky(a_ss, b_ss, "Kuu + Kuf Kfu / noise")
    w = scipy.linalg.cho_solve_banded((l_ss, True), stats.kuf_y.numpy(), check_finite=False) / float(noise)  # [M]
    kuu_inv = _selected_inverse(l_uu, band, compiled=compiled)  # [M, M] on the band
    p = _selected_inverse(l_ss, band, compiled=compiled)  # [M, M] Sigma on the band ...
    np.subtract(kuu_inv, p, out=p)  # ... P = Kuu^-1 - Sigma
    as_tensor = torch.from_numpy
    factors = Factors(L_diag=as_tensor(l_uu[0].copy()), L_sigma_diag=as_tensor(l_ss[0].copy()),
                      inverse=as_tensor(kuu_inv), w=as_tensor(w), noise=noise)
    return factors, as_tensor(p)


def _lower_band(matrix: np.ndarray, count: int) -> np.ndarray:
    """The first `count` lower diagonals of matrix [M, M] (C-contiguous) as LAPACK's band storage [count, M]:
    [k, j] = a_{j+k, j}, zero below the matrix; read through strided views, without a padded copy."""
    m = len(matrix)
    band = np.zeros((count, m))
    head = m - count + 1  # the columns whose `count` diagonals all lie inside the matrix
    band[:, :head] = _skewed(matrix, count, head)
    if count > 1:
        corner = np.zeros((2 * (count - 1), count - 1))  # the last columns' triangle, padded below
        corner[: count - 1] = matrix[head:, head:]
        band[:, head:] = _skewed(corner, count, count - 1)
    return band


def _panel(factor: np.ndarray, j0: int, j1: int, rows: int) -> np.ndarray:
    """Rows j0 .. j0 + rows of columns j0 .. j1 of a banded lower factor [b + 1, M] (LAPACK storage), dense
    [rows, j1 - j0] (rows <= j1 - j0 + b and j0 + rows <= M)."""
    count, width = len(factor), j1 - j0
    panel = np.zeros((width + count - 1, width))  # every a_{j+k, j} of these columns fits
    _skewed(panel, count, width)[...] = factor[:, j0:j1]
    return panel[:rows]


def _skewed(matrix: np.ndarray, count: int, columns: int) -> np.ndarray:
    """View [count, columns] of matrix [R, C]: [k, j] = a_{j+k, j} (the caller keeps j + k < R)."""
    rows, cols = matrix.strides
    return as_strided(matrix, shape=(count, columns), strides=(rows, rows + cols))


def _far_max(matrix: np.ndarray, count: int) -> float:
    """max |a_ij| over i - j >= count (the far lower triangle; 0 if empty), in row blocks of 64."""
    m, largest = len(matrix), 0.0
    for r0 in range(count, m, 64):
        r1 = min(m, r0 + 64)
        block = np.tril(matrix[r0:r1, : r1 - count], r0 - count)  # j <= i - count
        largest = max(largest, float(np.abs(block).max()))
    return largest


def _cholesky(matrix: np.ndarray, b: int, what: str) -> np.ndarray:
    """Lower banded Cholesky factor [b + 1, M] (LAPACK storage) of the band b of matrix [M, M]."""
    try:
        return scipy.linalg.cholesky_banded(_lower_band(matrix, b + 1), lower=True, check_finite=False)
    except np.linalg.LinAlgError as exc:
        raise EngineError(f"{what} is not positive definite ({exc}): raise white_variance or jitter, use float64, "
                          "or use fewer / more distinct inducing points") from None


def _selected_inverse(factor: np.ndarray, band: int, *, compiled: bool = True) -> np.ndarray:
    """Entries of (L L^T)^-1 [M, M] within `band` of the diagonal (and a few beyond), zero elsewhere.

    factor [b + 1, M] is a lower Cholesky factor in LAPACK's band storage, b <= band. The compiled routine
    (`compiled.selected_inverse`, the same blocks) runs where it loads; this loop is its reference.
    """
    kernels = kernels_cpu.get() if compiled else None
    if kernels is not None:
        try:
            return kernels.selected_inverse(np.ascontiguousarray(factor), band, BLOCK)
        except ValueError:
            raise EngineError("a Cholesky factor is singular (selected inversion)") from None
    b, m = len(factor) - 1, factor.shape[1]
    z = np.zeros((m, m))
    for j0 in range((m - 1) // BLOCK * BLOCK, -1, -BLOCK):
        j1 = min(j0 + BLOCK, m)
        k1, r1 = min(m, j1 + b), min(m, j1 + band)
        lower = _panel(factor, j0, j1, k1 - j0)  # [J + K, J] columns J of L from row j0
        l_jj_inv, info = scipy.linalg.lapack.dtrtri(lower[: j1 - j0], lower=1)  # [J, J]
        if info != 0:
            raise EngineError(f"a Cholesky factor is singular at column {j0 + info} (selected inversion)")
        z_jj = l_jj_inv.T @ l_jj_inv  # [J, J]
        if k1 > j1:
            g = lower[j1 - j0:] @ l_jj_inv  # [K, J]
            z_rj = -(z[j1:r1, j1:k1] @ g)  # [R, J]
            z[j1:r1, j0:j1] = z_rj
            z[j0:j1, j1:r1] = z_rj.T
            z_jj -= z_rj[: k1 - j1].T @ g
        z[j0:j1, j0:j1] = (z_jj + z_jj.T) / 2
    return z
