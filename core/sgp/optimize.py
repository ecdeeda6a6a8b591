"""Fitting SGPR's hyperparameters (and optionally its inducing inputs) by maximising the collapsed ELBO.

Positive parameters are optimised as their logarithms: theta = log(l_1..l_D, s2, alpha, white, noise).
The white term is fitted only when it starts positive; noise only with `fit_noise`, Z only with
`fit_inducing`. The objective is the bound of `bound.py` in float64 with autograd, its Kuf blocks taken over
the same azimuth-local windows as the fit (planned at each evaluation's hyperparameters, the model's
truncation); each iterate's ELBO is recorded and the best one is kept, so the result is never worse than the
start.

L-BFGS takes its step length from a strong-Wolfe line search started at the quasi-Newton step (torch's lr = 1);
`learning_rate` is Adam's step size in log-parameter units (0.05 changes a parameter by about 5 % a step).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from ..errors import EngineError
from . import bound
from .blocks import CrossCovariance
from .kernel import RQKernel, rq

if TYPE_CHECKING:
    from .model import SGPR

LOG_BOUND = 20.0
"""Log-parameters are clamped to [-20, 20] (factors of about 5e8 either way) so a wild step stays finite."""

OPTIMIZERS = ("lbfgs", "adam")

LINE_SEARCH_EVALUATIONS = 20
"""At most this many ELBO evaluations in one L-BFGS line search."""

STALL = 1e-10
"""An iteration that changes the ELBO by less than this (relative) made no progress."""


@dataclass(frozen=True)
class _State:
    """One point of the search: hyperparameters and inducing inputs [M, D]."""

    kernel: RQKernel
    white: float
    noise: float
    z: Tensor


class _Objective:
    """ELBO(theta) for one data set, differentiable, in float64."""

    def __init__(self, gp: SGPR, *, fit_inducing: bool, fit_noise: bool) -> None:
        dt = torch.float64
        x, y, z = gp.data
        self.x, self.y = x.to(dt), y.to(dt)
        self.jitter = gp.jitter
        kernel = gp.kernel
        self.fit_white = gp.white_variance > 0
        self.fixed_white, self.fixed_noise = gp.white_variance, gp.noise_variance
        logs = [*kernel.lengthscales, kernel.variance, kernel.alpha]
        if self.fit_white:
            logs.append(gp.white_variance)
        self.fit_noise = fit_noise
        if fit_noise:
            logs.append(gp.noise_variance)
        self.theta = torch.tensor([math.log(v) for v in logs], dtype=dt, device=self.x.device,
                                  requires_grad=True)
        self.z = z.to(dt).clone().requires_grad_(fit_inducing)
        self.d = kernel.input_dim
        self.tol = gp.truncation

    @property
    def parameters(self) -> list[Tensor]:
        """The tensors the optimiser moves."""
        return [self.theta, self.z] if self.z.requires_grad else [self.theta]

    def _values(self) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        p = torch.exp(torch.clamp(self.theta, -LOG_BOUND, LOG_BOUND))
        d, k = self.d, self.d + 2
        white = p[k] if self.fit_white else p.new_tensor(self.fixed_white)
        noise = p[-1] if self.fit_noise else p.new_tensor(self.fixed_noise)
        return p[:d], p[d], p[d + 1], white, noise

    def elbo(self) -> Tensor:
        """The collapsed ELBO at the current parameters (raises EngineError where Kuu is not PD)."""
        lengthscales, variance, alpha, white, noise = self._values()
        plan = CrossCovariance(RQKernel(tuple(lengthscales.detach().tolist()), float(variance.detach()),
                                        float(alpha.detach())), self.z.detach(), tol=self.tol)
        z = self.z[plan.order]  # [M, D] sorted along the plan's axis
        m = len(z)
        kuu = rq(z, z, lengthscales, variance, alpha) + (white + self.jitter * variance) * torch.eye(
            m, dtype=z.dtype, device=z.device)  # [M, M]
        order, windows = plan.windows(self.x)
        x, y = self.x[order], self.y[order]
        kuf_kfu = z.new_zeros(m, m)  # [M, M]
        kuf_y = z.new_zeros(m)  # [M]
        for rows, cols in windows:
            kb = rq(x[rows], z[cols], lengthscales, variance, alpha)  # [c, m_w] rows of Kfu
            kuf_kfu[cols, cols] += kb.T @ kb
            kuf_y[cols] += kb.T @ y[rows]
        stats = bound.DataStats(n=len(x), yy=(y * y).sum(), trace_kff=len(x) * (variance + white),
                                kuf_y=kuf_y, kuf_kfu=kuf_kfu)
        return bound.elbo(stats, bound.factorize(kuu, stats, noise))

    def key(self) -> bytes:
        """The current parameter values, exactly, as bytes."""
        return b"".join(p.detach().cpu().numpy().tobytes() for p in self.parameters)

    def state(self) -> _State:
        """The current parameters as plain values."""
        with torch.no_grad():
            lengthscales, variance, alpha, white, noise = (v.detach() for v in self._values())
            kernel = RQKernel(lengthscales=tuple(lengthscales.tolist()), variance=float(variance),
                              alpha=float(alpha))
            return _State(kernel=kernel, white=float(white), noise=float(noise), z=self.z.detach().clone())


def _optimizer(name: str, params: list[Tensor], learning_rate: float) -> torch.optim.Optimizer:
    if name == "adam":
        return torch.optim.Adam(params, lr=learning_rate)
    if name == "lbfgs":
        # one iteration per step() so each reports; max_eval bounds the line search (torch's default,
        # max_iter * 5 // 4, would leave it no evaluation at all)
        return torch.optim.LBFGS(params, lr=1.0, max_iter=1, max_eval=LINE_SEARCH_EVALUATIONS + 1,
                                 history_size=20, line_search_fn="strong_wolfe")
    raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, not {name!r}")


def maximize_elbo(gp: SGPR, iterations: int = 50, optimizer: str = "lbfgs", learning_rate: float = 0.05, *,
                  fit_inducing: bool = False, fit_noise: bool = False,
                  callback: Callable[[int, float], bool | None] | None = None) -> list[float]:
    """Maximise a fitted gp's ELBO over log hyperparameters (and Z), keeping the best iterate in `gp` (refitted);
    returns the ELBO at the start and each iteration; callback(i, elbo) returning False stops early."""
    if iterations < 0 or not learning_rate > 0:
        raise ValueError("need iterations >= 0 and learning_rate > 0")
    objective = _Objective(gp, fit_inducing=fit_inducing, fit_noise=fit_noise)
    opt = _optimizer(optimizer, objective.parameters, learning_rate)
    scale = 1.0 / len(objective.x)  # the loss is -ELBO per data point
    fallback = [0.0]  # the loss returned where the bound cannot be evaluated (set from the start)
    seen: dict[bytes, float] = {}  # ELBO by parameter values, so an iterate the line search met is not redone
    last: list = [None]  # (key, loss, gradients) of the latest evaluation: L-BFGS re-asks at each step's start

    def closure() -> Tensor:
        key = objective.key()
        if last[0] is not None and last[0][0] == key:
            for p, g in zip(objective.parameters, last[0][2], strict=True):
                p.grad = g.clone()
            return last[0][1]
        opt.zero_grad()
        try:
            loss = -objective.elbo() * scale
        except EngineError:
            loss = None
        if loss is None or not bool(torch.isfinite(loss)):  # a step too far: worse than anything seen
            loss = torch.tensor(fallback[0], dtype=torch.float64)
        else:
            seen[key] = -float(loss.detach()) / scale
            loss.backward()
        last[0] = (key, loss.detach(), [torch.zeros_like(p) if p.grad is None else p.grad.clone()
                                        for p in objective.parameters])
        return loss

    with torch.no_grad():
        start = float(objective.elbo())
    fallback[0] = abs(start) * scale * 10.0 + 1e3
    history, best = [start], (start, objective.state())
    stalled = False
    for iteration in range(1, iterations + 1):
        opt.step(closure)
        value = seen.pop(objective.key(), None)
        seen.clear()
        try:
            if value is None:
                with torch.no_grad():
                    value = float(objective.elbo())
        except EngineError:
            break
        if not math.isfinite(value):
            break
        history.append(value)
        if value > best[0]:
            best = (value, objective.state())
        if callback is not None and callback(iteration, value) is False:
            break
        if abs(history[-1] - history[-2]) <= STALL * abs(history[-1]):
            if stalled or optimizer != "lbfgs":
                break  # converged
            # L-BFGS made no step (its line search failed along a poor quasi-Newton direction):
            # restart it, so the next step is a short steepest-ascent one
            opt = _optimizer(optimizer, objective.parameters, learning_rate)
            stalled = True
        else:
            stalled = False
    _apply(gp, best[1])
    return history


def _apply(gp: SGPR, state: _State) -> None:
    """Put a search state into the model (which refreshes its posterior cache)."""
    gp.set_state(kernel=replace(state.kernel), white_variance=state.white, noise_variance=state.noise,
                 inducing_points=state.z)
