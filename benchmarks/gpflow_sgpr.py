"""GPflow's SGPR on a saved scan, as the reference vg_nav node runs it: build the model, predict on the grids.

Run by `vgnav bench --gpflow PYTHON` in a separate interpreter that has GPflow (GPflow 2.11 pins numpy < 2 and
TensorFlow, which the engine's venv does not want): `bash scripts/install_gpflow.sh` makes `.venv-gpflow/`.

    python benchmarks/gpflow_sgpr.py SCAN.npz --repeats 10    # prints one JSON object on stdout

SCAN.npz holds X (n, 2) (azimuth, elevation) rad, y (n,) Omega = rho_g - r m, Z (M, 2) the inducing points our
engine chose (the same stride), Xs (S, 2) the prediction points, and the kernel: lengthscales (2,), variance,
alpha, white, noise. The reference keeps the hyperparameters fixed and fits nothing, so one frame is the model's
construction and `predict_f` (GPflow recomputes its Cholesky factors inside `predict_f`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Time GPflow SGPR build + predict_f (ms medians) on the scan; JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scan", help="the .npz written by app/benchmark.py")
    parser.add_argument("--repeats", type=int, default=10, help="timed repetitions after 2 warm-up runs")
    parser.add_argument("--dtype", default="float32", choices=("float32", "float64"), help="GPflow's default float")
    args = parser.parse_args(argv)

    import gpflow
    import numpy as np
    import tensorflow as tf

    dtype = getattr(np, args.dtype)
    gpflow.config.set_default_float(dtype)
    data = np.load(args.scan)
    x, y, z, xs = (data[k].astype(dtype) for k in ("X", "y", "Z", "Xs"))

    def frame() -> tuple[np.ndarray, np.ndarray]:
        kernel = gpflow.kernels.RationalQuadratic(lengthscales=data["lengthscales"].astype(dtype),
                                                  variance=float(data["variance"]), alpha=float(data["alpha"])) \
            + gpflow.kernels.White(variance=float(data["white"]))
        model = gpflow.models.SGPR((x, y[:, None]), kernel, inducing_variable=z,
                                   noise_variance=float(data["noise"]))
        mean, var = model.predict_f(xs)
        return mean.numpy(), var.numpy()

    samples = []
    for i in range(2 + args.repeats):
        start = time.perf_counter()
        mean, var = frame()
        if i >= 2:
            samples.append((time.perf_counter() - start) * 1e3)
    print(json.dumps({"gpflow_sgpr_ms": statistics.median(samples), "samples_ms": samples,
                      "gpflow": gpflow.__version__, "tensorflow": tf.__version__, "dtype": args.dtype,
                      "n": int(x.shape[0]), "m": int(z.shape[0]), "s": int(xs.shape[0]),
                      "tf_threads": [tf.config.threading.get_intra_op_parallelism_threads(),
                                     tf.config.threading.get_inter_op_parallelism_threads()],
                      "mean": mean[:, 0].tolist(), "var": var[:, 0].tolist()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
