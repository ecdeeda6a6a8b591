"""Triangle meshes of the world for open3d ray casting: the terrain grid and the trunk cylinders."""

from __future__ import annotations

from dataclasses import dataclass
from functools import singledispatch

import numpy as np
import open3d as o3d

from .world import World


@dataclass(frozen=True)
class Mesh:
    """An indexed triangle mesh: vertices (V, 3) float32 m, triangles (T, 3) uint32 (as open3d takes them)."""

    vertices: np.ndarray
    triangles: np.ndarray


def _block_levels(world: World, x0: float, y0: float, block_m: float, nb: tuple[int, int], max_level: int,
                  slope_tol_deg: float, height_tol_m: float) -> np.ndarray:
    """Per block, the coarsest level L (2^L cells a side) whose triangles meet both tolerances."""
    levels = np.full(nb, max_level, dtype=int)                    # [nby, nbx]
    pending = np.argwhere(np.ones(nb, dtype=bool))                # (block row, block col)
    for level in range(max_level):
        n = 2 ** level
        t = np.linspace(0.0, block_m, n + 1)
        gx = x0 + pending[:, 1, None, None] * block_m + t[None, None, :]   # [P, n+1, n+1]
        gy = y0 + pending[:, 0, None, None] * block_m + t[None, :, None]
        gx, gy = np.broadcast_arrays(gx, gy)
        z = world.height(gx, gy)
        truth = world.slope_deg(gx, gy)
        h = block_m / n
        za, zb, zc, zd = z[:, :-1, :-1], z[:, :-1, 1:], z[:, 1:, :-1], z[:, 1:, 1:]
        s1 = np.degrees(np.arctan(np.hypot(zb - za, zd - zb) / h))   # triangle (a, b, d)
        s2 = np.degrees(np.arctan(np.hypot(zd - zc, zc - za) / h))   # triangle (a, d, c)
        ta, tb, tc, td = truth[:, :-1, :-1], truth[:, :-1, 1:], truth[:, 1:, :-1], truth[:, 1:, 1:]
        slope_err = np.maximum(np.abs(np.stack([s1 - ta, s1 - tb, s1 - td])).max(0),
                               np.abs(np.stack([s2 - ta, s2 - td, s2 - tc])).max(0))
        mid = world.height(gx[:, :-1, :-1] + h / 2, gy[:, :-1, :-1] + h / 2)
        height_err = np.abs((za + zd) / 2 - mid)                  # the cells' shared diagonal at its middle
        ok = (slope_err.max((1, 2)) <= slope_tol_deg) & (height_err.max((1, 2)) <= height_tol_m)
        levels[pending[ok, 0], pending[ok, 1]] = level
        pending = pending[~ok]
        if len(pending) == 0:
            break
    while True:                                                   # 2:1 balance across shared edges
        padded = np.pad(levels, 1, constant_values=0)
        neighbours = np.max([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]], axis=0)
        balanced = np.maximum(levels, neighbours - 1)
        if np.array_equal(balanced, levels):
            return levels
        levels = balanced


