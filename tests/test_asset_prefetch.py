"""Opening an asset's stage ahead in a thread (hdt_pipeline/asset/prefetch.py): the reader
takes it over and reads the same scene; a bad path is left to the reader to report."""

from __future__ import annotations

import numpy as np
import pytest
from test_render_support import make_store, quad, write_asset

from hdt_pipeline.asset import prefetch, read_asset
from hdt_pipeline.errors import MeshError


@pytest.fixture(scope="module")
def asset(tmp_path_factory):
    d = tmp_path_factory.mktemp("prefetch")
    pts, faces, st = quad(tiles=2.0)
    store = make_store(d / "m.hdt", "coarse", 8)
    return write_asset(d / "q.usda", store, pts, faces, st, eye=(0.3, 0.4, 2.0), target=(0, 0, 0))


def test_a_stage_opened_ahead_is_taken_over_and_reads_the_same_scene(asset):
    plain = read_asset(asset)
    prefetch.prefetch(asset)
    assert prefetch._AHEAD  # the open is under way
    ahead = read_asset(asset)
    assert not prefetch._AHEAD  # the reader waited for it and took it over
    for name in ("points", "st", "normals", "view_dirs", "light_dirs", "light_below"):
        np.testing.assert_array_equal(getattr(ahead, name), getattr(plain, name))
    np.testing.assert_array_equal(ahead.camera.matrices, plain.camera.matrices)
    assert ahead.material == plain.material


def test_a_missing_or_unreadable_asset_is_reported_by_the_reader(tmp_path):
    prefetch.prefetch(tmp_path / "none.usda")  # nothing to open: no thread
    assert not prefetch._AHEAD
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\nthis is not usd\n")
    prefetch.prefetch(bad)
    with pytest.raises(MeshError, match="cannot open USD asset"):
        read_asset(bad)
    assert not prefetch._AHEAD


def test_directions_are_the_unit_vectors_of_each_corners_angles(asset):
    """The reader takes the sines and cosines of the primvars' values before spreading
    them to the corners: the vectors of the angles at each corner, bit for bit."""
    from pxr import Usd, UsdGeom

    from hdt_pipeline.asset import contract as C
    from hdt_pipeline.grids import to_vector

    scene = read_asset(asset)
    stage = Usd.Stage.Open(str(asset))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    api = UsdGeom.PrimvarsAPI(mesh)
    counts = np.asarray(UsdGeom.Mesh(mesh).GetFaceVertexCountsAttr().Get())
    assert counts.tolist() == [4]  # the quad: fan triangles (0, 1, 2), (0, 2, 3)
    corners = np.array([[0, 1, 2], [0, 2, 3]])
    vertex = np.asarray(UsdGeom.Mesh(mesh).GetFaceVertexIndicesAttr().Get())[corners]

    def per_corner(name):
        pv = api.GetPrimvar(name)
        values = np.asarray(pv.ComputeFlattened(), dtype=np.float64)
        return values[vertex if pv.GetInterpolation() == "vertex" else corners]

    for name, got in (("View", scene.view_dirs), ("Light0", scene.light_dirs[0])):
        want = to_vector(per_corner(C.theta(name)), per_corner(C.phi(name)))
        assert got.tobytes() == want.tobytes()


def test_opening_says_whether_the_stage_is_parsed_still(asset, monkeypatch):
    import threading

    parse = threading.Event()
    real = prefetch.prefetch
    assert not prefetch.opening(asset)  # nothing opened ahead
    monkeypatch.setattr("pxr.Usd.Stage.Open", lambda path: parse.wait(10) and "stage")
    real(asset)
    assert prefetch.opening(asset)  # the thread parses still
    parse.set()
    prefetch._AHEAD[asset.resolve()][0].join()
    assert not prefetch.opening(asset)  # done: the reader would not wait
    assert prefetch.prefetched(asset) == ["stage"]  # taken over
    assert not prefetch._AHEAD
