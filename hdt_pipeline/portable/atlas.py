"""Which conditions a portable package holds, and where each sits in the atlas.

The shader answers any camera (its view comes from the incoming ray) but only
the scene's lights (their directions and radiance are parameters written from
the asset). So the atlas holds every stored view direction and only the light
directions that some light's barycentric taps reach with a positive weight
somewhere on the lit surface: the light's local direction is sampled on a
barycentric lattice of every triangle, computed per sample from the
interpolated position, normal and tangent exactly as ``hdt render --angles
pixel`` and the shader compute it. The analysis's kept set is not used: the
barycentric blend the shader implements needs every (view, light) pair of its
taps, which a kept set does not hold.
"""

from __future__ import annotations

import math

import numpy as np

from ..asset import Scene
from ..lookup.conditions import Barycentric
from ..lookup.shading import shading_inputs
from ..progress import ProgressFn, report
from ..store import read_conditions

#: lattice steps per triangle edge of the light-direction sampling
LATTICE = 8
#: conditions read from the store per batch while the atlas is filled
BATCH = 256


def lattice(steps: int = LATTICE) -> np.ndarray:
    """(k, 3) float64 barycentrics of a triangle's lattice (corners included)."""
    out = [
        (i / steps, j / steps, (steps - i - j) / steps)
        for i in range(steps + 1)
        for j in range(steps + 1 - i)
    ]
    return np.asarray(out, dtype=np.float64)


def light_usage(scene: Scene, method: Barycentric, batch: int = 200_000) -> np.ndarray:
    """(n_lights,) float64: the summed tap weight of each light direction over the lit samples."""
    bary = lattice()
    per = bary.shape[0]
    faces = np.arange(scene.n_triangles)
    used = np.zeros(method.lights.vertices.shape[0] if not method.lights.single else 1)
    step = max(batch // per, 1)
    for lo in range(0, faces.size, step):
        f = np.repeat(faces[lo : lo + step], per)
        b = np.tile(bary, (min(step, faces.size - lo), 1))
        sh = shading_inputs(scene, f, b, "pixel", 1)
        lit = sh.scale[..., 0] > 0.0
        idx, w = method.lights.locate(sh.light[lit])
        np.add.at(used, idx.ravel(), np.maximum(w, 0.0).ravel())
    return used


def touched_lights(scene: Scene, method: Barycentric) -> np.ndarray:
    """Sorted light-direction indices (int64) that a lit sample's taps use with weight > 0."""
    return np.flatnonzero(light_usage(scene, method) > 0.0).astype(np.int64)


def cell_table(n_views: int, n_lights: int, lights: np.ndarray) -> np.ndarray:
    """(n_views, n_lights) int64 atlas cell of each (view, light) pair; -1 = not held.

    Cells run view-major over the held light directions: cell = view * len(lights) + k.
    """
    table = np.full((n_views, n_lights), -1, np.int64)
    k = np.arange(lights.size)
    table[:, lights] = np.arange(n_views)[:, None] * lights.size + k[None, :]
    return table


def atlas_columns(n_cells: int, height: int, width: int) -> int:
    """Cells per atlas row for a roughly square atlas of ``height x width`` cells."""
    return max(1, math.ceil(math.sqrt(n_cells * height / width)))


def fill_atlas(store, rows: np.ndarray, columns: int, progress: ProgressFn | None) -> np.ndarray:
    """(rows_of_cells * H, columns * W, 3) float32: condition ``rows[k]`` in cell k."""
    h, w, c = store.shape
    n_rows = -(-rows.size // columns)
    out = np.zeros((n_rows * h, columns * w, 3), np.float32)
    for lo in range(0, rows.size, BATCH):
        texels = read_conditions(store, rows[lo : lo + BATCH])
        for k, tex in enumerate(texels, start=lo):
            r, col = divmod(k, columns)
            out[r * h : (r + 1) * h, col * w : (col + 1) * w] = tex if c == 3 else tex[..., :1]
        report(progress, min(lo + BATCH, rows.size), rows.size, "atlas")
    return out


def grid_directions(tri) -> np.ndarray:
    """(n, 2) theta, phi radians of a triangulation's vertices (the polar plane inverted)."""
    xy = tri.vertices
    theta = np.hypot(xy[:, 0], xy[:, 1])
    return np.stack([theta, np.mod(np.arctan2(xy[:, 1], xy[:, 0]), 2 * np.pi)], axis=1)