def terrain_mesh(world: World, *, max_cell_m: float, min_cell_m: float, slope_tol_deg: float,
                 height_tol_m: float = 0.005) -> Mesh:
    """The terrain as a crack-free adaptive grid of vertices on the height formula.

    The map is cut into square blocks of about max_cell_m; each block is split into 2^L x 2^L cells (two
    triangles each), L the smallest level at which every triangle's slope is within slope_tol_deg of the
    formula's at its corners and the cell diagonals within height_tol_m of the formula, down to the finest
    power-of-two split no smaller than min_cell_m. Neighbouring blocks differ by at most one level; a finer
    block's vertices on an edge it shares with a coarser one lie on the coarser block's edge, so the surface
    has no gaps. With max_cell_m == min_cell_m the mesh is a regular grid. (Where the plateau clip makes the
    formula's slope jump, cells stop at the finest level.)
    """
    x0, x1, y0, y1 = world.bounds
    nbx = max(1, int(np.ceil((x1 - x0) / max_cell_m - 1e-9)))
    block_m = (x1 - x0) / nbx
    nby = max(1, int(np.ceil((y1 - y0) / block_m - 1e-9)))
    max_level = max(0, int(np.floor(np.log2(block_m / min_cell_m) + 1e-9)))
    levels = _block_levels(world, x0, y0, block_m, (nby, nbx), max_level, slope_tol_deg, height_tol_m)
    fine = 2 ** max_level                                         # lattice steps per block at the finest level
    step = block_m / fine
    vertices, triangles, count = [], [], 0
    for level in np.unique(levels):
        n = 2 ** int(level)
        blocks = np.argwhere(levels == level)                     # [P, 2]
        k = np.arange(n + 1) * (fine // n)
        # Global lattice indices, so that shared edges have bitwise-identical coordinates in both blocks.
        ix = blocks[:, 1, None, None] * fine + k[None, None, :]
        iy = blocks[:, 0, None, None] * fine + k[None, :, None]
        ix, iy = np.broadcast_arrays(ix, iy)
        gx, gy = x0 + ix * step, y0 + iy * step
        z = world.height(gx, gy)
        for side, (rows, cols) in {"south": (0, slice(None)), "north": (-1, slice(None)),
                                   "west": (slice(None), 0), "east": (slice(None), -1)}.items():
            dr, dc = {"south": (-1, 0), "north": (1, 0), "west": (0, -1), "east": (0, 1)}[side]
            nr, nc = blocks[:, 0] + dr, blocks[:, 1] + dc
            valid = (nr >= 0) & (nr < nby) & (nc >= 0) & (nc < nbx)
            coarser = np.zeros(len(blocks), dtype=bool)
            coarser[valid] = levels[nr[valid], nc[valid]] < level
            if not coarser.any():
                continue
            edge = z[coarser][:, rows, cols]                      # [Q, n+1]; the coarser side has every 2nd
            edge[:, 1::2] = (edge[:, 0:-1:2] + edge[:, 2::2]) / 2  # snap odd vertices onto its edges
            block_z = z[coarser]
            block_z[:, rows, cols] = edge
            z[coarser] = block_z
        index = count + np.arange(len(blocks) * (n + 1) ** 2).reshape(len(blocks), n + 1, n + 1)
        a, b = index[:, :-1, :-1].ravel(), index[:, :-1, 1:].ravel()
        c, d = index[:, 1:, :-1].ravel(), index[:, 1:, 1:].ravel()
        triangles.append(np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]))  # counter-clockwise
        vertices.append(np.stack([gx, gy, z], axis=-1).reshape(-1, 3))
        count += len(vertices[-1])
    return Mesh(np.concatenate(vertices).astype(np.float32), np.concatenate(triangles).astype(np.uint32))


def apron_mesh(terrain: Mesh, bounds: tuple[float, float, float, float], reach_m: float = 500.0) -> Mesh:
    """Ground beyond the map: strips from the terrain's boundary vertices out to z = 0 at reach_m.

    Without it, rays past the map's edge would see no ground (sky below the horizon, missing returns).
    The strips use the terrain's own boundary vertices, so they join it without gaps.
    """
    x0, x1, y0, y1 = bounds
    v = terrain.vertices.astype(np.float64)
    vertices, triangles, count = [], [], 0
    sides = ((v[:, 1] == y0, 0, (0.0, -reach_m)), (v[:, 0] == x1, 1, (reach_m, 0.0)),
             (v[:, 1] == y1, 0, (0.0, reach_m)), (v[:, 0] == x0, 1, (-reach_m, 0.0)))
    for on_side, along, (ox, oy) in sides:
        edge = np.unique(v[on_side], axis=0)
        edge = edge[np.argsort(edge[:, along])]
        if along == 0:                                    # extend the sides' ends to cover the corners
            far_ends = (edge[0, 0] - reach_m, edge[-1, 0] + reach_m)
        else:
            far_ends = (edge[0, 1] - reach_m, edge[-1, 1] + reach_m)
        far = edge.copy()
        far[:, 0] += ox
        far[:, 1] += oy
        far[:, 2] = 0.0
        far[0, along], far[-1, along] = far_ends
        n = len(edge)
        i = np.arange(n - 1)
        quads = np.concatenate([np.stack([i, i + 1, n + i + 1], 1), np.stack([i, n + i + 1, n + i], 1)])
        # Keep the triangles' normals up whatever the side's direction.
        a, b, c = (np.concatenate([edge, far])[quads[:, k]] for k in range(3))
        flip = np.cross(b - a, c - a)[:, 2] < 0
        quads[flip] = quads[flip][:, ::-1]
        vertices.append(np.concatenate([edge, far]))
        triangles.append(quads + count)
        count += 2 * n
    return Mesh(np.concatenate(vertices).astype(np.float32), np.concatenate(triangles).astype(np.uint32))


