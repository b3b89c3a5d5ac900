"""Angular grids: counts, conversions, neighbour queries."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline import grids
from hdt_pipeline.errors import ParameterError


@pytest.mark.parametrize(
    ("name", "n_dirs"),
    [("paper127", 127), ("ubo81", 81), ("ubo151", 151), ("coarse", 19), ("medium", 55)],
)
def test_direction_counts(name, n_dirs):
    d = grids.directions(name)
    assert d.shape == (n_dirs, 2)
    assert np.all((d[:, 0] >= 0) & (d[:, 0] < np.pi / 2))
    assert np.all((d[:, 1] >= 0) & (d[:, 1] < 2 * np.pi))
    g = grids.grid(name)
    assert g.n == n_dirs * n_dirs
    assert g.views.shape[0] == g.lights.shape[0] == n_dirs


def test_paper127_layout():
    d = np.degrees(grids.directions("paper127"))
    thetas, counts = np.unique(np.round(d[:, 0], 6), return_counts=True)
    assert thetas.tolist() == [0, 10, 20, 30, 40, 50, 60, 70]
    assert counts.tolist() == [1] + [18] * 7
    ring = np.sort(d[np.isclose(d[:, 0], 30), 1])
    np.testing.assert_allclose(ring, np.arange(0, 360, 20), atol=1e-9)


def test_ubo81_layout():
    d = np.degrees(grids.directions("ubo81"))
    thetas, counts = np.unique(np.round(d[:, 0], 6), return_counts=True)
    assert thetas.tolist() == [0, 15, 30, 45, 60, 75]
    assert counts.tolist() == [1, 6, 12, 18, 20, 24]


def test_ubo151_matches_the_bonn_table(test_data):
    raw = np.fromfile(test_data / "sampling/ubo2014/bonn_angles.bin", "<f8").reshape(3, 151)
    d = grids.directions("ubo151")
    np.testing.assert_allclose(d[:, 0], np.clip(np.pi / 2 - raw[1], 0, None), atol=1e-9)
    v_ours = grids.to_vector(d[:, 0], d[:, 1])
    xyz = np.fromfile(test_data / "sampling/ubo2014/xyz_loc.bin", "<f8").reshape(4, 151)[:3].T
    np.testing.assert_allclose(v_ours, xyz / np.linalg.norm(xyz, axis=1, keepdims=True), atol=1e-6)


def test_light_only_variant():
    g = grids.grid("paper127-light")
    assert g.n == 127 and g.light_only
    assert np.all(g.conditions[:, 0] == 0)


def test_unknown_grid_is_a_parameter_error():
    with pytest.raises(ParameterError, match="unknown grid"):
        grids.grid("paper128")


def test_vector_round_trip(rng):
    theta = rng.uniform(0, np.pi / 2, 500)
    phi = rng.uniform(0, 2 * np.pi, 500)
    t, p = grids.from_vector(3.7 * grids.to_vector(theta, phi))
    np.testing.assert_allclose(t, theta, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (p - phi))), 0, atol=1e-9)
    assert np.all((p >= 0) & (p < 2 * np.pi))


def test_pole_has_phi_zero():
    t, p = grids.from_vector(np.array([[0.0, 0.0, 1.0], [1e-300, 0.0, 1.0]]))
    assert np.allclose(t, 0.0, atol=1e-299)
    assert p.tolist() == [0.0, 0.0]


def test_phi_is_counter_clockwise_from_u():
    t, p = grids.from_vector(np.array([[0.0, 1.0, 1.0]]))  # towards +v
    assert np.isclose(p[0], np.pi / 2) and np.isclose(t[0], np.pi / 4)


def test_neighbours_exclude_self():
    d = grids.directions("paper127")
    idx = grids.HemisphereIndex.build(d)
    ang, nb = idx.query(d, 4, exclude_self=True)
    assert nb.shape == (127, 4)
    assert not np.any(nb == np.arange(127)[:, None])
    assert np.all(ang > 0) and np.all(np.diff(ang, axis=1) >= -1e-12)
    # the pole's neighbours are on the 10 degree ring
    pole = int(np.flatnonzero(d[:, 0] == 0)[0])
    np.testing.assert_allclose(np.degrees(ang[pole]), 10.0, atol=1e-9)


def test_neighbours_include_self_when_asked():
    d = grids.directions("coarse")
    ang, nb = grids.HemisphereIndex.build(d).query(d, 1)
    assert np.array_equal(nb[:, 0], np.arange(d.shape[0]))
    assert np.allclose(ang[:, 0], 0.0)


def test_find_and_grid_from_conditions_wraps_phi():
    g = grids.grid("coarse")
    i = 37
    assert g.find(*g.conditions[i]) == i
    c = np.array([[0.5, -0.25, 0.0, 1.0]])
    g2 = grids.grid_from_conditions(c)
    assert np.isclose(g2.conditions[0, 1], 2 * np.pi - 0.25)
    assert g2.conditions[0, 3] == 0.0  # phi at the pole is 0
