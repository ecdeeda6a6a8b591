"""The CPU path's N-sized work and selected inversion as compiled kernels (numba), with no Python per block.

`blocks.CrossCovariance` and `banded.factorize` call these on the CPU; the torch block loop and the Python
selected inversion stay as the reference (and the path on other devices). Per block of sorted rows against its
window of sorted inducing points, one pass forms the kernel values

    K = s2 t^-alpha,   t = 1 + sum_d (u_d - v_d)^2                   # [c, w], inputs scaled by 1 / (l sqrt(2 alpha))

by direct differences in float64 (no expansion, so no rounding floor and no centring), and adds them at once to
the sums the caller needs: the gram C += K^T K (BLAS dsyrk) and b += K^T y at fit; k^T w and k^T P k (BLAS dgemm
and a row dot) at predict. `selected_inverse` is Takahashi's recurrence on the band (`banded.py` states it),
blocked, with dgemm for its products. The BLAS routines are scipy's own (scipy.linalg.cython_blas), bound as
external symbols so that numba can cache the compiled code on disk (cache=True): the first call in a fresh
environment compiles (seconds), every later process loads the cache (`warm_up` measures it).

Why numba: the work is a few tight loops around BLAS calls on small blocks, where torch spent its time in
dispatch (10-20 small ops per block) and Python in the loop; numba compiles exactly those loops, releases the
GIL (the G and visual chains run side by side), is a wheel on PyPI for this numpy and needs no compiler on the
user's machine, unlike a C++ extension; torch.compile would still go through torch's ops and needs a compiler.
"""

from __future__ import annotations

import math
import time

import llvmlite.binding as llvm
import numba
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

_VP = types.voidptr
for _name in ("dsyrk", "dgemm"):
    llvm.add_symbol(f"vgnav_{_name}", get_cython_function_address("scipy.linalg.cython_blas", _name))
_dsyrk = types.ExternalFunction("vgnav_dsyrk", types.void(*(_VP,) * 10))
_dgemm = types.ExternalFunction("vgnav_dgemm", types.void(*(_VP,) * 13))

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
_N, _T, _L = 78, 84, 76     # ord("N"), ord("T"), ord("L")


@numba.njit(**_JIT)
def _syrk_rows(c: np.ndarray, a: np.ndarray) -> None:
    """c [w, w] (a row-major view, unit column stride) += a^T a for a [rows, w] C-contiguous, upper triangle of c
    only (the lower triangle of BLAS's column-major view)."""
    rows, w = a.shape
    ints = np.empty(3, np.int32)
    ints[0], ints[1], ints[2] = w, rows, c.strides[0] // 8
    lda = np.empty(1, np.int32)
    lda[0] = w
    one = np.ones(1)
    chars = np.empty(2, np.uint8)
    chars[0], chars[1] = _L, _N
    _dsyrk(chars[0:].ctypes, chars[1:].ctypes, ints[0:].ctypes, ints[1:].ctypes, one.ctypes, a.ctypes,
           lda.ctypes, one.ctypes, c.ctypes, ints[2:].ctypes)


@numba.njit(**_JIT)
def _gemm(ta: bool, tb: bool, alpha: float, a: np.ndarray, b: np.ndarray, beta: float, c: np.ndarray) -> None:
    """c = alpha op(a) op(b) + beta c for row-major views with unit column stride (op = transpose where asked)."""
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    if m == 0 or n == 0:
        return
    ints = np.empty(6, np.int32)
    ints[0], ints[1], ints[2] = n, m, k
    ints[3], ints[4], ints[5] = b.strides[0] // 8, a.strides[0] // 8, c.strides[0] // 8
    scal = np.empty(2)
    scal[0], scal[1] = alpha, beta
    chars = np.empty(2, np.uint8)
    chars[0] = _T if tb else _N
    chars[1] = _T if ta else _N
    # row-major c = op(a) op(b)  <=>  column-major c^T = op(b)^T op(a)^T, each view read as its transpose
    _dgemm(chars[0:].ctypes, chars[1:].ctypes, ints[0:].ctypes, ints[1:].ctypes, ints[2:].ctypes, scal[0:].ctypes,
           b.ctypes, ints[3:].ctypes, a.ctypes, ints[4:].ctypes, scal[1:].ctypes, c.ctypes, ints[5:].ctypes)


