"""The one-pass kernel of vertex angles against the interpolation written out in numpy."""

from __future__ import annotations

import numpy as np

from hdt_pipeline.lookup import _kernels


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_vertex_shading_interpolates_each_corner_attribute(rng):
    t, m, n_lights = 7, 200, 2
    st_c = rng.random((t, 3, 2))
    view_c = unit(rng.normal(size=(t, 3, 3)) + np.array([0.0, 0.0, 1.5]))
    light_c = unit(rng.normal(size=(n_lights, t, 3, 3)))  # some corners below the horizon
    below_c = (light_c[..., 2] <= 0).astype(np.float64)
    rad = rng.uniform(0.5, 2.0, (n_lights, 3))
    face = rng.integers(0, t, m).astype(np.int32)
    bary = rng.dirichlet([1, 1, 1], m)
    st, view, light, scale = _kernels.vertex_shading(
        st_c, view_c, light_c, below_c, rad, face, bary
    )

    def at(corner):
        return np.einsum("mk,mk...->m...", bary, corner[face])

    def on_or_above(v):
        return unit(np.concatenate([v[:, :2], np.maximum(v[:, 2:], 0.0)], axis=1))

    np.testing.assert_allclose(st, at(st_c), atol=1e-15)
    np.testing.assert_allclose(view, on_or_above(at(view_c)), atol=1e-14)
    for li in range(n_lights):
        d = at(light_c[li])
        np.testing.assert_allclose(light[:, li], on_or_above(d), atol=1e-14)
        lit = np.where(d[:, 2] > 0, 1.0 - at(below_c[li]), 0.0)
        np.testing.assert_allclose(scale[:, li], lit[:, None] * rad[li], atol=1e-15)
    assert np.any(scale == 0.0) and np.any((scale > 0) & (scale < rad.max()))
