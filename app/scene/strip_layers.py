"""Each in-FoV VG-LNP's strip drawn: its outline on the N-SGP sheet and, in a chart above the sheet, its navigable
and camera-supported row counts against the strip test's threshold; the selected and the clicked LNP's strip are
marked and labelled with their counts. The counts (`strip_counts`) also feed the LNP inspector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.grids import GridPrediction
from core.result import FrameResult

from . import surfaces
from .colors import NAVIGABLE_RGB, NON_NAVIGABLE_RGB, SELECTED_RGB, legend_html
from .layer import Layer, SegmentsNode, polyline
from .visual_layers import place_in_angle_frame, toward_viewer

PASS_RGB, FAIL_RGB = (0, 130, 40), (190, 0, 0)   # the strip score's bar: above or not above the threshold
SUPPORTED_RGB = (20, 50, 200)           # the strip's rows with camera data
SUPPORTED_NAV_RGB = (0, 100, 110)       # of those, the navigable ones
THRESHOLD_TICK_RGB = (20, 20, 20)
PICKED_RGB = (0, 200, 230)              # the clicked LNP (as the scene's pick highlight)


@dataclass(frozen=True)
class StripCounts:
    """One VG-LNP's strip: its N-SGP grid columns and the mean row counts the strip test and the support give."""

    columns: np.ndarray        # (c,) column indices into the N-SGP grid
    navigable_rows: float      # the strip score (mean navigable rows per column)
    supported_rows: float      # rows with camera data (visual.support_radius_rad)
    supported_nav_rows: float  # of those, navigable
    threshold: float           # visual.nav_rows_threshold
    rows: int                  # rows of the grid
    navigable: bool

    def text(self) -> str:
        """'nav 19.0 > 16.5 of 38, data 12.0 (nav 4.0)'."""
        rel = ">" if self.navigable_rows > self.threshold else "<="
        return (f"nav {self.navigable_rows:.1f} {rel} {self.threshold:g} of {self.rows}, data "
                f"{self.supported_rows:.1f} (nav {self.supported_nav_rows:.1f})")


def strip_counts(result: FrameResult, index: int) -> StripCounts | None:
    """The strip of VG-LNP `index` of the result (LNPSet.strip_columns), None when it has none (outside the FoV,
    the point test, a strip past the grid's last column, no camera)."""
    lnps = result.vg_lnps
    if lnps is None or result.n_grid is None or lnps.strip_columns.shape[0] <= index or \
            lnps.supported_rows.size <= index:
        return None
    first, stop = (int(v) for v in lnps.strip_columns[index])
    if stop <= first:
        return None
    vis = result.config.visual
    return StripCounts(np.arange(first, stop), float(lnps.nav_score[index]), float(lnps.supported_rows[index]),
                       float(lnps.supported_nav_rows[index]), vis.nav_rows_threshold, result.n_grid.shape[0],
                       bool(lnps.navigable[index]))


CHART_GAP_ROWS = 1.5        # the counts chart starts this many grid rows above the sheet's top edge
CHART_SCALE = 0.5           # one counted row is drawn this many grid rows tall in the chart