@numba.njit(**_JIT)
def _kernel_block(u: np.ndarray, r0: int, r1: int, vt: np.ndarray, lo: int, hi: int, s2: float, alpha: float,
                  power: int, out: np.ndarray) -> None:
    """out [r1 - r0, hi - lo] = s2 (1 + |u_i - v_j|^2)^-alpha for rows r0..r1 of u [N, D] and columns lo..hi of
    vt [D, M] (scaled inputs); `power` > 0: alpha is that integer (square-and-multiply), else pow. Each step is
    a loop over one row's columns, which the compiler vectorises."""
    c, w = r1 - r0, hi - lo
    dims = u.shape[1]
    base = np.empty(w)
    top = 1 << int(math.log2(power)) if power > 0 else 0
    for i in range(c):
        row = out[i]
        for j in range(w):
            base[j] = 1.0
        for d in range(dims):
            ud = u[r0 + i, d]
            vd = vt[d, lo:hi]
            for j in range(w):
                diff = ud - vd[j]
                base[j] += diff * diff
        if power > 0:
            for j in range(w):
                row[j] = base[j]
            bit = top >> 1
            while bit:
                for j in range(w):
                    row[j] *= row[j]
                if power & bit:
                    for j in range(w):
                        row[j] *= base[j]
                bit >>= 1
            for j in range(w):
                row[j] = s2 / row[j]
        else:
            for j in range(w):
                row[j] = s2 * math.exp(-alpha * math.log(base[j]))


