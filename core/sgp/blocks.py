"""The N-sized work of SGPR, blockwise: Kuf Kfu and Kuf y at fit, k_s^T w and k_s^T P k_s at predict.

Inputs are scaled by 1 / (l sqrt(2 alpha)), so that 1 + r2 / (2 alpha) = 1 + |u - v|^2. For one block of rows
(data or query points, [c, D]) against a window of inducing points ([m, D]) the kernel block is

    K = s2 t^-alpha,   t = [u, 1, 1 + |u|^2] [-2 v, |v|^2, 1]^T           # [c, m], one GEMM with inner size D + 2

where:
    u, v    scaled inputs minus the block's centre (centring keeps the expansion's rounding small)
    s2      folded into t as s2^(-1/alpha) on the v side, so K = t'^-alpha needs no extra pass; where that
            factor leaves float range (|log s2| / alpha > FOLD_LOG_MAX: small alpha, s2 far from 1) the
            block is multiplied by s2 after the power instead
    alpha   integer alpha (the reference's 10) uses square-and-multiply, otherwise pow

Rounding: the expansion loses about eps (1 + |u|^2 + |v|^2) of t, which can exceed 1 where the scaled inputs
are large (small alpha or lengthscales: no truncation, one centre for all); t >= 1 is then restored by a floor,
so K stays in (0, s2] and its relative error stays near alpha eps |u|^2 = eps |x / l|^2 / 2, whatever alpha.

Locality: rows and inducing points are sorted along one input dimension (the one spanning most lengthscales,
azimuth for a scan). A block's window holds the inducing points within `reach` of the block along that
dimension, `reach` being where k / s2 drops below `tol`; pairs farther apart are taken as zero. `tol = 0` makes
every window the full set (the dense computation, in blocks). Blocks stay small so their elementwise passes
run in cache.

On the CPU the same sums come from compiled kernels (`compiled.py`: one call per fit or predict, no Python or
torch op per block, kernel values by direct differences in float64); this torch block loop is the reference
and the path on other devices (`compiled=False` forces it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from . import kernels_cpu
from .host import one_blas_thread
from .kernel import RQKernel

TINY_FLOAT32 = 1e-18
"""float32 kernel values below this are flushed to 0: their products would be subnormal, which slows GEMMs on
threads where torch.set_flush_denormal did not reach (BLAS worker threads)."""

FOLD_LOG_MAX = 16.0
"""Largest |log s2| / alpha folded into t (a factor up to e^16 ~ 1e7, safe in float32 with t up to ~1e30)."""

BLOCK_ELEMENTS = 1 << 18
"""Largest kernel block (elements): 1 MiB in float32, so a block and its scratch stay in L2."""

BLOCK_EXTENT = 1.0
"""A block's rows span about this fraction of `reach` along the sort axis: narrower blocks waste less of their
window on pairs beyond reach, wider ones pay less per-block overhead (0.5..2 measured flat on one thread)."""

COMPILED_EXTENT = 0.125
"""The same for the compiled kernels, which pay almost nothing per block: a window is (2 + extent) reach wide,
so the gram and k^T P k work shrinks with the extent until the blocks get too few rows for BLAS (measured on the
sample frame, one thread: 0.125 against 0.25 took the fit sums 5-8 % and the predictive sums 2-3 % less time at
n = 5.3k and 18k; 0.0625 was no faster)."""


Block = tuple[slice, slice, Tensor]
"""One kernel block: rows of the sorted points, window of the sorted inducing points, values [c, m_w]."""


class CrossCovariance:
    """Kernel blocks between a fixed, sorted set of inducing points Z [M, D] and any set of points [N, D]."""

    def __init__(self, kernel: RQKernel, z: Tensor, *, tol: float, acc_dtype: torch.dtype = torch.float64,
                 block_elements: int = BLOCK_ELEMENTS, block_extent: float = BLOCK_EXTENT,
                 compiled: bool | None = None) -> None:
        """`compiled`: use the compiled kernels (None: on the CPU with float64 sums, where they load)."""
        self.kernel = kernel
        self.acc_dtype = acc_dtype  # dtype of the products and sums over the data
        self.scale = 1.0 / (torch.tensor(kernel.lengthscales, dtype=z.dtype, device=z.device)
                            * math.sqrt(2.0 * kernel.alpha))  # [D]
        v = z * self.scale  # [M, D]
        self.axis = int(torch.argmax(v.max(0).values - v.min(0).values)) if len(v) > 1 else 0
        self.order = torch.argsort(v[:, self.axis], stable=True)  # sorted position -> index into z
        self.v = v[self.order].contiguous()  # [M, D], sorted along `axis`
        self.keys = self.v[:, self.axis].contiguous()  # [M]
        self.reach = kernel.cutoff(tol) / math.sqrt(2.0 * kernel.alpha)  # scaled units
        folds = abs(math.log(kernel.variance)) / kernel.alpha <= FOLD_LOG_MAX
        self.fold = kernel.variance ** (-1.0 / kernel.alpha) if folds else 1.0  # s2^(-1/alpha), or 1
        self.post = 1.0 if folds else kernel.variance  # s2 applied after the power where not folded
        self.power = int(kernel.alpha) if kernel.alpha == int(kernel.alpha) and kernel.alpha <= 64 else None
        self.tiny = TINY_FLOAT32 if z.dtype == torch.float32 else 0.0
        self.max_rows = max(64, block_elements // max(1, len(v)))
        self.block_extent = block_extent
        usable = z.device.type == "cpu" and acc_dtype == torch.float64
        self.compiled = kernels_cpu.get() if usable and compiled is not False else None
        if compiled and self.compiled is None:
            raise ValueError("compiled kernels need the CPU, float64 sums and numba")
        self._vt = self.v.double().T.contiguous().numpy() if self.compiled is not None else None  # [D, M]

    @property
    def num_inducing(self) -> int:
        """M."""
        return len(self.v)

    def index_band(self, distance: float) -> int:
        """The most sorted positions between two inducing points at most `distance` apart along the sort axis."""
        if math.isinf(distance) or self.num_inducing < 2:
            return self.num_inducing - 1
        last = torch.searchsorted(self.keys, self.keys + distance, right=True) - 1  # [M]
        return int((last - torch.arange(self.num_inducing, device=last.device)).max())

    # ------------------------------------------------------------------ fit
    def kuu(self) -> Tensor:
        """k(Z, Z) [M, M] between all inducing points (sorted order, no white term), in `acc_dtype`."""
        if self.compiled is not None:
            return torch.from_numpy(self.compiled.kernel_matrix(self._vt, *self._shape()))
        v = self.v.to(self.acc_dtype)
        v = v - (v.max(0).values + v.min(0).values) / 2  # centred
        t = torch.mm(_augment_left(v), (_augment_right(v) * self.fold).T)  # [M, M]
        if _needs_floor(v.abs().max(0).values, t.dtype):
            t.clamp_min_(self.fold)
        return self._power(t, torch.empty_like(t))

    def stats(self, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        """Kuf Kfu [M, M] and Kuf y [M] (summed in `acc_dtype`) for data x [N, D], y [N], in sorted Z order."""
        u, order = self._sorted(x)
        if self.compiled is not None:
            with one_blas_thread():
                gram, kuf_y = self.compiled.fit_stats(u.double().numpy(), y[order].double().numpy(), self._vt,
                                                      self.axis, self.reach, *self._shape(), self._rows(u))
            return torch.from_numpy(gram), torch.from_numpy(kuf_y)
        return self.products(self._blocks(u, self.acc_dtype), y[order].to(self.acc_dtype))

    def products(self, blocks: Iterable[Block], y: Tensor) -> tuple[Tensor, Tensor]:
        """Kuf Kfu [M, M] and Kuf y [M] summed over the kernel blocks of the sorted data, y [N] sorted alike."""
        m = self.num_inducing
        kuf_kfu = torch.zeros(m, m, dtype=y.dtype, device=y.device)  # [M, M]
        kuf_y = torch.zeros(m, dtype=y.dtype, device=y.device)  # [M]
        with one_blas_thread():
            for rows, cols, kb in blocks:  # kb: [c, m_w] Kfu rows of the block
                _add_gram(kuf_kfu[cols, cols], kb)
                kuf_y[cols].addmv_(kb.T, y[rows])
        if kuf_kfu.device.type == "cpu":
            return kuf_kfu, kuf_y  # `_add_gram` added whole (symmetric) grams
        lower = kuf_kfu.tril_()
        return lower + lower.tril(-1).T, kuf_y

    # -------------------------------------------------------------- predict
    def predict(self, x: Tensor, w: Tensor, p: Tensor | None, kss: float) -> tuple[Tensor, Tensor | None]:
        """k_s^T w [S] and, if P [M, M] is given, kss - k_s^T P k_s [S] at x [S, D]; w, P in sorted Z order."""
        if len(x) == 0:
            return x.new_zeros(0, dtype=w.dtype), None if p is None else x.new_zeros(0, dtype=p.dtype)
        u, order = self._sorted(x)
        if self.compiled is not None:
            p_host = np.zeros((0, 0)) if p is None else p.double().numpy()
            with one_blas_thread():
                mean_np, quad_np = self.compiled.predictive_sums(u.double().numpy(), self._vt, self.axis, self.reach,
                                                                 *self._shape(), self._rows(u),
                                                                 w.double().numpy(), p_host)
            mean, quad = torch.from_numpy(mean_np), None if p is None else torch.from_numpy(quad_np)
        else:
            mean, quad = self.predictive_sums(self._blocks(u, w.dtype), len(x), w, p)
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(len(order), device=order.device)
        return mean[inverse], None if quad is None else kss - quad[inverse]

    def predictive_sums(self, blocks: Iterable[Block], n: int, w: Tensor,
                        p: Tensor | None) -> tuple[Tensor, Tensor | None]:
        """k_s^T w [S] and k_s^T P k_s [S] (if P is given) over the kernel blocks of S sorted points."""
        mean = w.new_zeros(n)  # [S]; 0 (the prior) for points beyond every window
        quad = None if p is None else p.new_zeros(n)  # [S]
        with one_blas_thread():
            for rows, cols, kb in blocks:  # kb: [c, m_w] Ksu rows of the block
                torch.mv(kb, w[cols], out=mean[rows])
                if quad is not None and p is not None:
                    _quadratic_forms(kb, p[cols, cols], quad[rows])
        return mean, quad

    def windows(self, x: Tensor) -> tuple[Tensor, list[tuple[slice, slice]]]:
        """The order sorting x [N, D] and, per block of sorted rows, its window of sorted inducing points."""
        u, order = self._sorted(x)
        return order, [(rows, cols) for rows, cols, _ in self._plan(u).blocks]

    # ------------------------------------------------------------- internals
    def _shape(self) -> tuple[float, float, int]:
        """(s2, alpha, integer power or 0) for the compiled kernels."""
        return self.kernel.variance, self.kernel.alpha, self.power or 0

    def _rows(self, u: Tensor) -> int:
        """Rows per compiled block of the sorted points u [N, D]: spanning about COMPILED_EXTENT reach."""
        n, span = len(u), float(u[-1, self.axis] - u[0, self.axis]) if len(u) else 0.0
        if math.isinf(self.reach) or span <= 0:
            return max(1, min(n, self.max_rows))
        return min(self.max_rows, max(16, math.ceil(n * COMPILED_EXTENT * self.reach / span)))

    def _sorted(self, x: Tensor) -> tuple[Tensor, Tensor]:
        u = x * self.scale  # [N, D]
        order = torch.argsort(u[:, self.axis], stable=True)
        return u[order].contiguous(), order

    def _plan(self, u: Tensor) -> _Plan:
        """Row blocks of the sorted scaled points u [N, D], their inducing windows, centres and flush flags."""
        n, m, axis = len(u), self.num_inducing, self.axis
        span = float(u[-1, axis] - u[0, axis])
        rows = self.max_rows if math.isinf(self.reach) or span <= 0 else \
            min(self.max_rows, max(64, math.ceil(n * self.block_extent * self.reach / span)))
        starts = torch.arange(0, n, rows, device=u.device)  # [B]
        ends = torch.clamp(starts + rows, max=n)  # [B]
        first, last = u[starts, axis], u[ends - 1, axis]  # [B] block extent along `axis`
        if math.isinf(self.reach):
            lo, hi = torch.zeros_like(starts), torch.full_like(starts, m)
        else:
            lo = torch.searchsorted(self.keys, first - self.reach)
            hi = torch.searchsorted(self.keys, last + self.reach, right=True)
        box_lo = torch.minimum(u.min(0).values, self.v.min(0).values)  # [D] bounding box of both sets
        box_hi = torch.maximum(u.max(0).values, self.v.max(0).values)
        centre = ((box_lo + box_hi) / 2).repeat(len(starts), 1)  # [B, D]
        centre[:, axis] = (first + last) / 2
        # the largest |u - v|^2 inside each block bounds its smallest kernel value
        extent = box_hi - box_lo  # [D]
        cols_first = self.keys[torch.clamp(lo, max=m - 1)]
        cols_last = self.keys[torch.clamp(hi - 1, min=0)]
        along = torch.maximum(last, cols_last) - torch.minimum(first, cols_first)  # [B]
        r2_max = (extent * extent).sum() - extent[axis] ** 2 + along * along  # [B]
        k_min = self.kernel.variance * (1.0 + r2_max) ** -self.kernel.alpha  # [B]
        flush = (k_min < self.tiny) if self.tiny else torch.zeros_like(k_min, dtype=torch.bool)
        block_of_row = torch.arange(n, device=u.device) // rows  # [N]
        left = _augment_left(u - centre[block_of_row])  # [N, D + 2]
        right = _augment_right(self.v[None, :, :] - centre[:, None, :]) * self.fold  # [B, M, D + 2]
        rows = torch.stack([starts, ends, lo, hi, flush.to(starts.dtype)], 1).tolist()
        return _Plan([(slice(a, e), slice(i, j), bool(f)) for a, e, i, j, f in rows], left, right,
                     _needs_floor(extent, u.dtype))

    def _blocks(self, u: Tensor, dtype: torch.dtype | None = None) -> Iterator[Block]:
        """Yield (rows, window, kernel values [c, m_w] as `dtype`) per block; the tensor is reused by the next."""
        plan = self._plan(u)
        size = max(((r.stop - r.start) * (c.stop - c.start) for r, c, _ in plan.blocks), default=0)
        buffers = torch.empty(2, size, dtype=u.dtype, device=u.device)
        cast = None if dtype in (None, u.dtype) else torch.empty(size, dtype=dtype, device=u.device)
        for b, (rows, cols, flush) in enumerate(plan.blocks):
            if cols.stop <= cols.start:
                continue
            shape = (rows.stop - rows.start, cols.stop - cols.start)
            t, scratch = (buffer[: shape[0] * shape[1]].view(shape) for buffer in buffers)
            torch.mm(plan.left[rows], plan.right[b, cols].T, out=t)  # t' = t s2^(-1/alpha)
            if plan.floor:
                t.clamp_min_(self.fold)
            kb = self._power(t, scratch)
            if flush:
                torch.threshold_(kb, self.tiny, 0.0)
            yield rows, cols, kb if cast is None else cast[: kb.numel()].view_as(kb).copy_(kb)

    def _power(self, t: Tensor, scratch: Tensor) -> Tensor:
        """t'^-alpha (= s2 t^-alpha) in t or in scratch; returns the one holding it."""
        k = t.pow_(-self.kernel.alpha) if self.power is None else _integer_power(t, self.power, scratch).reciprocal_()
        return k if self.post == 1.0 else k.mul_(self.post)


