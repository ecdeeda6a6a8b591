"""Camera-side layers (paper II-B, II-D): camera cloud by RGB and by navigability, N-SGP grid, D-SGP cloud,
VG-LNPs by C_vg with their status, V-LNPs, and the camera frustum with its image."""

from __future__ import annotations

import numpy as np
import viser.transforms as vtf

from core.config import c_vg_rule
from core.result import FrameResult
from core.visual import angle_frame_transform

from . import surfaces
from .colors import NAVIGABLE_RGB, NON_NAVIGABLE_RGB, OUTSIDE_FOV_RGB, Scale, fitted_scale, legend_html
from .geometry_layers import cost_scale
from .layer import Layer, PointsLayer, SegmentsNode, draw_grid
from .markers import Markers

NO_CAMERA = "unavailable: this frame has no camera"


def _visual_missing(result: FrameResult, what: str) -> str | None:
    if not result.frame.has_camera:
        return NO_CAMERA
    if getattr(result, what) is None:
        if result.evidence is not None:
            return "not computed by the evidence-aware planner (it judges LNPs by the ground memory)"
        return f"not computed in {result.mode_used}-Nav (choose VG or V)"
    return None


class CameraRgb(PointsLayer):
    """The organized camera cloud in the LiDAR frame, coloured by the RGB image (every 4th pixel)."""

    key, title, path = "camera_rgb", "Camera cloud (RGB)", "/camera/rgb"
    point_shape = "square"
    default_visible = False
    STRIDE = 4

    def unavailable(self, result: FrameResult) -> str | None:
        return None if result.frame.has_camera else NO_CAMERA

    def inputs(self, result: FrameResult) -> tuple:
        return (result.frame, self.view.point_size)

    def draw(self, result: FrameResult, previous) -> None:
        frame = result.frame
        cloud = frame.camera_cloud_in_lidar()[::self.STRIDE, ::self.STRIDE].reshape(-1, 3)
        rgb = (frame.rgb[::self.STRIDE, ::self.STRIDE].reshape(-1, 3) if frame.rgb is not None
               else np.full(cloud.shape, 160, np.uint8))
        finite = np.all(np.isfinite(cloud), axis=1)
        self.points.set(cloud[finite], rgb[finite], point_size=self.view.point_size * 0.8)

    def legend(self, result: FrameResult) -> str:
        return legend_html(self.title, note="colour = camera RGB")


class CameraNav(PointsLayer):
    """P_v: the camera points the visual SGPs use, coloured by their navigability iota (0 / 255)."""

    key, title, path = "camera_nav", "Navigability cloud P_v", "/camera/nav"

    def unavailable(self, result: FrameResult) -> str | None:
        return _visual_missing(result, "nav_values")

    def inputs(self, result: FrameResult) -> tuple:
        return (result.camera, result.nav_values, self.view.point_size)

    def draw(self, result: FrameResult, previous) -> None:
        colors = np.where((result.nav_values > 127)[:, None], NAVIGABLE_RGB, NON_NAVIGABLE_RGB).astype(np.uint8)
        if previous is not None and previous[0] is result.camera:
            self.points.recolor(colors)            # a class toggle: same points, new colours
        else:
            self.points.set(result.camera.points, colors, point_size=self.view.point_size * 1.2)

    def legend(self, result: FrameResult) -> str:
        cam = result.camera
        classes = ", ".join(result.config.visual.segmenter.navigable_classes) or "none"
        return legend_html(self.title, swatches={"navigable (255)": NAVIGABLE_RGB, "not (0)": NON_NAVIGABLE_RGB},
                           note=f"{cam.points.shape[0]:,} of {cam.n_valid:,} valid points; navigable classes: "
                                f"{classes}")


def _nav_scale() -> Scale:
    return Scale("RdYlGn", 0.0, 255.0, low_text="not navigable", high_text="navigable")


