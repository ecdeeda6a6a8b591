"""The method tour for teaching: the stages in the paper's order, one layer at a time, each with a few lines
in the paper's symbols and the current frame's numbers (how many points, LNPs, which were masked and why)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from core.config import c_vg_rule
from core.result import FrameResult, GPSummary
from core.sgp.inducing import stride_indices

NEED_VISUAL = "*Not computed for this frame: the visual side runs in VG-Nav and V-Nav on frames with a camera.*"


def ordinal(k: int) -> str:
    """1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, ..., 21st, 22nd, ..."""
    suffix = "th" if k % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def every(k: int, what: str) -> str:
    """'every azimuth column' for k = 1, 'every 3rd azimuth column' for k = 3."""
    return f"every {what}" if k == 1 else f"every {ordinal(k)} {what}"


def inducing_count(gp: GPSummary, asked: int, method: str) -> str:
    """M as the user set it and as the SGP used it, with the reason when they differ (markdown)."""
    used = gp.num_inducing
    if used == asked:
        return f"**M = {used}** inducing points"
    if used == gp.num_data and used < asked:
        return f"**M = {used}** inducing points (all n: M = {asked} was asked, more than the data has)"
    if method == "stride":
        step = stride_indices(gp.num_data, asked).step
        return (f"**M = {used}** inducing points (M = {asked} asked: the reference's even stride keeps "
                f"{every(step, 'point')} of the n, which gives {used})")
    return f"**M = {used}** inducing points (M = {asked} asked, {method} gives {used})"


@dataclass(frozen=True)
class Step:
    """One stage of the tour: its title, the layers shown, and its text for a result (markdown)."""

    title: str
    layers: tuple[str, ...]
    text: Callable[[FrameResult], str]


def _raw(r: FrameResult) -> str:
    n = r.frame.lidar_points.shape[0]
    finite = int(np.all(np.isfinite(r.frame.lidar_points), axis=1).sum())
    return (f"The LiDAR cloud **P_l** = {{(x_i, y_i, z_i)}}, in the LiDAR frame (x forward, y left, z up).\n\n"
            f"This frame: **{n:,}** points, {finite:,} finite.")


def _occupancy(r: FrameResult) -> str:
    o, g = r.occupancy, r.config.geometry
    which = "r_min < r < rho_g" if g.far_points == "free" else "r > r_min (every return, as the node)"
    seam = "points near a = +-pi are copied across the seam" if g.seam_margin_rad > 0 else \
        "nothing is copied across a = +-pi"
    return (f"Each point with {which} becomes (a_i, b_i) with occupancy **Omega_i = rho_g - r_i** "
            f"(rho_g = {g.rho_g_m:g} m); directions with no such point are *free space*. "
            f"{every(g.azimuth_stride, 'azimuth column').capitalize()} is kept, and {seam}.\n\n"
            f"This frame: **n_g = {o.n_kept:,}** of {o.n_raw:,} points (+{o.n_seam} seam copies).")


def _mean(r: FrameResult) -> str:
    g = r.config.geometry
    gp, k = r.g_gp, g.kernel
    return (f"The **G-SGP** (sparse variational GP, Titsias' bound) models Omega over (a, b) with the RQ kernel "
            f"k = s2 (1 + r2 / (2 alpha))^-alpha, l = ({k.lengthscale_azimuth_rad:g}, "
            f"{k.lengthscale_elevation_rad:g}) rad, s2 = {k.variance:g}, alpha = {k.alpha:g}. Its mean is the "
            f"predicted surface **S_mu_g**; the diamonds are the inducing points Z.\n\n"
            f"This frame: {inducing_count(gp, g.num_inducing, g.inducing)} for n = {gp.num_data:,}, "
            f"ELBO {gp.elbo:.1f} nats.")


def _variance(r: FrameResult) -> str:
    g = r.config.geometry
    rule = (f"V_th = var_km mean + var_kv var = {g.var_km:g} mean + {g.var_kv:g} var" if
            g.var_threshold_mode == "relative" else f"V_th = var_abs = {g.var_abs:g}")
    free = int(r.free.sum())
    return (f"The predicted variance is the **variance surface S_sigma_g**: low where there are returns "
            f"(occupied, dark), high where there are none (free, white). {rule} over the threshold grid; the "
            f"orange points are the iso-level var = V_th.\n\n"
            f"This frame: **V_th = {r.v_th:.4f}**; {free} of {r.free.size} LNP-grid cells are free.")


def _g_lnps(r: FrameResult) -> str:
    g = r.config.geometry
    columns = r.lnp_grid.azimuth.size
    k = len(r.g_lnps)
    return (f"Per azimuth, the **G-LNP** is the lowest free cell with only free cells above and an occupied cell "
            f"below, if its elevation lies in [b_min_s, b_max_s] = [{g.b_min_s_rad:g}, {g.b_max_s_rad:g}] rad. "
            f"A direction without one holds a wall, a slope steeper than the robot can climb, or a drop.\n\n"
            f"This frame: **{k}** G-LNPs of {columns} directions; **{columns - k}** masked. Colour = C_g.")


def _nav(r: FrameResult) -> str:
    if r.nav_values is None or r.camera is None:
        return NEED_VISUAL
    classes = ", ".join(r.config.visual.segmenter.navigable_classes) or "none"
    share = float((r.nav_values > 127).mean()) if r.nav_values.size else 0.0
    return (f"The segmentation becomes the **navigability image I_nav** (255 for the navigable classes: "
            f"{classes}; 0 otherwise), carried by the camera cloud into the LiDAR frame: the navigability cloud "
            f"**P_v**.\n\nThis frame: **{r.camera.points.shape[0]:,}** points of {r.camera.n_valid:,} valid, "
            f"{100 * share:.0f} % navigable.")


def _n_sgp(r: FrameResult) -> str:
    if r.n_grid is None:
        return NEED_VISUAL
    vis = r.config.visual
    navigable = int((r.n_grid.mean > vis.nav_threshold).sum())
    return (f"The **N-SGP** regresses iota in {{0, 255}} over (a, b); a cell is navigable where its mean exceeds "
            f"Omega_v_th = {vis.nav_threshold:g}.\n\nThis frame: "
            f"{inducing_count(r.n_gp, vis.n_num_inducing, vis.n_inducing)}, "
            f"**{navigable}** of {r.n_grid.mean.size} grid cells navigable.")


def _vg(r: FrameResult) -> str:
    if r.vg_lnps is None:
        return NEED_VISUAL
    lnps, k_nav = r.vg_lnps, r.config.planner.k_nav
    counts = {s: int((lnps.status == s).sum()) for s in ("navigable", "non-navigable", "outside-fov")}
    return (f"Each G-LNP inside the camera FoV (|a| < {r.config.visual.fov_half_azimuth_rad:g} rad) is judged by "
            f"the N-SGP: **{c_vg_rule()}** (k_nav = {k_nav:g}).\n\nThis frame: {counts['navigable']} navigable "
            f"(spheres), {counts['non-navigable']} non-navigable and masked to 1 (cubes), {counts['outside-fov']} "
            f"outside the FoV (octahedra).")


def _selection(r: FrameResult) -> str:
    sel, cmd, m = r.selected, r.command, r.config.motion
    if sel is None or not sel.moves:
        return f"No LNP to go to: **stop** ({sel.reason if sel is not None else 'no selection'})."
    return (f"The LNP with the least cost wins: {sel.reason}.\n\n**a\\* = {sel.azimuth:+.3f} rad, rho\\* = "
            f"{sel.rho:.2f} m**. The paper's motion law v = k_a rho\\* - k_b |a\\*|, w = k_c a\\* (k_a = {m.k_a:g}, "
            f"k_b = {m.k_b:g}, k_c = {m.k_c:g}) gives **v = {cmd.v:.2f} m/s, w = {cmd.w:+.2f} rad/s**"
            f"{' (clipped to the limits)' if cmd.clipped else ''}; the arc shows 2 s of it.\n\n"
            "In the robot file k_a is KP and k_c is KA; the paper's k_b has no key there, and the file's KB is the "
            f"reference controller's final-heading gain, motion.k_heading = {m.k_heading:g}, which this law "
            "does not use.")


STEPS = (
    Step("1. Raw LiDAR cloud P_l", ("raw", "robot"), _raw),
    Step("2. Occupancy surface S_g", ("occupancy", "robot"), _occupancy),
    Step("3. G-SGP and S_mu_g", ("mean", "inducing", "robot"), _mean),
    Step("4. Variance S_sigma_g and V_th", ("variance", "robot"), _variance),
    Step("5. G-LNPs", ("variance", "g_lnps", "robot"), _g_lnps),
    Step("6. Navigability image and cloud", ("camera_nav", "camera_view", "robot"), _nav),
    Step("7. N-SGP", ("n_sgp", "camera_view", "robot"), _n_sgp),
    Step("8. VG costs", ("vg_lnps", "n_sgp", "robot"), _vg),
    Step("9. Selection and command", ("vg_lnps", "selection", "robot", "goal"), _selection),
)


class TourPanel:
    """Start / previous / next / end; shows one step's layers and text, restores the layers afterwards."""

    def __init__(self, gui: viser.GuiApi, *, set_visible: Callable[[str, bool], None],
                 visibility: Callable[[], dict[str, bool]], current: Callable[[], FrameResult | None]) -> None:
        self._set_visible, self._visibility, self._current = set_visible, visibility, current
        self.buttons = gui.add_button_group("Tour", ("start", "<< back", "next >>", "end"))
        self.text = gui.add_markdown("Walk through the method stage by stage, one layer at a time, with this "
                                     "frame's numbers.")
        self.step: int | None = None
        self._saved: dict[str, bool] | None = None

        @self.buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = self.buttons.value
            if choice == "start":
                self.go(0)
            elif choice == "end":
                self.end()
            elif self.step is not None:
                self.go(self.step + (1 if choice.startswith("next") else -1))

    def go(self, step: int) -> None:
        """Show step `step` (clamped to the tour)."""
        if self._saved is None:
            self._saved = self._visibility()
        self.step = max(0, min(step, len(STEPS) - 1))
        shown = set(STEPS[self.step].layers)
        for key in self._saved:
            self._set_visible(key, key in shown)
        self.show(self._current())

    def end(self) -> None:
        """Leave the tour and restore the layers shown before it."""
        if self._saved is not None:
            for key, visible in self._saved.items():
                self._set_visible(key, visible)
        self._saved, self.step = None, None
        self.text.content = "Tour ended."

    def show(self, result: FrameResult | None) -> None:
        """Refresh the current step's text for `result` (called for every new result while touring)."""
        if self.step is None or result is None:
            return
        step = STEPS[self.step]
        self.text.content = f"**{step.title}** ({self.step + 1} of {len(STEPS)})\n\n{step.text(result)}"