@dataclass(frozen=True)
class _Plan:
    blocks: list[tuple[slice, slice, bool]]  # (rows, inducing window, flush tiny values) per block
    left: Tensor    # [N, D + 2]     [u, 1, 1 + |u|^2], u centred on its block's centre
    right: Tensor   # [B, M, D + 2]  s2^(-1/alpha) [-2 v, |v|^2, 1], v centred on each block's centre
    floor: bool     # rounding may take t below 1: clamp it


def _add_gram(out: Tensor, kb: Tensor) -> None:
    """out [m, m] += kb^T kb for kb [c, m]; on the CPU through numpy's BLAS (a SYRK), whose float64 kernels ran
    twice as fast as torch's MKL on the 2-core AMD machine measured (issue 13); elsewhere only the lower
    triangle's three quarters, [A B]^T [A B] needing A^T A, B^T A and B^T B."""
    if kb.device.type == "cpu":
        host = kb.numpy()
        out.numpy().__iadd__(host.T @ host)
        return
    half = kb.shape[1] // 2
    a, b = kb[:, :half], kb[:, half:]
    out[:half, :half].addmm_(a.T, a)
    out[half:, :half].addmm_(b.T, a)
    out[half:, half:].addmm_(b.T, b)


def _quadratic_forms(kb: Tensor, p: Tensor, out: Tensor) -> None:
    """out [c] = the rows' k^T P k for kb [c, m] and P [m, m]; the GEMM through numpy's BLAS on the CPU (as
    `_add_gram`)."""
    if kb.device.type == "cpu":
        host = kb.numpy()
        np.einsum("ij,ij->i", host @ p.numpy(), host, out=out.numpy())
        return
    torch.linalg.vecdot(kb @ p, kb, out=out)


def _needs_floor(extent: Tensor, dtype: torch.dtype) -> bool:
    """Whether the expansion's rounding, eps (1 + 4 |extent|^2), can reach 1/4 of t (>= 1) for centred inputs."""
    return float(torch.finfo(dtype).eps * (1.0 + 4.0 * (extent * extent).sum())) > 0.25


def _augment_left(u: Tensor) -> Tensor:
    return torch.cat([u, torch.ones_like(u[..., :1]), 1.0 + (u * u).sum(-1, keepdim=True)], -1)


def _augment_right(v: Tensor) -> Tensor:
    return torch.cat([-2.0 * v, (v * v).sum(-1, keepdim=True), torch.ones_like(v[..., :1])], -1)


def _integer_power(t: Tensor, p: int, scratch: Tensor) -> Tensor:
    """t^p for an integer p >= 1 by left-to-right square-and-multiply; returns t itself (p = 1) or `scratch`."""
    if p == 1:
        return t
    bits = bin(p)[3:]  # the bits after the leading one
    torch.mul(t, t, out=scratch)
    if bits[0] == "1":
        scratch.mul_(t)
    for bit in bits[1:]:
        scratch.mul_(scratch)
        if bit == "1":
            scratch.mul_(t)
    return scratch
