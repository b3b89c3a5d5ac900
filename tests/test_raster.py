"""The one rasterizer on a flat layout (the bake's UV triangles): coverage, tie rule,
barycentrics. The camera view is tested with the renderer (``test_render.py``)."""

from __future__ import annotations

import numpy as np

from hdt_pipeline.raster import rasterize_uv
from hdt_pipeline.raster._kernels import SUBPIXEL


def ref_raster(corner_xy, width, height):
    """Plain loops: pixel centres inside or on the edge of a triangle, the first triangle wins.

    The corners are snapped to 1/256 pixel as the rasterizer does, so the edge
    functions below are exact and "on the edge" is well defined.
    """
    xy = np.round(corner_xy * SUBPIXEL) / SUBPIXEL
    face = -np.ones((height, width), dtype=np.int64)
    for f, tri in enumerate(xy):
        (x0, y0), (x1, y1), (x2, y2) = tri
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0:
            continue
        for r in range(height):
            for c in range(width):
                px, py = c + 0.5, r + 0.5
                e = [
                    (xb - xa) * (py - ya) - (yb - ya) * (px - xa)
                    for (xa, ya), (xb, yb) in ((tri[1], tri[2]), (tri[2], tri[0]), (tri[0], tri[1]))
                ]
                if min(np.sign(area) * v for v in e) >= 0 and face[r, c] < 0:
                    face[r, c] = f
    return face


def test_rasterize_uv_matches_reference(rng):
    corner_xy = rng.uniform(-3, 27, size=(12, 3, 2))
    frame = rasterize_uv(corner_xy, 24, 20)
    face, bary = frame.face, frame.bary
    np.testing.assert_array_equal(face, ref_raster(corner_xy, 24, 20))
    r, c = np.nonzero(face >= 0)
    snapped = np.round(corner_xy * SUBPIXEL) / SUBPIXEL
    rebuilt = np.einsum("pk,pkj->pj", bary[r, c], snapped[face[r, c]])
    np.testing.assert_allclose(rebuilt, np.stack([c + 0.5, r + 0.5], 1), atol=1e-9)
    np.testing.assert_allclose(bary[r, c].sum(axis=1), 1.0, atol=1e-12)
    assert np.all(frame.depth[face >= 0] == 1.0)


def test_shared_edges_and_corners_on_pixel_centres_go_to_the_first_triangle():
    """A square split along its diagonal, both windings, corners on pixel centres:
    every centre on the square is drawn exactly once, the diagonal by the first triangle."""
    sq = np.array([[0.5, 0.5], [6.5, 0.5], [6.5, 6.5], [0.5, 6.5]])
    for order in ([[0, 1, 2], [0, 2, 3]], [[0, 2, 3], [2, 1, 0]]):
        tris = sq[np.array(order)]
        face = rasterize_uv(tris, 8, 8).face
        assert np.all(face[:7, :7] >= 0) and np.all(face[7, :] < 0) and np.all(face[:, 7] < 0)
        diagonal = face[np.arange(7), np.arange(7)]
        np.testing.assert_array_equal(diagonal, 0)
        # the same layout with the triangles swapped gives the diagonal to the other one
        swapped = rasterize_uv(tris[::-1], 8, 8).face
        np.testing.assert_array_equal(swapped[np.arange(7), np.arange(7)], 0)
        off = (face >= 0) & ~np.eye(8, dtype=bool)
        np.testing.assert_array_equal(swapped[off], 1 - face[off])