class LnpStrips(Layer):
    """Each in-FoV VG-LNP's strip (LNPSet.strip_columns): its outline on the N-SGP sheet (green navigable, red
    not) and, in a chart just above the sheet, three bars (navigable rows, rows with camera data, the navigable rows
    among those) against the threshold line; the selected and the clicked LNP's strip carry their counts as a
    label."""

    key, title, path = "lnp_strips", "LNP strips: navigable / supported rows", "/camera/strips"

    def __init__(self, scene, view) -> None:
        super().__init__(scene, view)
        self.outlines = SegmentsNode(scene, f"{self.path}/outlines", thickness=2.0, units="screen")
        self.bars = SegmentsNode(scene, f"{self.path}/bars", thickness=5.0, units="screen")
        self.labels = {role: scene.add_label(f"{self.path}/{role}_label", "", visible=False, font_screen_scale=0.9,
                                             anchor="bottom-center") for role in ("selected", "clicked")}

    def unavailable(self, result: FrameResult) -> str | None:
        if not result.frame.has_camera:
            return "unavailable: this frame has no camera"
        if result.vg_lnps is None or result.n_support is None:
            return f"not computed in {result.mode_used}-Nav (choose VG)"
        if result.config.visual.lnp_navigability != "strip":
            return "the point test has no strips"
        return None

    def inputs(self, result: FrameResult) -> tuple:
        sel, lnps = result.selected, result.vg_lnps
        judged = b"".join(a.tobytes() for a in (lnps.azimuth, lnps.in_fov, lnps.navigable, lnps.nav_score,
                                                lnps.strip_columns, lnps.supported_rows, lnps.supported_nav_rows))
        # by value: the planner's recosting makes a new LNP set on every cost change, with the same counts
        return (judged, result.n_grid, result.config.visual.nav_rows_threshold, self.view.key(), self.view.picked,
                None if sel is None else (sel.kind, sel.index))

    def draw(self, result: FrameResult, previous) -> None:
        grid = result.n_grid
        judged = [(int(i), strip_counts(result, int(i))) for i in np.flatnonzero(result.vg_lnps.in_fov)]
        judged = [(i, counts) for i, counts in judged if counts is not None]
        strips = [counts for _, counts in judged]
        if not strips:
            self.clear()
            return
        place_in_angle_frame(self, result)            # where the N-SGP sheet is drawn
        frame = _Frame(grid, result.config.visual.nav_rows_threshold)
        outlines, bars = [], []
        marked = {self._selected_index(result): SELECTED_RGB, **({self.view.picked[1]: PICKED_RGB} if
                                                                 self._picked_vg() else {})}
        for index, counts in judged:
            edge = NAVIGABLE_RGB if counts.navigable else NON_NAVIGABLE_RGB
            a0, a1 = frame.columns(counts.columns)
            outlines.append((self._rectangle(a0, a1, frame.b0, frame.b1), edge))
            if index in marked:       # the selected (magenta) or clicked (cyan) strip: its outline up to its bars
                outlines.append((self._rectangle(a0, a1, frame.b0, frame.chart_at(frame.rows), 2.5), marked[index]))
            width = a1 - a0
            # bars 1, 2, 3 left to right as seen from behind the sensor (azimuth grows to the left)
            for at, rows, color in ((0.75, counts.navigable_rows, PASS_RGB if counts.navigable else FAIL_RGB),
                                    (0.5, counts.supported_rows, SUPPORTED_RGB),
                                    (0.25, counts.supported_nav_rows, SUPPORTED_NAV_RGB)):
                top = frame.chart_at(rows)
                elevations = np.linspace(frame.chart_base, top, max(2, int(np.ceil(rows / 4)) + 1))
                bars.append((self._line(np.full(elevations.size, a0 + at * width), elevations, 2.0), color))
        lo, hi = frame.columns(np.concatenate([c.columns for c in strips]))
        tick = frame.chart_at(frame.threshold)
        bars.append((self._line(np.linspace(lo, hi, 24), np.full(24, tick), 2.0), THRESHOLD_TICK_RGB))
        for node, pieces in ((self.outlines, outlines), (self.bars, bars)):
            node.set(np.concatenate([seg for seg, _ in pieces]),
                     np.concatenate([np.tile(np.asarray(c, np.uint8), (len(seg), 1)) for seg, c in pieces]))
        self._label("selected", result, self._selected_index(result), frame)
        self._label("clicked", result, self.view.picked[1] if self._picked_vg() else None, frame)

    def _picked_vg(self) -> bool:
        return self.view.picked is not None and self.view.picked[0] == "vg_lnps"

    def _selected_index(self, result: FrameResult) -> int | None:
        sel = result.selected
        if sel is None or sel.kind != "lnp" or result.lnps is None or result.lnps.kind != "VG":
            return None
        return sel.index

    def _projection(self) -> str:
        return "sphere" if self.view.projection == "reconstructed" else self.view.projection

    def _place(self, azimuth: np.ndarray, elevation: np.ndarray, amount: float = 1.0) -> np.ndarray:
        pos = surfaces.place(np.asarray(azimuth, float), np.asarray(elevation, float), projection=self._projection(),
                             radius=self.view.radii.get("n_sgp", 8.0), level="n_sgp")
        return toward_viewer(pos, self._projection(), amount)

    def _line(self, azimuth: np.ndarray, elevation: np.ndarray, amount: float = 1.0) -> np.ndarray:
        return polyline(self._place(azimuth, elevation, amount))

    def _rectangle(self, a0: float, a1: float, b0: float, b1: float, amount: float = 1.0) -> np.ndarray:
        t = np.linspace(0.0, 1.0, 9)
        a = np.concatenate([a0 + (a1 - a0) * t, np.full(9, a1), a1 - (a1 - a0) * t, np.full(9, a0)])
        b = np.concatenate([np.full(9, b0), b0 + (b1 - b0) * t, np.full(9, b1), b1 - (b1 - b0) * t])
        return self._line(a, b, amount)

    def _label(self, role: str, result: FrameResult, index: int | None, frame: _Frame) -> None:
        label = self.labels[role]
        counts = None if index is None else strip_counts(result, index)
        if counts is None:
            label.visible = False
            return
        a0, a1 = frame.columns(counts.columns)
        top = frame.chart_at(frame.rows) + (frame.db if role == "selected" else 4 * frame.db)
        label.position = self._place(np.array([(a0 + a1) / 2]), np.array([top]))[0]
        label.text = f"{role} VG-LNP {index}: {counts.text()}"
        label.visible = True

    def clear(self) -> None:
        self.outlines.hide()
        self.bars.hide()
        for label in self.labels.values():
            label.visible = False

    def legend(self, result: FrameResult) -> str:
        vis = result.config.visual
        return legend_html(self.title, swatches={
            "outline: navigable strip": NAVIGABLE_RGB, "outline: non-navigable strip": NON_NAVIGABLE_RGB,
            "selected LNP's strip": SELECTED_RGB, "clicked LNP's strip": PICKED_RGB,
            "bar 1: navigable rows (the score)": PASS_RGB, "bar 2: rows with camera data": SUPPORTED_RGB,
            "bar 3: navigable rows with camera data": SUPPORTED_NAV_RGB,
            f"line: threshold {vis.nav_rows_threshold:g} rows": THRESHOLD_TICK_RGB},
            note=f"the chart stands above the N-SGP sheet, over each strip's columns, its full height = the grid's "
                 f"{result.n_grid.shape[0]} rows; camera data: a camera point within {vis.support_radius_rad:g} rad")


