"""Colour scales of the scene layers and their legends (HTML colour bars for the GUI).

Each scale maps a value range to RGB through a 256-entry lookup table taken from matplotlib once. The paper's
figures use red-green for costs (green = low cost), warm colours for low occupancy and grey to white for
variance (white = uncertain = free); the same conventions are used here.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

NAVIGABLE_RGB = (46, 160, 67)
NON_NAVIGABLE_RGB = (200, 40, 40)
OUTSIDE_FOV_RGB = (70, 110, 220)
SELECTED_RGB = (255, 0, 220)
THRESHOLD_RGB = (255, 140, 0)
LIDAR_RGB = (235, 200, 30)       # the paper draws the raw cloud in yellow


# The paper's red-green cost scale, kept saturated through the middle (matplotlib's RdYlGn turns pale there,
# which makes mid costs read as white).
CUSTOM = {"cost": ((0.0, (0, 160, 60)), (0.5, (235, 200, 0)), (1.0, (200, 20, 30)))}


@lru_cache(maxsize=16)
def _lut(name: str) -> np.ndarray:
    if name in CUSTOM:
        stops = CUSTOM[name]
        t = np.linspace(0.0, 1.0, 256)
        at = [s for s, _ in stops]
        return np.stack([np.interp(t, at, [c[i] for _, c in stops]) for i in range(3)], axis=1).round().astype(
            np.uint8)
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).round().astype(np.uint8)


@dataclass(frozen=True)
class Scale:
    """A colour scale: matplotlib colormap name, value range, unit, and what the ends mean."""

    cmap: str
    low: float
    high: float
    unit: str = ""
    low_text: str = ""
    high_text: str = ""

    def colors(self, values: np.ndarray) -> np.ndarray:
        """(n, 3) uint8 colours of `values`; NaN takes the low end."""
        span = self.high - self.low
        t = (np.asarray(values, np.float64) - self.low) / (span if span > 0 else 1.0)
        index = np.clip(np.nan_to_num(t, nan=0.0) * 255.0, 0, 255).astype(np.intp)
        return _lut(self.cmap)[index]

    def css_gradient(self, stops: int = 9) -> str:
        """A CSS linear-gradient of the scale, low on the left."""
        lut = _lut(self.cmap)
        parts = [f"rgb({r},{g},{b})" for r, g, b in lut[np.linspace(0, 255, stops).astype(int)]]
        return f"linear-gradient(to right, {', '.join(parts)})"


def fitted_scale(cmap: str, values: np.ndarray, *, unit: str = "", low_text: str = "", high_text: str = "",
                 low: float | None = None, high: float | None = None) -> Scale:
    """A scale over the finite range of `values` (or the given ends)."""
    finite = np.asarray(values, np.float64)
    finite = finite[np.isfinite(finite)]
    lo = float(finite.min()) if low is None and finite.size else (0.0 if low is None else low)
    hi = float(finite.max()) if high is None and finite.size else (1.0 if high is None else high)
    return Scale(cmap, lo, hi if hi > lo else lo + 1e-9, unit, low_text, high_text)


def _number(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.2e}"


def legend_html(title: str, scale: Scale | None = None, *, marks: dict[str, float] | None = None,
                swatches: dict[str, tuple[int, int, int]] | None = None, note: str = "") -> str:
    """A compact legend: title, colour bar with its ends (and marked values such as V_th), or swatches."""
    out = [f'<div style="font-size:0.75em;line-height:1.25;margin:0 0 0.35em 0.2em">'
           f'<b>{html.escape(title)}</b>']
    if scale is not None:
        unit = f" {html.escape(scale.unit)}" if scale.unit else ""
        ticks = ""
        span = scale.high - scale.low
        for label, value in (marks or {}).items():
            if span > 0 and scale.low <= value <= scale.high:
                left = 100.0 * (value - scale.low) / span
                ticks += (f'<div style="position:absolute;left:{left:.1f}%;top:-2px;height:14px;'
                          f'border-left:2px solid rgb{THRESHOLD_RGB}" title="{html.escape(label)}"></div>')
        out.append(f'<div style="position:relative;height:10px;border-radius:2px;margin:2px 0;'
                   f'background:{scale.css_gradient()}">{ticks}</div>')
        low_text = f" {html.escape(scale.low_text)}" if scale.low_text else ""
        high_text = f" {html.escape(scale.high_text)}" if scale.high_text else ""
        out.append(f'<div style="display:flex;justify-content:space-between"><span>{_number(scale.low)}{unit}'
                   f'{low_text}</span><span>{_number(scale.high)}{unit}{high_text}</span></div>')
        for label, value in (marks or {}).items():
            out.append(f'<div><span style="color:rgb{THRESHOLD_RGB}">&#9646;</span> {html.escape(label)} = '
                       f'{_number(value)}{unit}</div>')
    if swatches:
        out.append("<div>" + " ".join(f'<span style="white-space:nowrap;margin-right:0.6em"><span style="color:rgb'
                                      f'{rgb}">&#9679;</span> {html.escape(label)}</span>'
                                      for label, rgb in swatches.items()) + "</div>")
    if note:
        out.append(f'<div style="color:#777">{html.escape(note)}</div>')
    out.append("</div>")
    return "".join(out)
