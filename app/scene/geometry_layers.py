"""LiDAR-side layers (paper II-A): raw cloud, S_g, G-SGP inducing points, S_mu_g, S_sigma_g with V_th, G-LNPs."""

from __future__ import annotations

import numpy as np

from core.result import FrameResult

from . import surfaces
from .colors import LIDAR_RGB, THRESHOLD_RGB, Scale, fitted_scale, legend_html
from .layer import Layer, PointsLayer, PointsNode, draw_grid
from .markers import Markers


class RawCloud(PointsLayer):
    """The frame's LiDAR cloud P_l, in the LiDAR frame."""

    key, title, path = "raw", "Raw LiDAR cloud P_l", "/lidar/raw"

    def inputs(self, result: FrameResult) -> tuple:
        return (result.frame, self.view.point_size)

    def draw(self, result: FrameResult, previous) -> None:
        points = result.frame.lidar_points
        finite = points[np.all(np.isfinite(points), axis=1)]
        self.points.set(finite, LIDAR_RGB, point_size=self.view.point_size * 0.6)

    def legend(self, result: FrameResult) -> str:
        n = result.frame.lidar_points.shape[0]
        return legend_html(self.title, swatches={f"{n:,} points": LIDAR_RGB})


def _omega_scale(values: np.ndarray, rho_g: float) -> Scale:
    # warm = low occupancy (far), as the paper's Fig. 2
    return fitted_scale("turbo_r", values, unit="m", low=0.0, high=rho_g, low_text="far", high_text="near")


class Occupancy(PointsLayer):
    """S_g: each kept point at (a, b), coloured by its occupancy Omega = rho_g - r."""

    key, title, path = "occupancy", "Occupancy surface S_g", "/geometry/occupancy"
    default_visible = False

    def inputs(self, result: FrameResult) -> tuple:
        return (result.occupancy, self.view.key())

    def draw(self, result: FrameResult, previous) -> None:
        occ, rho_g = result.occupancy, result.config.geometry.rho_g_m
        n = occ.n_kept                                  # seam copies are drawn by the sphere anyway
        a, b, omega = occ.azimuth[:n], occ.elevation[:n], occ.occupancy[:n]
        pos = surfaces.place(a, b, projection=self.view.projection, radius=self.view.radii["occupancy"],
                             level="occupancy", rng=rho_g - omega)
        self.points.set(pos, _omega_scale(omega, rho_g).colors(omega), point_size=self.view.point_size)

    def legend(self, result: FrameResult) -> str:
        occ = result.occupancy
        scale = _omega_scale(occ.occupancy, result.config.geometry.rho_g_m)
        return legend_html(f"{self.title}: Omega = rho_g - r", scale,
                           note=f"{occ.n_kept:,} of {occ.n_raw:,} points inside (r_min, rho_g), "
                                f"+{occ.n_seam} seam copies")


class Inducing(PointsLayer):
    """The G-SGP's inducing inputs Z, on the S_g sphere."""

    key, title, path = "inducing", "G-SGP inducing points Z", "/geometry/inducing"
    point_shape = "diamond"
    default_visible = False

    def inputs(self, result: FrameResult) -> tuple:
        return (result.g_gp, self.view.key())

    def draw(self, result: FrameResult, previous) -> None:
        z = result.g_gp.inducing_points
        inside = np.abs(z[:, 0]) <= np.pi
        pos = surfaces.place(z[inside, 0], z[inside, 1], projection=self.view.projection,
                             radius=self.view.radii["occupancy"] * 0.995, level="occupancy")
        self.points.set(pos, (230, 30, 200), point_size=self.view.point_size * 2.5)

    def legend(self, result: FrameResult) -> str:
        gp = result.g_gp
        return legend_html(self.title, swatches={f"M = {gp.num_inducing} of n = {gp.num_data:,}": (230, 30, 200)},
                           note=f"ELBO {gp.elbo:.1f} nats")


