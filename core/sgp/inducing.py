"""Choosing the inducing inputs Z [M, D] from the data X [N, D]: even stride, k-means or a regular grid.

Every method returns all N data points when N <= M (the documented fallback for small clouds).
"""

from __future__ import annotations

import math
from typing import Literal

import torch
from torch import Tensor

InducingMethod = Literal["stride", "kmeans", "grid"]
INDUCING_METHODS: tuple[str, ...] = ("stride", "kmeans", "grid")

KMEANS_ITERATIONS = 25


def stride_indices(n: int, m: int) -> range:
    """The reference's choice: range(0, n, max(1, int(n / m))), i.e. ceil(n / stride) >= m points (m <= n)."""
    return range(0, n, max(1, int(n / m)))


def select_inducing(x: Tensor, m: int, method: str, *, lengthscales: tuple[float, ...], seed: int = 0) -> Tensor:
    """Inducing inputs [M', D] for data x [N, D]: M' = N when N <= m, else about m (stride gives ceil(N/stride))."""
    if method not in INDUCING_METHODS:
        raise ValueError(f"inducing must be one of {', '.join(INDUCING_METHODS)}, not {method!r}")
    if len(x) <= m:
        return x.clone()
    if method == "stride":
        return x[torch.as_tensor(stride_indices(len(x), m), device=x.device)].clone()
    scale = torch.tensor(lengthscales, dtype=x.dtype, device=x.device)  # [D], cluster in kernel units
    if method == "kmeans":
        return kmeans(x / scale, m, seed=seed) * scale
    return grid(x / scale, m) * scale


def kmeans(x: Tensor, m: int, *, seed: int = 0, iterations: int = KMEANS_ITERATIONS) -> Tensor:
    """m cluster centres [m, D] of x [N, D] (k-means++ seeding from `seed`, then Lloyd iterations)."""
    generator = torch.Generator(device="cpu").manual_seed(seed)
    n = len(x)
    first = int(torch.randint(n, (1,), generator=generator))
    centres = x.new_empty(m, x.shape[1])
    centres[0] = x[first]
    d2 = ((x - centres[0]) ** 2).sum(1)  # [N] squared distance to the nearest centre so far
    for k in range(1, m):
        weights = d2.clamp_min(0).double().cpu()
        pick = int(torch.multinomial(weights, 1, generator=generator)) if float(weights.sum()) > 0 else \
            int(torch.randint(n, (1,), generator=generator))
        centres[k] = x[pick]
        d2 = torch.minimum(d2, ((x - centres[k]) ** 2).sum(1))
    for _ in range(iterations):
        label = torch.cdist(x, centres, compute_mode="donot_use_mm_for_euclid_dist").argmin(1)  # [N]
        sums = torch.zeros_like(centres).index_add_(0, label, x)  # [m, D]
        counts = torch.bincount(label, minlength=m).to(x.dtype)  # [m]
        moved = torch.where(counts[:, None] > 0, sums / counts.clamp_min(1)[:, None], centres)  # empty: stay
        if torch.equal(moved, centres):
            break
        centres = moved
    return centres


def grid(x: Tensor, m: int) -> Tensor:
    """About m points [m', D] on a regular grid over the bounding box of x [N, D] (equal steps in x's units)."""
    lo, hi = x.min(0).values, x.max(0).values  # [D]
    extent = (hi - lo).tolist()
    d = len(extent)
    spread = [e for e in extent if e > 0]
    # points per dimension proportional to the extent, product about m; flat dimensions get one point
    step = (math.prod(spread) / m) ** (1.0 / len(spread)) if spread else 1.0
    counts = [max(1, round(e / step)) if e > 0 else 1 for e in extent]
    axes = [torch.linspace(float(lo[i]), float(hi[i]), counts[i], dtype=x.dtype, device=x.device)
            if counts[i] > 1 else ((lo[i] + hi[i]) / 2).reshape(1) for i in range(d)]
    return torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d)
