"""The images panel: RGB, label image, navigability image I_nav and the N-SGP mean, each sent when it changes."""

from __future__ import annotations

import cv2
import numpy as np
import viser

from core.result import FrameResult

from ..scene.colors import Scale

LABEL_PALETTE = np.array([[96, 170, 60], [120, 80, 45], [40, 90, 40], [200, 200, 60], [90, 90, 200],
                          [200, 90, 200], [60, 200, 200], [150, 150, 150]], np.uint8)
WIDTH_PX = 240


def _fit_width(image: np.ndarray) -> np.ndarray:
    height, width = image.shape[:2]
    if width == WIDTH_PX:
        return image
    return cv2.resize(image, (WIDTH_PX, max(1, round(height * WIDTH_PX / width))), interpolation=cv2.INTER_NEAREST)


def label_image(labels: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 colours of a label image (class id modulo the palette; unlabelled ids grey)."""
    ids = np.where(labels >= 0, labels % len(LABEL_PALETTE), len(LABEL_PALETTE) - 1)
    return LABEL_PALETTE[ids]


def n_sgp_image(mean: np.ndarray) -> np.ndarray:
    """The N-SGP mean grid as an image (top row = highest elevation, left = left, like the camera view)."""
    colors = Scale("RdYlGn", 0.0, 255.0).colors(mean[::-1, ::-1].ravel())
    return colors.reshape(*mean.shape, 3)


class ImagesPanel:
    """Four images of the visual side; a note when the frame has no camera."""

    def __init__(self, gui: viser.GuiApi) -> None:
        blank = np.zeros((60, WIDTH_PX, 3), np.uint8)
        self.note = gui.add_markdown("")
        self.rgb = gui.add_image(blank, label="RGB", format="jpeg", jpeg_quality=80)
        self.labels = gui.add_image(blank, label="labels (segmentation)", format="png")
        self.nav = gui.add_image(blank, label="navigability I_nav (white = navigable)", format="png")
        self.n_sgp = gui.add_image(blank, label="N-SGP mean (green = navigable)", format="png")
        self._shown: dict[str, object] = {}

    def _changed(self, key: str, source: object) -> bool:
        if self._shown.get(key) is source:
            return False
        self._shown[key] = source
        return True

    def show(self, result: FrameResult) -> None:
        """Send the images whose source changed."""
        frame = result.frame
        has = frame.has_camera or frame.rgb is not None
        for handle in (self.rgb, self.labels, self.nav, self.n_sgp):
            handle.visible = has
        self.note.content = "" if has else "*This frame has no camera: visual images unavailable.*"
        if not has:
            return
        if self._changed("rgb", frame) and frame.rgb is not None:
            self.rgb.image = _fit_width(frame.rgb)
            if frame.labels is not None:
                self.labels.image = _fit_width(label_image(frame.labels))
                names = ", ".join(f"{i}: {n}" for i, n in enumerate(frame.class_names))
                self.labels.label = f"labels ({names})"
        self.labels.visible = frame.labels is not None
        if result.nav_image is not None and self._changed("nav", result.nav_image):
            self.nav.image = _fit_width(np.repeat(result.nav_image.image[..., None], 3, axis=2))
        if result.n_grid is not None and self._changed("n_sgp", result.n_grid):
            self.n_sgp.image = _fit_width(n_sgp_image(result.n_grid.mean))
        self.nav.visible = result.nav_image is not None
        self.n_sgp.visible = result.n_grid is not None
