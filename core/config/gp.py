"""Parameters shared by the three sparse GPs (G-SGP, N-SGP, D-SGP): kernel, inducing points, fitting."""

from __future__ import annotations

from typing import Literal

from ._fields import Section, param


class KernelParams(Section):
    """Rational-quadratic kernel k = s2 (1 + r2 / (2 alpha))^-alpha plus a white term, Gaussian noise.

    The ranges are closed and the engine is tested at each bound (tests/test_sgp_bounds.py). The floors replace
    open bounds at 0, which admitted values no float type can run (a lengthscale of 1e-300 rad); 1e-6 is
    GPflow's lower bound on a Gaussian likelihood's variance.
    """

    lengthscale_azimuth_rad: float = param(
        0.09, ge=1e-3, le=3.0, step=0.005, unit="rad",
        help="RQ kernel lengthscale along azimuth a: how far (rad) one point's value spreads sideways.")
    lengthscale_elevation_rad: float = param(
        0.11, ge=1e-3, le=3.0, step=0.005, unit="rad",
        help="RQ kernel lengthscale along elevation b: how far (rad) one point's value spreads up and down.")
    variance: float = param(
        0.7, ge=1e-6, le=1e5, step=0.05, unit="",
        help="RQ kernel signal variance s2 (prior variance of the latent surface, in squared output units).")
    alpha: float = param(
        10.0, ge=1e-6, le=1e3, step=0.5, unit="",
        help="RQ kernel relative weighting alpha: small mixes many lengthscales, large tends to the RBF kernel.")
    white_variance: float = param(
        0.005, ge=0.0, le=1e3, step=0.001, unit="",
        help="White-noise kernel term added to the RQ kernel (the reference's 0.005); it is part of f's variance.")
    noise_variance: float = param(
        1.0, ge=1e-6, le=1e5, step=0.05, unit="",
        help="Gaussian likelihood variance sigma_n^2 (GPflow's SGPR default 1.0, which the reference keeps).")


class FitParams(Section):
    """Maximising the collapsed ELBO over kernel hyperparameters (and optionally inducing locations)."""

    optimizer: Literal["adam", "lbfgs"] = param(
        "lbfgs", help="Optimiser for the ELBO: L-BFGS (few, exact steps) or Adam (many small steps).")
    iterations: int = param(
        50, ge=1, le=5000, step=1, help="Optimiser iterations when fitting hyperparameters.")
    learning_rate: float = param(
        0.05, ge=1e-6, le=10.0, step=0.01,
        help="Adam's step size (in log-parameter units); L-BFGS chooses its steps by line search and ignores it. "
             "Floor 1e-6 rather than an open bound at 0: a step of 1e-6 moves nothing visible already, and the "
             "engine flushes subnormal floats to 0 (so 5e-324 was refused as 'not > 0').")
    fit_inducing: bool = param(
        False, help="Also move the inducing points to maximise the ELBO (slower; the reference keeps them).")
    fit_noise: bool = param(
        False, help="Also fit the likelihood noise variance (the reference keeps it fixed at 1.0).")


InducingMethod = Literal["stride", "kmeans", "grid"]
