"""Sparse variational GP regression (Titsias' collapsed bound, GPflow's SGPR) in torch.

    from core.sgp import SGPR, RQKernel, maximize_elbo
    gp = SGPR(RQKernel(lengthscales=(0.09, 0.11), variance=0.7, alpha=10.0),
              noise_variance=1.0, white_variance=0.005, num_inducing=400, inducing="stride")
    gp.fit(X, y)                 # X [N, 2], y [N]: numpy or torch; returns gp
    mean, var = gp.predict(Xs)   # numpy [S], [S]: latent f, var includes the white term
    gp.inducing_points; gp.elbo(); maximize_elbo(gp, iterations=50)

Modules: `kernel` (RQ kernel), `inducing` (stride / k-means / grid), `bound` (the collapsed bound and the
posterior from M x M statistics), `banded` (the same factors on the band, where it is narrow), `blocks` (the
N-sized kernel work, blockwise), `host` (numpy / scipy BLAS on one thread), `model` (SGPR), `optimize` (ELBO
maximisation).
"""

from .inducing import INDUCING_METHODS, InducingMethod, select_inducing
from .kernel import RQKernel
from .model import SGPR
from .optimize import maximize_elbo

__all__ = ["INDUCING_METHODS", "SGPR", "InducingMethod", "RQKernel", "maximize_elbo", "select_inducing"]