@dataclass(frozen=True)
class _Frame:
    """Where a strip's pieces go in (a, b): the sheet's edges and the counts chart above it (rad)."""

    grid: GridPrediction
    threshold: float

    @property
    def da(self) -> float:
        a = self.grid.azimuth
        return float(a[1] - a[0]) if a.size > 1 else 0.02

    @property
    def db(self) -> float:
        b = self.grid.elevation
        return float(b[1] - b[0]) if b.size > 1 else 0.02

    @property
    def rows(self) -> int:
        return int(self.grid.elevation.size)

    @property
    def b0(self) -> float:
        return float(self.grid.elevation[0]) - self.db / 2

    @property
    def b1(self) -> float:
        return float(self.grid.elevation[-1]) + self.db / 2

    @property
    def chart_base(self) -> float:
        return self.b1 + CHART_GAP_ROWS * self.db

    def chart_at(self, rows: float) -> float:
        """Elevation (rad) of a count of `rows` in the chart."""
        return self.chart_base + CHART_SCALE * rows * self.db

    def columns(self, columns: np.ndarray) -> tuple[float, float]:
        """The outer azimuth edges (rad) of these grid columns."""
        a = self.grid.azimuth
        return float(a[columns].min()) - self.da / 2, float(a[columns].max()) + self.da / 2
