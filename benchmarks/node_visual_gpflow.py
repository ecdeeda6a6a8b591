"""The reference node's visual procedure re-done in GPflow float32, on one camera frame: strip scores by node order.

An independent re-implementation, written for the comparison in `benchmarks/node_strips.py` from the steps of
vg_sync_node.py (the halving) and vg_nav_node.py (gp_nav_img_pcl_cb, cam_gp_grid, the in-FoV loop of
sync_callback); it shares no code with the engine and runs in the GPflow venv (`bash scripts/install_gpflow.sh`):

    .venv-gpflow/bin/python benchmarks/node_visual_gpflow.py INPUTS.npz     # one JSON object on stdout

INPUTS.npz holds `cloud` (H, W, 3) float32, the camera's organized cloud in its optical frame (x right, y down,
z forward; NaN without a return), and `nav` (H, W) uint8, the navigability image (255 navigable, 0 not), both at
the camera's full size, as the sync node receives them. The steps:

1. the sync node keeps every 2nd row and column of both ([::2, ::2]);
2. each point goes to the camera's body frame, (x, y, z) = (z_opt, -x_opt, -y_opt), with its pixel's value;
3. points with 0.4 < r < 20 m (r from the camera) are kept, then every 10th (every n-th when n < 10);
4. inputs theta = atan2(y, x), polar = arccos(z / r); SGPR with RQ(lengthscales (0.11, 0.15), variance 0.7,
   alpha 10) + White(0.005), likelihood variance 1.0 (GPflow's default), zero mean, inducing inputs the data at
   range(0, n, max(1, int(n / 300))), nothing optimised, float32;
5. predict_f on the grid theta = arange(-0.47, 0.47, 0.02), polar = arange(1.2, 1.95, 0.02) (float32,
   theta-major): 47 x 38; a mean below 120 counts 0, above 120 counts 1 (exactly 120 would stay 120);
6. the LNP azimuths arange(-pi, pi, 0.1) (float32) inside [-0.55, 0.55], in order: the i-th gets the grid columns
   [4 i, min(4 i + 4, 47)) and the score sum / columns.
"""

from __future__ import annotations

import argparse
import json


def node_strips(cloud, nav) -> dict:
    """The node's strip score of every in-FoV LNP azimuth for one camera frame (see the module docstring)."""
    import gpflow
    import numpy as np

    f32 = np.float32
    cloud, nav = cloud[::2, ::2], nav[::2, ::2]
    x = cloud[..., 2].reshape(-1).astype(f32)
    y = (-cloud[..., 0]).reshape(-1).astype(f32)
    z = (-cloud[..., 1]).reshape(-1).astype(f32)
    value = nav.reshape(-1).astype(f32)
    with np.errstate(invalid="ignore"):
        dist = np.sqrt(x * x + y * y + z * z)
        near = dist > 0.4
        x, y, z, value, dist = x[near], y[near], z[near], value[near], dist[near]
        far = dist < 20
    x, y, z, value = x[far], y[far], z[far], value[far]
    step = min(10, x.size)
    x, y, z, value = x[::step], y[::step], z[::step], value[::step]
    r = np.sqrt(x * x + y * y + z * z)
    inputs = np.stack([np.arctan2(y, x), np.arccos(z / r)], axis=1).astype(f32)
    targets = value.reshape(-1, 1)
    n = inputs.shape[0]
    inducing = inputs[list(range(0, n, max(1, int(n / 300))))]

    gpflow.config.set_default_float(f32)
    rq = gpflow.kernels.RationalQuadratic(lengthscales=[0.11, 0.15])
    rq.variance.assign(0.7)
    rq.alpha.assign(10.0)
    white = gpflow.kernels.White()
    white.variance.assign(0.005)
    model = gpflow.models.SGPR((inputs, targets), rq + white, inducing,
                               mean_function=gpflow.mean_functions.Constant(0))

    theta = np.arange(-0.47, 0.47, 0.02, dtype=f32)
    polar = np.arange(1.2, 1.95, 0.02, dtype=f32)
    grid = np.array(np.meshgrid(theta, polar), dtype=f32).T.reshape(-1, 2)          # theta-major
    mean = model.predict_f(grid)[0].numpy().reshape(theta.size, polar.size)         # [theta, polar]
    counted = mean.copy()
    counted[mean < 120] = 0
    counted[mean > 120] = 1

    lnp_azimuth = np.arange(-np.pi, np.pi, 0.1, dtype=f32)
    strips, block = [], 0
    for a in lnp_azimuth:
        if a < -0.55 or a > 0.55:
            continue
        first, stop = 4 * block, min(4 * block + 4, theta.size)
        strips.append({"azimuth": float(a), "block": block, "columns": [first, stop],
                       "score": float(counted[first:stop].sum() / (stop - first))})
        block += 1
    return {"strips": strips, "n": int(n), "m": int(inducing.shape[0]), "grid": [int(theta.size), int(polar.size)],
            "mean_max": float(mean.max()), "mean_min": float(mean.min()), "gpflow": gpflow.__version__}


def main(argv: list[str] | None = None) -> int:
    """Read INPUTS.npz, print the strips as one JSON object."""
    import numpy as np

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("inputs", help="the .npz written by benchmarks/node_strips.py (cloud, nav)")
    args = parser.parse_args(argv)
    data = np.load(args.inputs)
    print(json.dumps(node_strips(data["cloud"], data["nav"])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
