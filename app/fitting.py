"""Fitting the G-SGP's hyperparameters by the ELBO on one frame, as config changes clipped to the model's ranges."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from core.config import Config, iter_params
from core.frame import Frame
from core.sgp import maximize_elbo


@dataclass(frozen=True)
class FitReport:
    """Outcome of an ELBO fit: the bound (nats) before and after, every iterate, the config changes it made."""

    elbo_before: float
    elbo_after: float
    history: list[float]
    changes: dict[str, float]     # dotted path -> fitted value (applied by the session unless cancelled)
    cancelled: bool
    notes: list[str]              # values clipped to the config's ranges, what was not kept


def clip_to_ranges(values: dict[str, float]) -> tuple[dict[str, float], list[str]]:
    """Values clipped into each parameter's allowed range (open bounds nudged inside), with a note per clip."""
    specs = {spec.path: spec for spec in iter_params(Config())}
    out, notes = {}, []
    for path, value in values.items():
        spec, clipped = specs[path], float(value)
        if spec.ge is not None and (clipped < spec.ge or (spec.lower_open and clipped <= spec.ge)):
            clipped = float(spec.ge) * (1 + 1e-6) + 1e-12 if spec.lower_open else float(spec.ge)
        if spec.le is not None and (clipped > spec.le or (spec.upper_open and clipped >= spec.le)):
            clipped = float(spec.le) * (1 - 1e-6) if spec.upper_open else float(spec.le)
        if clipped != float(value):
            notes.append(f"{path}: fitted {value:.4g} is outside {spec.range_text()}, kept {clipped:.4g}")
        out[path] = clipped
    return out, notes


def fit_g_sgp(frame: Frame, config: Config, *,
              callback: Callable[[int, float], bool | None] | None = None) -> FitReport:
    """Maximise the G-SGP's collapsed ELBO on `frame`'s occupancy surface with `config.geometry.fit`.

    `callback(iteration, elbo)` sees every iterate (nats); returning False cancels. The report's changes are
    the fitted kernel as dotted config paths, clipped to the config's ranges.
    """
    from core import geometry

    geo, fit = config.geometry, config.geometry.fit
    occ = geometry.occupancy_surface(frame.lidar_points, geo, organized_shape=frame.meta.get("lidar_shape"))
    gp = geometry.fit_g_sgp(occ, config, tune=False)
    cancelled = [False]

    def step(iteration: int, elbo: float) -> bool:
        keep_going = callback is None or callback(iteration, elbo) is not False
        cancelled[0] = not keep_going
        return keep_going

    history = maximize_elbo(gp, iterations=fit.iterations, optimizer=fit.optimizer,
                            learning_rate=fit.learning_rate, fit_inducing=fit.fit_inducing, fit_noise=fit.fit_noise,
                            callback=step)
    hyper = gp.hyperparameters
    fitted = {"geometry.kernel.lengthscale_azimuth_rad": hyper["lengthscales"][0],
              "geometry.kernel.lengthscale_elevation_rad": hyper["lengthscales"][1],
              "geometry.kernel.variance": hyper["variance"], "geometry.kernel.alpha": hyper["alpha"],
              "geometry.kernel.white_variance": hyper["white_variance"]}
    if fit.fit_noise:
        fitted["geometry.kernel.noise_variance"] = hyper["noise_variance"]
    changes, notes = clip_to_ranges(fitted)
    if fit.fit_inducing:
        notes.append("the fitted inducing points are not kept: the config holds only their count and rule")
    return FitReport(elbo_before=history[0], elbo_after=max(history), history=list(history), changes=changes,
                     cancelled=cancelled[0], notes=notes)
