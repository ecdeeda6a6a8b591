"""SGPR: sparse variational GP regression with Titsias' collapsed bound, as GPflow's `SGPR` computes it.

Model (GPflow: SGPR(data, RationalQuadratic(lengthscales, variance, alpha) + White(white), Z, noise_variance)):

    f ~ GP(0, k_rq + white * delta),   y_i = f(x_i) + e_i,   e_i ~ N(0, noise)

with inducing values u = f(Z). As in GPflow, the white term sits on Kuu's diagonal and in k(x, x), never in
Kuf or k(Z, s); predicted variances of f include it. Work per fit is O(N M^2) (blockwise, `blocks.py`), the
posterior factors (w, P) are cached at fit and each predict is O(S M^2) with no factorisation. With the inducing
points sorted along the scan's azimuth, Kuu and Kuu + Kuf Kfu / noise are banded: on the CPU the factors come
from banded Cholesky where the measured band is narrow (`banded.py`), else from the dense reference (`bound.py`);
`factorization` says which.

Precision: inputs and kernel blocks are in the model's dtype; the sums over the data (Kuf Kfu, Kuf y), the M x M
algebra and the predictive sums run in float64. Float32 sums are not enough: Kuu + Kuf Kfu / noise must resolve
the white floor (0.005) under entries of size N/M s2^2 / noise, and rounding Kuf Kfu to float32 alone moved the
posterior mean by 1e-3..1e-2 at noise 0.01 in tests. With float64 sums a float32 model stays within about 2e-5
(mean) and 5e-4 (variance) of float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch
from torch import Tensor

from ..errors import EngineError
from . import banded, bound
from .blocks import CrossCovariance
from .inducing import INDUCING_METHODS, select_inducing
from .kernel import RQKernel

if TYPE_CHECKING:
    from ..config import KernelParams

SUM_DTYPE = torch.float64
"""dtype of every sum over data or inducing points (Kuf Kfu, Kuf y, k_s^T w, k_s^T P k_s) and of the M x M algebra
(Cholesky, Kuu^-1, P), whatever the model dtype."""

TRUNCATION = {torch.float32: 1e-6, torch.float64: 1e-12}
"""Default `truncation` per dtype: kernel values below this fraction of s2 are taken as zero in Kuf and Kus."""


class TrainingData(NamedTuple):
    """What a fit conditions on: inputs x [N, D], targets y [N] and inducing inputs z [M, D] (model dtype)."""

    x: Tensor
    y: Tensor
    z: Tensor


@dataclass
class _Posterior:
    """What a fit caches for the reports and every predict."""

    cross: CrossCovariance      # kernel blocks against the sorted inducing points
    stats: bound.DataStats
    factors: bound.Factors
    banded: bool                # whether the factors came from the banded path (`banded.py`)
    p: Tensor | None            # [M, M] P = Kuu^-1 - Sigma (sorted order); None until a variance is asked


def _dtype(value: torch.dtype | str) -> torch.dtype:
    dtype = getattr(torch, value) if isinstance(value, str) else value
    if dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dtype must be float32 or float64, not {value!r}")
    return dtype


class SGPR:
    """Sparse GP regression (collapsed bound) with an RQ + white kernel, zero mean and Gaussian noise."""

    def __init__(self, kernel: RQKernel, *, noise_variance: float = 1.0, white_variance: float = 0.0,
                 num_inducing: int = 400, inducing: str = "stride", jitter: float = 1e-6,
                 device: str | torch.device = "cpu", dtype: torch.dtype | str = torch.float32, seed: int = 0,
                 truncation: float | None = None, compiled: bool | None = None) -> None:
        """Set up the model (no data yet: call `fit`).

        kernel          the RQ kernel (lengthscales in input units, rad for (azimuth, elevation))
        noise_variance  Gaussian likelihood variance s_n (squared output units; GPflow's SGPR default 1.0)
        white_variance  GPflow's White kernel variance, part of f (0 = none)
        num_inducing    M asked for; see `num_inducing_used`
        inducing        "stride" (the reference's even stride over the data order), "kmeans" (seeded) or "grid"
        jitter          added to Kuu's diagonal as jitter * s2; GPflow adds an absolute default_jitter() = 1e-6
                        instead, the same at s2 = 1 (7e-7 at the reference's s2 = 0.7, under its white 0.005)
        device, dtype   torch device ("cpu", "cuda", ...) and float32 / float64
        seed            k-means seed
        truncation      kernel values below truncation * s2 are taken as zero in Kuf and Ksu (None: 1e-6 for
                        float32, under its own rounding; 1e-12 for float64; 0: every pair)
        compiled        the CPU's compiled kernels (`compiled.py`; None: where they load, False: torch's blocks
                        and the Python selected inversion, the reference)
        """
        if inducing not in INDUCING_METHODS:
            raise ValueError(f"inducing must be one of {', '.join(INDUCING_METHODS)}, not {inducing!r}")
        if not jitter >= 0 or num_inducing < 1:
            raise ValueError("need jitter >= 0 and num_inducing >= 1")
        self.kernel = kernel
        self.noise_variance, self.white_variance = _variances(noise_variance, white_variance)
        self.num_inducing = int(num_inducing)
        self.inducing = inducing
        self.jitter = float(jitter)
        self.device = torch.device(device)
        self.dtype = _dtype(dtype)
        self.seed = int(seed)
        self.truncation = TRUNCATION[self.dtype] if truncation is None else float(truncation)
        self.compiled = compiled
        self._data: TrainingData | None = None  # set by fit
        self._posterior: _Posterior | None = None  # set with the data

    @classmethod
    def from_params(cls, kernel: KernelParams, *, num_inducing: int, inducing: str = "stride",
                    device: str | torch.device = "cpu", dtype: torch.dtype | str = torch.float32,
                    jitter: float = 1e-6, seed: int = 0, truncation: float | None = None) -> SGPR:
        """A model from the config's kernel section (lengthscales (azimuth, elevation) rad, s2, alpha, noise)."""
        rq = RQKernel(lengthscales=(kernel.lengthscale_azimuth_rad, kernel.lengthscale_elevation_rad),
                      variance=kernel.variance, alpha=kernel.alpha)
        return cls(rq, noise_variance=kernel.noise_variance, white_variance=kernel.white_variance,
                   num_inducing=num_inducing, inducing=inducing, jitter=jitter, device=device, dtype=dtype,
                   seed=seed, truncation=truncation)

    # ------------------------------------------------------------------ fit
    def fit(self, x: Any, y: Any, inducing_points: Any = None) -> SGPR:
        """Condition on data x [N, D], y [N] (numpy or torch); inducing points chosen, or given [M, D]; self."""
        self._set_flush()
        x, y = self._inputs(x, "X"), self._as_tensor(y, "y").reshape(-1)
        if len(y) != len(x):
            raise EngineError(f"SGPR.fit: X has {len(x)} rows but y has {len(y)} values")
        if inducing_points is None:
            z = select_inducing(x, self.num_inducing, self.inducing, lengthscales=self.kernel.lengthscales,
                                seed=self.seed)
        else:
            z = self._inputs(inducing_points, "inducing_points")
        self._condition(TrainingData(x, y, z))
        return self

    def set_state(self, *, kernel: RQKernel | None = None, white_variance: float | None = None,
                  noise_variance: float | None = None, inducing_points: Any = None) -> SGPR:
        """Replace the kernel, the white and noise variances and / or the inducing inputs [M, D] (None: keep) and
        condition again on the data of the last fit; self."""
        data = self.data
        noise, white = _variances(self.noise_variance if noise_variance is None else noise_variance,
                                  self.white_variance if white_variance is None else white_variance)
        z = data.z if inducing_points is None else self._inputs(inducing_points, "inducing_points")
        self.kernel = self.kernel if kernel is None else kernel
        self.noise_variance, self.white_variance = noise, white
        self._condition(data._replace(z=z))
        return self

    @property
    def data(self) -> TrainingData:
        """The inputs [N, D], targets [N] and inducing inputs [M, D] of the last fit, as tensors."""
        if self._data is None:
            raise EngineError("SGPR: fit() has not been called")
        return self._data

    def _condition(self, data: TrainingData) -> None:
        """Compute the data statistics, the bound's factors and the cached posterior for `data`, and keep both."""
        x, y, z = data
        cross = CrossCovariance(self.kernel, z, tol=self.truncation, acc_dtype=SUM_DTYPE, compiled=self.compiled)
        kuf_kfu, kuf_y = cross.stats(x, y)
        stats = bound.DataStats(
            n=len(x), yy=(y.to(SUM_DTYPE) ** 2).sum(),
            trace_kff=torch.tensor(len(x) * (self.kernel.variance + self.white_variance),
                                   dtype=SUM_DTYPE, device=self.device),
            kuf_y=kuf_y, kuf_kfu=kuf_kfu)
        noise = torch.tensor(self.noise_variance, dtype=SUM_DTYPE, device=self.device)
        self._data, self._posterior = data, self._factorize(cross, stats, noise)

    def _factorize(self, cross: CrossCovariance, stats: bound.DataStats, noise: Tensor) -> _Posterior:
        """The posterior cache: on the band where it is narrow (CPU only, `banded.py`, with P), else dense
        (`bound.py`, the reference; P formed by the first predict that reads it)."""
        kuu = self._with_white(cross.kuu())  # [M, M]
        floor = self.white_variance + self.jitter * self.kernel.variance  # Kuu's diagonal term
        if self.device.type == "cpu" and floor > 0:
            on_band = banded.factorize(kuu, stats, noise, band=cross.index_band(2.0 * cross.reach), floor=floor,
                                       compiled=cross.compiled is not None)
            if on_band is not None:
                factors, p = on_band
                return _Posterior(cross, stats, factors, banded=True, p=p)
        return _Posterior(cross, stats, bound.factorize(kuu, stats, noise), banded=False, p=None)

    def _with_white(self, kzz: Tensor) -> Tensor:
        """Kuu [M, M] = k(Z, Z) + (white + jitter s2) I, in place on k(Z, Z) [M, M]."""
        kzz.diagonal().add_(self.white_variance + self.jitter * self.kernel.variance)
        return kzz

    # -------------------------------------------------------------- predict
    def predict(self, xs: Any, *, as_numpy: bool = True) -> tuple[Any, Any]:
        """Posterior mean [S] and variance [S] of the latent f (variance includes the white term) at xs [S, D]."""
        self._set_flush()
        post = self._fitted()
        if post.p is None:
            post.p = bound.variance_matrix(post.factors)  # [M, M]
        kss = self.kernel.variance + self.white_variance
        mean, var = post.cross.predict(self._inputs(xs, "Xs", allow_empty=True), post.factors.w, post.p, kss)
        mean, var = mean.to(self.dtype), var.to(self.dtype).clamp_min_(0.0)
        return (mean.cpu().numpy(), var.cpu().numpy()) if as_numpy else (mean, var)

    def predict_mean(self, xs: Any, *, as_numpy: bool = True) -> Any:
        """Posterior mean [S] of f at xs [S, D] only (no variance work)."""
        self._set_flush()
        post = self._fitted()
        mean = post.cross.predict(self._inputs(xs, "Xs", allow_empty=True), post.factors.w, None, 0.0)[0]
        mean = mean.to(self.dtype)
        return mean.cpu().numpy() if as_numpy else mean

    # ------------------------------------------------------------ reporting
    def elbo(self) -> float:
        """The collapsed evidence lower bound (nats) at the current hyperparameters and inducing points."""
        post = self._fitted()
        return float(bound.elbo(post.stats, post.factors))

    def elbo_terms(self) -> dict[str, float]:
        """The bound's terms (nats): const, logdet, quad and trace; they sum to `elbo()`."""
        post = self._fitted()
        s, f = post.stats, post.factors
        return {"const": bound.const_term(s), "logdet": float(bound.logdet_term(s, f)),
                "quad": float(bound.quad_term(s, f)), "trace": float(bound.trace_term(s, f))}

    @property
    def inducing_points(self) -> np.ndarray:
        """The inducing inputs Z [M, D] in use (numpy, in the order chosen or given)."""
        return self.data.z.cpu().numpy()

    @property
    def factorization(self) -> str:
        """How the last fit factorised Kuu and Sigma^-1: "banded" (`banded.py`) or "dense" (`bound.py`)."""
        return "banded" if self._fitted().banded else "dense"

    @property
    def num_inducing_used(self) -> int:
        """M actually used: N when N <= num_inducing; the stride rule may give a few more than asked."""
        return 0 if self._data is None else len(self._data.z)

    @property
    def hyperparameters(self) -> dict[str, Any]:
        """Current lengthscales (tuple), variance, alpha, white_variance and noise_variance."""
        return {"lengthscales": self.kernel.lengthscales, "variance": self.kernel.variance,
                "alpha": self.kernel.alpha, "white_variance": self.white_variance,
                "noise_variance": self.noise_variance}

    # ------------------------------------------------------------ internals
    def _fitted(self) -> _Posterior:
        if self._posterior is None:
            raise EngineError("SGPR: fit() has not been called")
        return self._posterior

    def _set_flush(self) -> None:
        if self.dtype == torch.float32 and self.device.type == "cpu":
            torch.set_flush_denormal(True)

    def _as_tensor(self, value: Any, name: str) -> Tensor:
        try:
            tensor = torch.as_tensor(value).to(device=self.device, dtype=self.dtype)
        except (TypeError, ValueError, RuntimeError) as exc:
            raise EngineError(f"SGPR: {name} cannot be read as a {self.dtype} tensor ({exc})") from None
        if not bool(torch.isfinite(tensor).all()):
            raise EngineError(f"SGPR: {name} holds non-finite values (NaN or Inf); drop them before fitting")
        return tensor

    def _inputs(self, value: Any, name: str, *, allow_empty: bool = False) -> Tensor:
        tensor = self._as_tensor(value, name)
        d = self.kernel.input_dim
        if tensor.ndim == 1 and d == 1:
            tensor = tensor[:, None]
        if tensor.ndim != 2 or tensor.shape[1] != d:
            raise EngineError(f"SGPR: {name} must have shape (n, {d}), got {tuple(tensor.shape)}")
        if len(tensor) == 0 and not allow_empty:
            raise EngineError(f"SGPR: {name} is empty (no data points to fit)")
        return tensor.contiguous()


def _variances(noise_variance: float, white_variance: float) -> tuple[float, float]:
    """(noise, white) as floats, checked: noise > 0, white >= 0."""
    if not noise_variance > 0 or not white_variance >= 0:
        raise ValueError(f"need noise_variance > 0 and white_variance >= 0, not {noise_variance}, {white_variance}")
    return float(noise_variance), float(white_variance)
