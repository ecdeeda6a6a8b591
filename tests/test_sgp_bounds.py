"""The G-SGP's and N-SGP's kernel / GP parameters at the bounds the config model declares: a fit and a predict
on a small scan give finite means, variances and ELBO (issue 14: alpha near 1e-4 overflowed in blocks.py).

The bounds are read from the config model (`iter_params`), never written here, so a range that is widened
without the engine following fails this test.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from core.config import Config, iter_params
from core.config.gp import KernelParams
from core.sgp import SGPR, RQKernel
from core.sgp.blocks import CrossCovariance
from core.sgp.model import TRUNCATION

SECTIONS = {"geometry.kernel": "geometry.num_inducing", "visual.n_kernel": "visual.n_num_inducing"}
"""Each GP's kernel section and its inducing-count field."""


def _scan(n: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A small 16-beam-like scan: (azimuth, elevation) rad [n, 2], range-like targets [n], 200 queries."""
    rng = np.random.default_rng(seed)
    x = np.stack([rng.uniform(-np.pi, np.pi, n), rng.choice(np.linspace(-0.26, 0.26, 16), n)], 1)
    y = 4.0 + np.sin(3 * x[:, 0]) + 2 * x[:, 1] + rng.normal(0.0, 0.01, n)
    xs = np.stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(-0.3, 0.3, 200)], 1)
    return x, y, xs


def _cases() -> list[tuple[str, str, float]]:
    """(kernel section, field, value) for each bound of each kernel field, and (section, inducing field, M)."""
    specs = {spec.path: spec for spec in iter_params(Config())}
    cases = []
    for section, inducing in SECTIONS.items():
        for name in KernelParams.model_fields:
            spec = specs[f"{section}.{name}"]
            cases += [(section, name, bound) for bound in (spec.ge, spec.le) if bound is not None]
        spec = specs[inducing]
        cases += [(section, inducing, bound) for bound in (spec.ge, spec.le)]
    return cases


CASES = _cases()


def test_kernel_ranges_are_closed_and_bounded():
    """Every kernel field has both bounds, and they are closed: the engine is run at the bound itself."""
    specs = {spec.path: spec for spec in iter_params(Config())}
    for section in SECTIONS:
        for name in KernelParams.model_fields:
            spec = specs[f"{section}.{name}"]
            assert spec.ge is not None and spec.le is not None, spec.path
            assert not spec.lower_open and not spec.upper_open, spec.path


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
@pytest.mark.parametrize(("section", "name", "value"), CASES, ids=[f"{s}.{n}={v:g}" for s, n, v in CASES])
def test_fit_predict_finite_at_config_bound(section, name, value, dtype):
    config = Config()
    kernel = config.geometry.kernel if section == "geometry.kernel" else config.visual.n_kernel
    num_inducing = config.geometry.num_inducing if section == "geometry.kernel" else config.visual.n_num_inducing
    if name in KernelParams.model_fields:
        kernel = KernelParams(**(kernel.model_dump() | {name: value}))
    else:
        num_inducing = int(value)
    x, y, xs = _scan()
    gp = SGPR.from_params(kernel, num_inducing=num_inducing, dtype=dtype).fit(x, y)
    mean, var = gp.predict(xs)
    assert np.isfinite(mean).all() and np.isfinite(var).all()
    assert (var >= 0).all()
    assert np.isfinite(gp.elbo())
    assert np.isfinite(gp.predict_mean(xs)).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
@pytest.mark.parametrize(("alpha", "variance"), [(1e-6, 0.7), (1e-4, 1e5), (1e-4, 1e-6), (1e3, 1e5), (10.0, 0.7)])
def test_blockwise_kernel_is_the_dense_kernel_at_extremes(alpha, variance, dtype):
    """Kuu and the Kuf blocks equal the dense RQ kernel (log1p form, float64) where s2^(-1/alpha) leaves float
    range (small alpha) and where the scaled inputs are large (no truncation, one centre)."""
    kernel = RQKernel(lengthscales=(0.09, 0.11), variance=variance, alpha=alpha)
    x, _, _ = _scan(n=300)
    x = torch.as_tensor(x, dtype=dtype)
    z = x[::6]
    cross = CrossCovariance(kernel, z, tol=TRUNCATION[dtype], acc_dtype=torch.float64)
    zs = z[cross.order].double()
    rtol = 3e-4 if dtype == torch.float32 else 1e-9  # float32: rounding of t, times alpha in t^-alpha
    torch.testing.assert_close(cross.kuu(), kernel.K(zs, zs), rtol=rtol, atol=variance * TRUNCATION[dtype])
    u, order = cross._sorted(x)
    kuf = torch.zeros(len(x), len(z), dtype=torch.float64)  # [N, M] sorted rows and columns
    for rows, cols, kb in cross._blocks(u, torch.float64):
        kuf[rows, cols] = kb
    dense = kernel.K(x[order].double(), zs)  # [N, M]
    torch.testing.assert_close(kuf, dense, rtol=rtol, atol=2 * variance * TRUNCATION[dtype])