class MeanSurface(PointsLayer):
    """S_mu_g: the G-SGP's predicted occupancy on the display grid."""

    key, title, path = "mean", "Predicted surface S_mu_g", "/geometry/mean"
    default_visible = False

    def inputs(self, result: FrameResult) -> tuple:
        return (result.surface, self.view.key())

    def draw(self, result: FrameResult, previous) -> None:
        grid, rho_g = result.surface, result.config.geometry.rho_g_m
        rng = np.clip(rho_g - grid.mean, 0.0, rho_g)
        pos = surfaces.grid_positions(grid, projection=self.view.projection, radius=self.view.radii["mean"],
                                      level="mean", rng=rng)
        colors = _omega_scale(grid.mean, rho_g).colors(grid.mean.ravel())
        self.mesh = draw_grid(self, self.points, self.mesh, grid, pos, colors)

    def legend(self, result: FrameResult) -> str:
        grid = result.surface
        return legend_html(f"{self.title}: mean of Omega", _omega_scale(grid.mean, result.config.geometry.rho_g_m),
                           note=f"{grid.shape[0]} x {grid.shape[1]} grid")


def _variance_scale(var: np.ndarray) -> Scale:
    return fitted_scale("gray", var, low_text="occupied", high_text="free")


class VarianceSurface(PointsLayer):
    """S_sigma_g coloured by predicted variance (white = free), with the iso-level var = V_th in orange."""

    key, title, path = "variance", "Variance surface S_sigma_g", "/geometry/variance"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.iso = PointsNode(scene, f"{self.path}/threshold", point_shape="circle")

    def inputs(self, result: FrameResult) -> tuple:
        return (result.surface, result.v_th, self.view.key())

    def draw(self, result: FrameResult, previous) -> None:
        grid = result.surface
        radius = self.view.radii["variance"]
        pos = surfaces.grid_positions(grid, projection=self.view.projection, radius=radius, level="variance")
        colors = _variance_scale(grid.var).colors(grid.var.ravel())
        self.mesh = draw_grid(self, self.points, self.mesh, grid, pos, colors)
        a, b = surfaces.threshold_crossings(grid, result.v_th)
        projection = "sphere" if self.view.projection == "reconstructed" else self.view.projection
        iso = surfaces.place(a, b, projection=projection, radius=radius * 0.99, level="variance")
        self.iso.set(iso, THRESHOLD_RGB, point_size=self.view.point_size * 2.0)

    def clear(self) -> None:
        super().clear()
        self.iso.hide()

    def legend(self, result: FrameResult) -> str:
        grid, geo = result.surface, result.config.geometry
        rule = (f"V_th = var_km mean + var_kv var = {geo.var_km:g} mean + {geo.var_kv:g} var"
                if geo.var_threshold_mode == "relative" else f"V_th = var_abs = {geo.var_abs:g}")
        free = int(result.free.sum())
        return legend_html(f"{self.title}: predicted variance", _variance_scale(grid.var),
                           marks={"V_th": result.v_th},
                           note=f"{rule}; {free} of {result.free.size} LNP-grid cells free (var > V_th)")


def cost_scale() -> Scale:
    """The cost scale of every LNP layer: 0 (green, preferred) to 1 (red, the mask value)."""
    return Scale("cost", 0.0, 1.0, low_text="best", high_text="masked")


class GLnps(Layer):
    """G-LNPs as spheres coloured by C_g."""

    key, title, path = "g_lnps", "G-LNPs (C_g)", "/lnp/g"
    default_visible = False          # the mode's own LNP layer is shown (see LayersPanel)

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.markers = Markers(scene, f"{self.path}/markers", shape="sphere", size=0.32)

    def inputs(self, result: FrameResult) -> tuple:
        return (result.g_lnps,)

    def draw(self, result: FrameResult, previous) -> None:
        lnps = result.g_lnps
        colors = cost_scale().colors(lnps.c_g)
        if previous is not None and np.array_equal(previous[0].xyz_lidar, lnps.xyz_lidar):
            self.markers.recolor(colors)          # only the costs changed
        else:
            self.markers.set(lnps.xyz_lidar, colors)

    def clear(self) -> None:
        self.markers.hide()

    def legend(self, result: FrameResult) -> str:
        lnps = result.g_lnps
        return legend_html(f"{self.title}: {len(lnps)} LNPs", cost_scale(),
                           note="C_g = k_dst d_tg + k_dir |a| + k_elv |b|, each term normalised")