def trunk_mesh(world: World, segments: int = 16, embed_m: float = 0.5) -> Mesh:
    """Every trunk as a closed cylinder (its radius) from embed_m below its base to its top (m)."""
    if len(world.trunk_centers) == 0:
        return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32))
    angle = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=-1)                              # [S, 2]
    vertices, triangles = [], []
    for (cx, cy), base, radius, height in zip(world.trunk_centers, world.trunk_base_z, world.trunk_radii,
                                              world.trunk_heights, strict=True):
        ring = unit * radius
        z0, z1 = base - embed_m, base + height
        offset = sum(len(v) for v in vertices)
        bottom = np.column_stack([ring + (cx, cy), np.full(segments, z0)])
        top = np.column_stack([ring + (cx, cy), np.full(segments, z1)])
        caps = np.array([[cx, cy, z0], [cx, cy, z1]])
        vertices.append(np.concatenate([bottom, top, caps]))
        i = np.arange(segments)
        j = (i + 1) % segments
        side = np.concatenate([np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)])
        cap_bottom = np.stack([np.full(segments, 2 * segments), j, i], 1)
        cap_top = np.stack([np.full(segments, 2 * segments + 1), i + segments, j + segments], 1)
        triangles.append(np.concatenate([side, cap_bottom, cap_top]) + offset)
    return Mesh(np.concatenate(vertices).astype(np.float32), np.concatenate(triangles).astype(np.uint32))


@dataclass
class WorldScene:
    """One open3d RaycastingScene holding the terrain and the trunks, with their geometry ids."""

    scene: o3d.t.geometry.RaycastingScene
    terrain_id: int
    trunk_id: int | None
    triangles: int

    def cast(self, rays: np.ndarray, nthreads: int = 0) -> dict[str, np.ndarray]:
        """Cast (..., 6) rays [origin, direction] (float32); t_hit in units of the direction's length."""
        rays = np.ascontiguousarray(rays, dtype=np.float32)
        result = self.scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=nthreads)   # shared, not copied
        return {key: value.numpy() for key, value in result.items()}


@singledispatch
def scene_meshes(world: World, **terrain: float) -> tuple[Mesh, Mesh]:
    """(ground, blocking solids) of a world for ray casting: its terrain mesh (`terrain_mesh`'s options) and its
    trunks; a kind of World with meshes of its own registers them (core/sim/gazebo)."""
    return terrain_mesh(world, **terrain), trunk_mesh(world)


@singledispatch
def obstacle_mesh(world: World) -> Mesh:
    """The world's blocking solids as one mesh (m), for drawing: its trunks' cylinders; a kind of World with
    solids of its own registers them (core/sim/gazebo: boxes, barrels, meshes as imported)."""
    return trunk_mesh(world)


def build_scene(world: World, *, max_cell_m: float, min_cell_m: float, slope_tol_deg: float,
                nthreads: int = 0) -> WorldScene:
    """The ray-casting scene of the world: adaptive terrain mesh (see `terrain_mesh`) with its apron, trunks."""
    scene = o3d.t.geometry.RaycastingScene(nthreads=nthreads)
    terrain, trunks = scene_meshes(world, max_cell_m=max_cell_m, min_cell_m=min_cell_m, slope_tol_deg=slope_tol_deg)
    apron = apron_mesh(terrain, world.bounds)
    ground = Mesh(np.concatenate([terrain.vertices, apron.vertices]),
                  np.concatenate([terrain.triangles, apron.triangles + len(terrain.vertices)]))
    terrain_id = scene.add_triangles(o3d.core.Tensor(ground.vertices), o3d.core.Tensor(ground.triangles))
    trunk_id = None
    if len(trunks.triangles):
        trunk_id = scene.add_triangles(o3d.core.Tensor(trunks.vertices), o3d.core.Tensor(trunks.triangles))
    return WorldScene(scene=scene, terrain_id=int(terrain_id),
                      trunk_id=None if trunk_id is None else int(trunk_id), triangles=len(terrain.triangles))