def place_in_angle_frame(layer: Layer, result: FrameResult) -> None:
    """Pose a layer drawn in the N-SGP's angles (visual.angle_frame: the camera link's by default) at that frame's
    origin inside the LiDAR-frame group, so its cells lie in the directions their angles name; the unrolled view's
    sheets stay in front of the LiDAR."""
    T = np.eye(4) if layer.view.projection == "unrolled" else \
        np.linalg.inv(angle_frame_transform(result.frame, result.config.visual.angle_frame))
    layer.node.wxyz, layer.node.position = vtf.SO3.from_matrix(T[:3, :3]).wxyz, T[:3, 3]


def toward_viewer(pos: np.ndarray, projection: str, amount: float = 1.0) -> np.ndarray:
    """Bring drawings on a sheet a little in front of it (sphere: 1 % inward per `amount`; unrolled: 5 cm nearer)."""
    if projection == "unrolled":
        return pos - np.array([0.05 * amount, 0.0, 0.0])
    return pos * (1.0 - 0.01 * amount)


def support_border(supported: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """(n, 2, 2) end points (a, b) rad of the cell edges between supported and unsupported cells of a (rows, cols)
    grid with cell centres `azimuth` (cols,) and `elevation` (rows,) rad."""
    da = abs(float(azimuth[1] - azimuth[0])) if azimuth.size > 1 else 0.02
    db = abs(float(elevation[1] - elevation[0])) if elevation.size > 1 else 0.02
    r, c = np.nonzero(supported[:, 1:] != supported[:, :-1])          # between columns c and c + 1
    a, b = (azimuth[c] + azimuth[c + 1]) / 2, elevation[r]
    columns = np.stack([np.column_stack([a, b - db / 2]), np.column_stack([a, b + db / 2])], axis=1)
    r, c = np.nonzero(supported[1:, :] != supported[:-1, :])          # between rows r and r + 1
    a, b = azimuth[c], (elevation[r] + elevation[r + 1]) / 2
    rows = np.stack([np.column_stack([a - da / 2, b]), np.column_stack([a + da / 2, b])], axis=1)
    return np.concatenate([columns, rows]).reshape(-1, 2, 2)


SUPPORT_BORDER_RGB = (40, 40, 40)         # the border of the cells without camera data, on the sheet
FADE_TO_RGB = np.array([236, 236, 236])   # unsupported N-SGP cells are drawn 75 % of the way to this grey
FADE = 0.75


def faded(colors: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Colours (n, 3) uint8 with those where `mask` (n,) is True faded toward a light grey."""
    out = colors.astype(np.float64)
    out[mask] = (1.0 - FADE) * out[mask] + FADE * FADE_TO_RGB
    return out.round().astype(np.uint8)


class NSgpGrid(PointsLayer):
    """The N-SGP mean over the visual grid (0 .. 255), on its display sphere; Omega_v_th marked in the legend.
    Cells the camera's data does not support (no camera point within visual.support_radius_rad) are faded and
    bordered by a dark line: their mean is the N-SGP's extrapolation."""

    key, title, path = "n_sgp", "N-SGP navigability", "/camera/n_sgp"
    point_shape = "square"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.border = SegmentsNode(scene, f"{self.path}/support_border", thickness=1.5, units="screen")

    def clear(self) -> None:
        super().clear()
        self.border.hide()

    def unavailable(self, result: FrameResult) -> str | None:
        return _visual_missing(result, "n_grid")

    def inputs(self, result: FrameResult) -> tuple:
        return (result.n_grid, result.n_support, result.config.visual.support_radius_rad, self.view.key())

    def draw(self, result: FrameResult, previous) -> None:
        grid = result.n_grid
        place_in_angle_frame(self, result)
        projection = "sphere" if self.view.projection == "reconstructed" else self.view.projection
        pos = surfaces.grid_positions(grid, projection=projection, radius=self.view.radii["n_sgp"], level="n_sgp")
        colors = _nav_scale().colors(grid.mean.ravel())
        self.border.hide()
        if result.n_support is not None:
            supported = result.n_support.supported(result.config.visual.support_radius_rad)
            colors = faded(colors, ~supported.ravel())
            ends = support_border(supported, grid.azimuth, grid.elevation).reshape(-1, 2)
            edge = surfaces.place(ends[:, 0], ends[:, 1], projection=projection, radius=self.view.radii["n_sgp"],
                                  level="n_sgp")
            self.border.set(toward_viewer(edge, projection, 0.5).reshape(-1, 2, 3), SUPPORT_BORDER_RGB)
        self.mesh = draw_grid(self, self.points, self.mesh, grid, pos, colors)

    def legend(self, result: FrameResult) -> str:
        vis = result.config.visual
        gp = result.n_gp
        note = f"M = {gp.num_inducing} of n = {gp.num_data:,}; {result.n_grid.shape[0]} x {result.n_grid.shape[1]} grid"
        swatches = None
        if result.n_support is not None:
            unsupported = int((~result.n_support.supported(vis.support_radius_rad)).sum())
            note += (f"; faded: {unsupported} of {result.n_grid.mean.size} cells without camera data within "
                     f"{vis.support_radius_rad:g} rad (the N-SGP's extrapolation)")
            pale = faded(np.array([NAVIGABLE_RGB], np.uint8), np.array([True]))[0]
            swatches = {"faded: no camera data": tuple(int(v) for v in pale),
                        "dark line: the border of those cells": SUPPORT_BORDER_RGB}
        return legend_html(f"{self.title}: N-SGP mean", _nav_scale(), marks={"Omega_v_th": vis.nav_threshold},
                           swatches=swatches, note=note)


class DSgpCloud(PointsLayer):
    """The D-SGP's predicted cloud on the visual grid, grey by variance (dark = certain, used for V-LNPs)."""

    key, title, path = "d_sgp", "D-SGP depth cloud", "/camera/d_sgp"
    default_visible = False

    def unavailable(self, result: FrameResult) -> str | None:
        missing = _visual_missing(result, "d_grid")
        if missing and result.frame.has_camera:
            return "V-Nav or d_sgp_always only"
        return missing

    def inputs(self, result: FrameResult) -> tuple:
        return (result.d_grid, self.view.point_size)

    def draw(self, result: FrameResult, previous) -> None:
        grid, vis = result.d_grid, result.config.visual
        rng = np.clip(vis.rho_v_m - grid.mean, 0.0, vis.cloud_r_max_m).ravel()
        points = grid.points()
        pos = surfaces.place(points[:, 0], points[:, 1], projection="reconstructed", radius=0.0, level="n_sgp",
                             rng=rng)
        self.points.set(pos, _depth_scale(grid.var, vis.d_var_threshold).colors(grid.var.ravel()),
                        point_size=self.view.point_size * 1.2)

    def legend(self, result: FrameResult) -> str:
        vis = result.config.visual
        return legend_html(f"{self.title}: variance", _depth_scale(result.d_grid.var, vis.d_var_threshold),
                           marks={"V_d_th": vis.d_var_threshold}, note="certain where var < V_d_th")


def _depth_scale(var: np.ndarray, threshold: float) -> Scale:
    return fitted_scale("gray", var, low=0.0, high=max(float(np.nanmax(var)), threshold * 2), low_text="certain")


STATUS_SHAPES = {"navigable": "sphere", "non-navigable": "cube", "outside-fov": "octahedron"}


class _LnpStatusLayer(Layer):
    """LNPs split by status (navigable / non-navigable / outside FoV) into three batches of marker shapes."""

    attr = "vg_lnps"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.batches = {status: Markers(scene, f"{self.path}/{status}", shape=shape, size=0.34)
                        for status, shape in STATUS_SHAPES.items()}

    def unavailable(self, result: FrameResult) -> str | None:
        return _visual_missing(result, self.attr)

    def inputs(self, result: FrameResult) -> tuple:
        return (getattr(result, self.attr),)

    def draw(self, result: FrameResult, previous) -> None:
        lnps = getattr(result, self.attr)
        status = lnps.status
        same = previous is not None and np.array_equal(previous[0].xyz_lidar, lnps.xyz_lidar) and \
            np.array_equal(previous[0].status, status)
        scale = cost_scale()
        for name, batch in self.batches.items():
            pick = status == name
            colors = scale.colors(lnps.cost[pick])
            if same:
                batch.recolor(colors)              # only the costs changed: colours only
            else:
                batch.set(lnps.xyz_lidar[pick], colors)

    def clear(self) -> None:
        for batch in self.batches.values():
            batch.hide()

    def legend(self, result: FrameResult) -> str:
        lnps = getattr(result, self.attr)
        counts = {name: int((lnps.status == name).sum()) for name in STATUS_SHAPES}
        k_nav = result.config.planner.k_nav
        return legend_html(f"{self.title}: {len(lnps)} LNPs", cost_scale(), swatches={
            f"sphere: navigable ({counts['navigable']})": NAVIGABLE_RGB,
            f"cube: non-navigable ({counts['non-navigable']})": NON_NAVIGABLE_RGB,
            f"octahedron: outside FoV ({counts['outside-fov']})": OUTSIDE_FOV_RGB},
            note=self.rule(k_nav))


class VgLnps(_LnpStatusLayer):
    """VG-LNPs: the G-LNPs judged by the N-SGP, coloured by C_vg, shape by status."""

    key, title, path = "vg_lnps", "VG-LNPs (C_vg)", "/lnp/vg"
    attr = "vg_lnps"

    def rule(self, k_nav: float) -> str:
        """The legend's cost rule, with this k_nav's numbers."""
        return c_vg_rule(k_nav)


class VLnps(_LnpStatusLayer):
    """V-LNPs (V-Nav): candidates from the D-SGP inside the FoV, coloured by C_v; no geometric check."""

    key, title, path = "v_lnps", "V-LNPs (C_v)", "/lnp/v"
    default_visible = False
    attr = "v_lnps"

    def rule(self, k_nav: float) -> str:
        """The legend's cost rule (k_nav plays no part in C_v)."""
        return f"C_v = C_g if navigable, else 1 (k_nav {k_nav:.2f} unused)"

    def unavailable(self, result: FrameResult) -> str | None:
        missing = _visual_missing(result, "v_lnps")
        return "computed in V-Nav only" if missing and result.frame.has_camera else missing


class CameraView(Layer):
    """The camera's frustum at its mount, with the RGB image on it."""

    key, title, path = "camera_view", "Camera frustum and image", "/camera/view"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.frustum = None

    def unavailable(self, result: FrameResult) -> str | None:
        return None if result.frame.has_camera else NO_CAMERA

    def inputs(self, result: FrameResult) -> tuple:
        return (result.frame,)

    def draw(self, result: FrameResult, previous) -> None:
        frame = result.frame
        height, width = frame.image_size
        fy = frame.intrinsics[1, 1] if frame.intrinsics is not None else height
        fov = 2.0 * np.arctan2(height / 2.0, fy)
        T = frame.T_lidar_camera
        image = frame.rgb[::2, ::2] if frame.rgb is not None else None
        self.frustum = self.scene.add_camera_frustum(
            f"{self.path}/frustum", fov=float(fov), aspect=width / height, scale=0.6, image=image, format="jpeg",
            jpeg_quality=80, wxyz=vtf.SO3.from_matrix(T[:3, :3]).wxyz, position=T[:3, 3], color=(40, 40, 40),
            thickness=0.01)

    def clear(self) -> None:
        if self.frustum is not None:
            self.frustum.visible = False

    def legend(self, result: FrameResult) -> str:
        fov = result.config.visual.fov_half_azimuth_rad
        return legend_html(self.title, note=f"LNPs with |a| < {fov:.2f} rad are judged by the camera")
