"""Many small markers (LNPs, inducing points) as one batched mesh each, updated in place.

A batch keeps a fixed capacity (e.g. the LNP grid's azimuth count) so that a changing number of LNPs never
changes the node's array sizes: unused instances get scale 0. Only colours are re-sent when only costs change.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh
import viser

_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0], np.float32)


@lru_cache(maxsize=8)
def marker_mesh(shape: str, size: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a marker of about `size` m across: sphere, cube, octahedron or diamond."""
    if shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size / 2)
    elif shape == "cube":
        mesh = trimesh.creation.box(extents=(0.8 * size,) * 3)
    elif shape == "octahedron":
        r = size / 2
        vertices = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0], [0, 0, r], [0, 0, -r]], float)
        faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
        mesh = trimesh.Trimesh(vertices, faces)
    elif shape == "ring":
        mesh = trimesh.creation.annulus(r_min=size * 0.42, r_max=size / 2, height=size * 0.08)
    else:
        raise ValueError(f"unknown marker shape {shape!r}")
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)


class Markers:
    """A batched mesh of up to `capacity` markers under `name`."""

    def __init__(self, scene: viser.SceneApi, name: str, *, shape: str = "sphere", size: float = 0.3,
                 opacity: float | None = None) -> None:
        self.scene, self.name, self.shape, self.size, self.opacity = scene, name, shape, size, opacity
        self.handle: viser.BatchedMeshHandle | None = None
        self.capacity = 0
        self.positions = np.zeros((0, 3), np.float32)     # the markers shown now (world of the parent), m
        self._click = None

    def on_click(self, callback) -> None:
        """Call `callback(event)` when any marker of this batch is clicked (viser pointer event)."""
        self._click = callback
        if self.handle is not None:
            self.handle.on_click(callback)

    def _ensure(self, capacity: int) -> viser.BatchedMeshHandle:
        if self.handle is not None and capacity <= self.capacity:
            return self.handle
        self.capacity = max(capacity, 1, 2 * self.capacity)
        vertices, faces = marker_mesh(self.shape, self.size)
        zeros = np.zeros((self.capacity, 3), np.float32)
        self.handle = self.scene.add_batched_meshes_simple(
            self.name, vertices, faces, batched_wxyzs=np.tile(_IDENTITY, (self.capacity, 1)),
            batched_positions=zeros, batched_scales=np.zeros(self.capacity, np.float32),
            batched_colors=np.zeros((self.capacity, 3), np.uint8), opacity=self.opacity, lod="off",
            cast_shadow=False, receive_shadow=False)
        if self._click is not None:
            self.handle.on_click(self._click)
        return self.handle

    def set(self, positions: np.ndarray, colors: np.ndarray, scales: np.ndarray | float = 1.0) -> None:
        """Show len(positions) markers at (k, 3) m with (k, 3) uint8 colours; the rest of the batch hidden."""
        positions = np.asarray(positions, np.float32).reshape(-1, 3)
        k = positions.shape[0]
        handle = self._ensure(k)
        full_pos = np.zeros((self.capacity, 3), np.float32)
        full_pos[:k] = positions
        full_scale = np.zeros(self.capacity, np.float32)
        full_scale[:k] = scales
        handle.batched_positions = full_pos
        handle.batched_scales = full_scale
        self.recolor(colors)
        self.positions = positions

    def recolor(self, colors: np.ndarray) -> None:
        """Change only the colours of the markers shown (same count as the last `set`)."""
        if self.handle is None:
            return
        colors = np.asarray(colors, np.uint8).reshape(-1, 3)
        full = np.zeros((self.capacity, 3), np.uint8)
        full[:colors.shape[0]] = colors
        self.handle.batched_colors = full

    def hide(self) -> None:
        """Show no marker (scales 0)."""
        if self.handle is not None and self.positions.shape[0]:
            self.handle.batched_scales = np.zeros(self.capacity, np.float32)
            self.positions = np.zeros((0, 3), np.float32)