@numba.njit(**_JIT)
def _windows(u: np.ndarray, axis: int, keys: np.ndarray, reach: float, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Per block of `rows` sorted points: [lo, hi) of the sorted inducing keys within `reach` of its extent."""
    n = u.shape[0]
    count = (n + rows - 1) // rows
    lo = np.empty(count, np.int64)
    hi = np.empty(count, np.int64)
    for blk in range(count):
        r0, r1 = blk * rows, min(n, blk * rows + rows)
        if math.isinf(reach):
            lo[blk], hi[blk] = 0, keys.size
        else:
            lo[blk] = np.searchsorted(keys, u[r0, axis] - reach, side="left")
            hi[blk] = np.searchsorted(keys, u[r1 - 1, axis] + reach, side="right")
    return lo, hi


@numba.njit(**_JIT)
def fit_stats(u: np.ndarray, y: np.ndarray, vt: np.ndarray, axis: int, reach: float, s2: float, alpha: float,
              power: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Kuf Kfu [M, M] and Kuf y [M] (float64) over sorted scaled data u [N, D], y [N] and sorted inducing vt [D, M],
    pairs beyond `reach` along `axis` taken as zero; blocks of `rows` points."""
    m = vt.shape[1]
    keys = np.ascontiguousarray(vt[axis])
    lo, hi = _windows(u, axis, keys, reach, rows)
    widest = 0
    for blk in range(lo.size):
        widest = max(widest, hi[blk] - lo[blk])
    gram = np.zeros((m, m))
    kuf_y = np.zeros(m)
    scratch = np.empty(rows * max(widest, 1))
    n = u.shape[0]
    for blk in range(lo.size):
        r0, r1, c0, c1 = blk * rows, min(n, blk * rows + rows), lo[blk], hi[blk]
        if c1 <= c0:
            continue
        kb = scratch[: (r1 - r0) * (c1 - c0)].reshape(r1 - r0, c1 - c0)
        _kernel_block(u, r0, r1, vt, c0, c1, s2, alpha, power, kb)
        _syrk_rows(gram[c0:c1, c0:c1], kb)
        for i in range(r1 - r0):
            yi = y[r0 + i]
            for j in range(c1 - c0):
                kuf_y[c0 + j] += kb[i, j] * yi
    for i in range(m):            # the upper triangle holds the sums: mirror it
        for j in range(i):
            gram[i, j] = gram[j, i]
    return gram, kuf_y


@numba.njit(**_JIT)
def predictive_sums(u: np.ndarray, vt: np.ndarray, axis: int, reach: float, s2: float, alpha: float, power: int,
                    rows: int, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k_s^T w [S] and (when P [M, M] is not empty) k_s^T P k_s [S] at sorted scaled points u [S, D]."""
    keys = np.ascontiguousarray(vt[axis])
    lo, hi = _windows(u, axis, keys, reach, rows)
    widest = 0
    for blk in range(lo.size):
        widest = max(widest, hi[blk] - lo[blk])
    n = u.shape[0]
    mean = np.zeros(n)
    mean_column, w_column = mean.reshape(n, 1), np.ascontiguousarray(w).reshape(-1, 1)
    with_var = p.shape[0] > 0
    quad = np.zeros(n if with_var else 0)
    scratch = np.empty(rows * max(widest, 1))
    product = np.empty(rows * max(widest, 1) if with_var else 0)
    for blk in range(lo.size):
        r0, r1, c0, c1 = blk * rows, min(n, blk * rows + rows), lo[blk], hi[blk]
        if c1 <= c0:
            continue
        c, width = r1 - r0, c1 - c0
        kb = scratch[: c * width].reshape(c, width)
        _kernel_block(u, r0, r1, vt, c0, c1, s2, alpha, power, kb)
        _gemm(False, False, 1.0, kb, w_column[c0:c1], 0.0, mean_column[r0:r1])     # k^T w (dgemv's work)
        if with_var:
            kp = product[: c * width].reshape(c, width)
            _gemm(False, False, 1.0, kb, p[c0:c1, c0:c1], 0.0, kp)       # [c, w] K P (P symmetric)
            _row_dots(kp, kb, quad[r0:r1])
    return mean, quad


@numba.njit(**_JIT, fastmath={"reassoc", "contract"})
def _row_dots(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out [c] = the row-wise dot products of a and b [c, w] (reassociated, so that the compiler vectorises)."""
    for i in range(a.shape[0]):
        acc = 0.0
        for j in range(a.shape[1]):
            acc += a[i, j] * b[i, j]
        out[i] = acc


@numba.njit(**_JIT)
def kernel_matrix(vt: np.ndarray, s2: float, alpha: float, power: int) -> np.ndarray:
    """k(Z, Z) [M, M] (float64) of scaled inducing inputs vt [D, M]."""
    m = vt.shape[1]
    u = np.ascontiguousarray(vt.T)
    out = np.empty((m, m))
    _kernel_block(u, 0, m, vt, 0, m, s2, alpha, power, out)
    return out


@numba.njit(**_JIT)
def _lower_inverse(a: np.ndarray) -> np.ndarray:
    """L^-1 [J, J] of a lower triangular a [J, J] (row-major view); raises on a zero diagonal."""
    n = a.shape[0]
    inv = np.zeros((n, n))
    for j in range(n):
        if a[j, j] == 0.0:
            raise ValueError("a Cholesky factor is singular (selected inversion)")
        inv[j, j] = 1.0 / a[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc += a[i, k] * inv[k, j]
            inv[i, j] = -acc / a[i, i]
    return inv


@numba.njit(**_JIT)
def selected_inverse(factor: np.ndarray, band: int, block: int) -> np.ndarray:
    """Entries of (L L^T)^-1 [M, M] within `band` of the diagonal (and a few beyond), zero elsewhere, from the
    lower Cholesky factor in LAPACK band storage factor [b + 1, M] (b <= band); blocks of `block` columns."""
    b, m = factor.shape[0] - 1, factor.shape[1]
    dense = np.zeros((m, m))                                   # L, lower
    for j in range(m):
        for k in range(min(b + 1, m - j)):
            dense[j + k, j] = factor[k, j]
    z = np.zeros((m, m))
    j0 = (m - 1) // block * block
    while j0 >= 0:
        j1 = min(j0 + block, m)
        k1, r1 = min(m, j1 + b), min(m, j1 + band)
        width = j1 - j0
        l_inv = _lower_inverse(dense[j0:j1, j0:j1])            # [J, J]
        z_jj = np.zeros((width, width))
        _gemm(True, False, 1.0, l_inv, l_inv, 0.0, z_jj)       # L_JJ^-T L_JJ^-1
        if k1 > j1:
            g = np.zeros((k1 - j1, width))
            _gemm(False, False, 1.0, dense[j1:k1, j0:j1], l_inv, 0.0, g)       # [K, J]
            z_rj = np.zeros((r1 - j1, width))
            _gemm(False, False, -1.0, z[j1:r1, j1:k1], g, 0.0, z_rj)           # [R, J]
            z[j1:r1, j0:j1] = z_rj
            z[j0:j1, j1:r1] = z_rj.T
            _gemm(True, False, -1.0, z_rj[: k1 - j1], g, 1.0, z_jj)
        for i in range(width):
            for j in range(width):
                z[j0 + i, j0 + j] = 0.5 * (z_jj[i, j] + z_jj[j, i])
        j0 -= block
    return z


def warm_up() -> float:
    """Compile (or load from the cache) every kernel on a tiny problem; the seconds it took."""
    started = time.perf_counter()
    rng = np.random.default_rng(0)
    u = np.sort(rng.random((8, 2)), axis=0)
    vt = np.ascontiguousarray(u[::2].T)
    fit_stats(u, np.ones(8), vt, 0, 1.0, 1.0, 10.0, 10, 4)
    predictive_sums(u, vt, 0, 1.0, 1.0, 10.0, 10, 4, np.ones(4), np.eye(4))
    predictive_sums(u, vt, 0, 1.0, 1.0, 1.5, 0, 4, np.ones(4), np.zeros((0, 0)))
    kernel_matrix(vt, 1.0, 10.0, 10)
    factor = np.vstack([np.full(4, 2.0), np.full(4, 0.5)])
    selected_inverse(factor, 2, 2)
    return time.perf_counter() - started
