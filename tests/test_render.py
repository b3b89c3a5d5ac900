"""The reference renderer: rasterizer, condition weights, lookup, accuracy, CLI."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest
from conftest import thread_env
from test_render_support import analytic_btf, make_store, quad, write_asset

from benchmarks.render import uv_sphere
from hdt_pipeline.asset import Camera, read_asset
from hdt_pipeline.colour import canonical_colorspace
from hdt_pipeline.errors import MeshError, ParameterError
from hdt_pipeline.grids import grid, to_vector
from hdt_pipeline.images import read_image, read_info
from hdt_pipeline.lookup import _kernels as lookup_kernels
from hdt_pipeline.lookup.conditions import (
    DirectionTriangulation,
    build_interpolation,
)
from hdt_pipeline.raster import focal_scales, interpolate, project, rasterize
from hdt_pipeline.render import RenderParams, render, render_scene
from hdt_pipeline.store import open_store
from hdt_pipeline.tiles import identity_map


# --------------------------------------------------------------------------- references
def vec(angles: np.ndarray) -> np.ndarray:
    """(..., 2) theta, phi -> (..., 3) unit vectors."""
    return to_vector(angles[..., 0], angles[..., 1])


def raycast_reference(points, camera: Camera, width, height, cull):
    """Plain loops: the nearest triangle hit by each pixel-centre ray (Moller-Trumbore).

    The hit's barycentrics are perspective-correct by construction. Returns
    face (H, W), bary (H, W, 3) and the smallest barycentric (distance to an edge).
    """
    to_cam = camera.to_camera
    cam = points @ to_cam[:3, :3].T + to_cam[:3, 3]
    fx, fy = focal_scales(camera, width, height)
    face = np.full((height, width), -1)
    bary = np.zeros((height, width, 3))
    margin = np.full((height, width), np.inf)
    for y in range(height):
        for x in range(width):
            d = np.array([(2 * (x + 0.5) / width - 1) / fx, (1 - 2 * (y + 0.5) / height) / fy, -1])
            best = np.inf
            for t in range(points.shape[0]):
                p0, p1, p2 = cam[t]
                e1, e2 = p1 - p0, p2 - p0
                n = np.cross(e1, e2)
                if cull and np.dot(n, -p0) * cull <= 0:
                    continue
                h = np.cross(d, e2)
                a = np.dot(e1, h)
                if abs(a) < 1e-15:
                    continue
                s = -p0
                u = np.dot(s, h) / a
                q = np.cross(s, e1)
                v = np.dot(d, q) / a
                dist = np.dot(e2, q) / a  # = depth w, since d.z = -1
                if u < 0 or v < 0 or u + v > 1 or dist < camera.near or dist >= best:
                    continue
                best = dist
                face[y, x] = t
                bary[y, x] = (1 - u - v, u, v)
                margin[y, x] = min(1 - u - v, u, v)
    return face, bary, margin


def camera_at(eye, target, vfov_deg=40.0, near=0.05, far=100.0) -> Camera:
    from test_render_support import look_at

    return Camera(look_at(eye, target).T[None], np.radians(vfov_deg), near=near, far=far)


# --------------------------------------------------------------------------- rasterizer
def test_rasterizer_matches_raycast_reference(rng):
    tris = rng.uniform(-1, 1, (12, 3, 3))
    cam = camera_at((0.3, 0.2, 3.0), (0, 0, 0))
    frame = rasterize(tris, cam, 24, 18, cull=0)
    face, bary, margin = raycast_reference(tris, cam, 24, 18, cull=0)
    clear = margin > 1e-3  # away from edges, where sub-pixel snapping may decide
    assert (frame.face >= 0).sum() > 100
    assert np.array_equal(frame.face[clear], face[clear])
    inside = clear & (face >= 0)
    np.testing.assert_allclose(frame.bary[inside], bary[inside], atol=2e-3)


def test_back_faces_are_culled():
    pts, faces, _ = quad()
    tris = pts[faces[0, [0, 1, 2, 0, 2, 3]]].reshape(2, 3, 3)
    front = camera_at((0, 0, 2), (0, 0, 0))
    back = camera_at((0, 0, -2), (0, 0, 0))
    assert rasterize(tris, front, 16, 16, cull=1).covered.sum() > 50
    assert rasterize(tris, back, 16, 16, cull=1).covered.sum() == 0
    assert rasterize(tris, back, 16, 16, cull=-1).covered.sum() > 50
    assert rasterize(tris, back, 16, 16, cull=0).covered.sum() > 50


def test_perspective_correct_interpolation_on_a_slanted_quad():
    pts, faces, st = quad(size=2.0)
    tilt = np.radians(60)
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    pts = pts @ rot.T
    order = [0, 1, 2, 0, 2, 3]
    tris, corner_st = pts[faces[0, order]].reshape(2, 3, 3), st[order].reshape(2, 3, 2)
    cam = camera_at((0, 0, 2.5), (0, 0, 0), vfov_deg=60)
    w = h = 32
    frame = rasterize(tris, cam, w, h, cull=1)
    ys, xs = np.nonzero(frame.covered)
    got = interpolate(corner_st, frame.face[ys, xs], frame.bary[ys, xs])
    # exact: intersect each pixel ray with the plane of the quad
    fx, fy = focal_scales(cam, w, h)
    d = np.stack(
        [(2 * (xs + 0.5) / w - 1) / fx, (1 - 2 * (ys + 0.5) / h) / fy, -np.ones(xs.size)], 1
    )
    d = d @ cam.matrices[0, :3, :3]  # row-vector convention
    origin = cam.position
    normal = rot @ np.array([0.0, 0.0, 1.0])
    t = -(origin @ normal) / (d @ normal)
    hit_local = (origin + t[:, None] * d) @ rot  # back in the quad's own frame
    exact = hit_local[:, :2] / 2.0 + 0.5
    assert ys.size > 200
    np.testing.assert_allclose(got, exact, atol=3e-4)  # vertices snap to 1/256 px
    # screen-space (affine) interpolation would be visibly wrong here
    affine_err = np.abs(exact[:, 1] - np.interp(ys, [ys.min(), ys.max()], [1, 0])).max()
    assert affine_err > 0.05


def test_near_plane_clipping_keeps_the_visible_part():
    tri = np.array([[[-1.0, -1.0, 1.5], [1.0, -1.0, 1.5], [0.0, 1.0, -4.0]]])
    cam = camera_at((0, 0, 1.0), (0, 0, -1), vfov_deg=90, near=0.2)
    frame = rasterize(tri, cam, 20, 20, cull=0)
    face, bary, margin = raycast_reference(tri, cam, 20, 20, cull=0)
    clear = margin > 1e-3
    assert frame.covered.sum() > 20
    assert np.array_equal(frame.face[clear], face[clear])
    inside = clear & (face >= 0)
    np.testing.assert_allclose(frame.bary[inside], bary[inside], atol=2e-3)


def test_a_band_of_rows_is_those_rows_of_the_whole_frame_bit_for_bit(rng):
    """Bands of rows at several sub-pixel offsets at once (one triangle crossing the
    near plane, others overlapping, bands not on the kernel's 8-row blocks) against
    each whole frame rasterized alone."""
    tris = rng.uniform(-1, 1, (40, 3, 3))
    tris[0] = [[-1.0, -1.0, 1.5], [1.0, -1.0, 1.5], [0.0, 1.0, -4.0]]
    cam = camera_at((0.3, 0.2, 1.2), (0, 0, 0), vfov_deg=80, near=0.2)
    offsets = np.array([(-0.25, -0.25), (0.25, -0.25), (1 / 3, 0.4), (0.0, 0.0)])
    screen = project(tris, cam, 23, 29, cull=0)
    whole = [screen.frame(tuple(o)) for o in offsets]
    assert all(f.covered.sum() > 200 for f in whole)
    assert len({f.face.tobytes() for f in whole}) == len(offsets)  # the offsets matter
    for row0, row1 in ((0, 29), (0, 1), (3, 14), (13, 29), (28, 29)):
        face, bary, inv_w = screen.band(offsets, row0, row1)
        assert face.shape == (4, row1 - row0, 23)
        for k, f in enumerate(whole):
            assert face[k].tobytes() == f.face[row0:row1].tobytes()
            assert bary[k].tobytes() == f.bary[row0:row1].tobytes()
            np.testing.assert_array_equal(
                1.0 / inv_w[k][face[k] >= 0], f.depth[row0:row1][f.covered[row0:row1]]
            )
    single = rasterize(tris, cam, 23, 29, cull=0, offset=(1 / 3, 0.4))
    assert single.face.tobytes() == whole[2].face.tobytes()


def test_depth_ties_go_to_the_first_triangle():
    pts, faces, _ = quad()
    t = pts[faces[0, [0, 1, 2]]][None]
    tris = np.concatenate([t, t, t])
    frame = rasterize(tris, camera_at((0, 0, 2), (0, 0, 0)), 16, 16, cull=1)
    assert set(np.unique(frame.face)) == {-1, 0}


# --------------------------------------------------------------------------- weights
@pytest.mark.parametrize("name", ["nearest", "idw", "barycentric"])
@pytest.mark.parametrize("grid_name", ["coarse", "medium-light", "paper127-light"])
def test_weights_sum_to_one_and_are_exact_on_samples(name, grid_name, rng):
    g = grid(grid_name)
    method = build_interpolation(name, g.conditions)
    m = 400
    theta = rng.uniform(0, np.pi / 2, (m, 4))
    phi = rng.uniform(0, 2 * np.pi, (m, 4))
    view = np.stack([theta[:, 0], phi[:, 0]], 1)
    light = np.stack([theta[:, 1:3], phi[:, 1:3]], -1)  # two lights
    idx, w = method.taps(vec(view), vec(light))
    assert idx.shape[:2] == (m, 2) and w.shape == idx.shape
    assert np.all(np.isfinite(w)) and np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=2), 1.0, atol=1e-12)
    assert idx.min() >= 0 and idx.max() < g.n
    # every condition queried exactly gets weight 1 on itself
    c = g.conditions
    idx, w = method.taps(vec(c[:, :2]), vec(c[:, None, 2:]))
    top = np.argmax(w[:, 0], axis=1)
    assert np.all(w[:, 0].max(axis=1) == 1.0)
    assert np.array_equal(idx[np.arange(g.n), 0, top], np.arange(g.n))


@pytest.mark.parametrize(
    ("name", "bounds"),
    [
        ("nearest", (0.14, 0.09, 0.05)),
        ("idw", (0.09, 0.055, 0.03)),
        ("barycentric", (0.07, 0.04, 0.015)),
    ],
)
def test_interpolation_error_off_the_grid_shrinks_with_density(name, bounds, rng):
    q = np.stack(
        [rng.uniform(0, np.radians(60), (4, 500)), rng.uniform(0, 2 * np.pi, (4, 500))], -1
    )
    q = np.concatenate([q[0], q[1]], axis=1)  # (500, 4): views and lights off the grid
    truth = analytic_btf(q, 1)[:, 0, 0, 0]
    errors = []
    for grid_name in ("coarse", "medium", "paper127"):
        g = grid(grid_name)
        values = analytic_btf(g.conditions, 1)[:, 0, 0, 0]
        idx, w = build_interpolation(name, g.conditions).taps(vec(q[:, :2]), vec(q[:, None, 2:]))
        estimate = np.sum(values[idx[:, 0]] * w[:, 0], axis=1)
        errors.append(np.abs(estimate - truth).mean() / truth.mean())
    assert errors[0] > errors[1] > errors[2]
    assert all(e < b for e, b in zip(errors, bounds, strict=True)), errors


def test_idw_is_inverse_distance_to_the_fourth():
    g = grid("coarse")
    method = build_interpolation("idw", g.conditions)
    q = np.array([[0.3, 1.0, 0.7, 2.0]])
    idx, w = method.taps(vec(q[:, :2]), vec(q[:, None, 2:]))
    qv = to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])
    c = g.conditions
    d = np.sqrt(
        np.sum((to_vector(c[:, 0], c[:, 1]) - qv[0]) ** 2, 1)
        + np.sum((to_vector(c[:, 2], c[:, 3]) - qv[1]) ** 2, 1)
    )
    near = np.argsort(d)[:4]
    expect = d[near] ** -4 / np.sum(d[near] ** -4)
    assert set(idx[0, 0]) == set(near)
    np.testing.assert_allclose(w[0, 0][np.argsort(idx[0, 0])], expect[np.argsort(near)], rtol=1e-9)


def locate_reference(points, tri: DirectionTriangulation):
    """Plain loops: barycentrics in the simplex that holds each point (or the hull)."""
    out_w = np.zeros((points.shape[0], 3))
    for q, (x, y) in enumerate(points):
        found = False
        for s, simplex in enumerate(tri.simplices):
            t = tri.transform[s]
            b = t[:2] @ (np.array([x, y]) - t[2])
            bc = np.array([b[0], b[1], 1 - b.sum()])
            if bc.min() >= -1e-12:
                full = np.zeros(tri.vertices.shape[0])
                full[simplex] = bc
                out_w[q] = bc
                found = True
                break
        assert found
    return out_w


def test_locate_matches_a_brute_force_search(rng):
    g = grid("medium")
    tri = DirectionTriangulation.build(g.views, "view")
    dirs = np.stack([rng.uniform(0, np.radians(74), 300), rng.uniform(0, 2 * np.pi, 300)], 1)
    xy = np.stack([dirs[:, 0] * np.cos(dirs[:, 1]), dirs[:, 0] * np.sin(dirs[:, 1])], 1)
    idx, w = tri.locate(vec(dirs))
    # the weighted vertices reproduce the query point (linear precision) ...
    np.testing.assert_allclose(np.einsum("mk,mkd->md", w, tri.vertices[idx]), xy, atol=1e-12)
    # ... and the weights are those of the brute-force containing simplex
    ref = locate_reference(xy, tri)
    np.testing.assert_allclose(np.sort(w, axis=1), np.sort(ref, axis=1), atol=1e-9)


def test_barycentric_transform_maps_each_simplex_to_its_corners():
    g = grid("paper127")
    tri = DirectionTriangulation.build(g.views, "view")
    for s, simplex in enumerate(tri.simplices):
        t = tri.transform[s]
        b = (tri.vertices[simplex] - t[2]) @ t[:2].T  # (3, 2) first two barycentrics
        bc = np.concatenate([b, 1 - b.sum(axis=1, keepdims=True)], axis=1)
        np.testing.assert_allclose(bc, np.eye(3), atol=1e-9)


def triangle_set(tri: DirectionTriangulation) -> set:
    return {tuple(sorted(t)) for t in tri.simplices.tolist()}


@pytest.mark.parametrize("name", ["coarse", "medium", "paper127", "ubo81", "ubo151"])
def test_triangulation_is_decided_by_the_rule_not_by_rounding(name):
    """A one-ulp change of every phi (either way) flips no triangle, and the result is
    still Delaunay: no vertex strictly inside a triangle's circumcircle."""
    from hdt_pipeline.grids import directions

    d = np.array(directions(name))
    base = triangle_set(DirectionTriangulation.build(d, "view"))
    for towards in (np.inf, -np.inf):
        e = d.copy()
        e[:, 1] = np.where(e[:, 0] > 0, np.nextafter(e[:, 1], towards), 0.0)
        e[:, 1] = np.where(e[:, 1] < 0, 0.0, e[:, 1])
        assert triangle_set(DirectionTriangulation.build(e, "view")) == base
    tri = DirectionTriangulation.build(d, "view")
    xy = tri.vertices
    for simplex in tri.simplices:
        a, b, c = xy[simplex]
        ax, ay, bx, by, cx, cy = *a, *b, *c
        dd = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
        sa, sb, sc = ax**2 + ay**2, bx**2 + by**2, cx**2 + cy**2
        ux = (sa * (by - cy) + sb * (cy - ay) + sc * (ay - by)) / dd
        uy = (sa * (cx - bx) + sb * (ax - cx) + sc * (bx - ax)) / dd
        r = np.hypot(ax - ux, ay - uy)
        assert np.all(np.hypot(xy[:, 0] - ux, xy[:, 1] - uy) >= r * (1 - 1e-6))


def test_the_tie_rule_cuts_every_trapezoid_from_its_inner_lower_phi_corner():
    """paper127's rings all hold 18 directions: every quad between two rings is a
    co-circular trapezoid, cut from its lowest-ranked corner: (inner, lower phi) to
    (outer, higher phi), except across phi = 0 where phi 0 ranks first."""
    from hdt_pipeline.grids import directions

    d = np.array(directions("paper127"))
    tri = DirectionTriangulation.build(d, "view")
    deg = np.round(np.degrees(d)).astype(int)
    at = {(t, p): i for i, (t, p) in enumerate(deg)}
    edges = {
        tuple(sorted((t[i], t[(i + 1) % 3]))) for t in tri.simplices.tolist() for i in range(3)
    }
    for t in range(10, 70, 10):
        for p in range(0, 360, 20):
            q = (p + 20) % 360
            lo, hi = (p, q) if q else (q, p)
            assert tuple(sorted((at[t, lo], at[t + 10, hi]))) in edges, (t, p)
            assert tuple(sorted((at[t, hi], at[t + 10, lo]))) not in edges, (t, p)


def test_locate_projects_outside_points_on_the_hull():
    g = grid("coarse")  # theta up to 60 degrees
    tri = DirectionTriangulation.build(g.views, "view")
    idx, w = tri.locate(vec(np.array([[np.radians(85.0), 0.0]])))
    assert np.count_nonzero(w) == 1
    assert np.degrees(g.views[idx[0, np.argmax(w)]][0]) == pytest.approx(60.0)


def test_barycentric_needs_a_full_product():
    c = grid("coarse").conditions[:-1]
    with pytest.raises(ParameterError, match="every"):
        build_interpolation("barycentric", c)
    build_interpolation("idw", c)  # fine for scattered conditions


# --------------------------------------------------------------------------- lookup
def shade_reference(st, a_idx, a_w, b_idx, b_w, table, scale, gain, texels, smap):
    """Plain loops: per light the blend of texels[table[a, b]] * gain, clamped at 0, scaled."""
    ho, wo = smap.shape[:2]
    out = np.zeros((st.shape[0], texels.shape[3]))
    for p in range(st.shape[0]):
        u = (st[p, 0] % 1.0) * wo - 0.5
        v = (1 - st[p, 1] % 1.0) * ho - 0.5
        c0, r0 = int(np.floor(u)), int(np.floor(v))
        fx, fy = u - c0, v - r0
        for li in range(a_idx.shape[1]):
            val = np.zeros(texels.shape[3])
            for a in range(a_idx.shape[2]):
                for b in range(b_idx.shape[2]):
                    row = table[a_idx[p, li, a], b_idx[p, li, b]]
                    for dr, wy in ((0, 1 - fy), (1, fy)):
                        for dc, wx in ((0, 1 - fx), (1, fx)):
                            r, c = smap[(r0 + dr) % ho, (c0 + dc) % wo]
                            val += (
                                a_w[p, li, a]
                                * b_w[p, li, b]
                                * gain[row]
                                * wy
                                * wx
                                * (texels[row, r, c])
                            )
            out[p] += scale[p, li] * np.maximum(val, 0.0)
    return out


def test_shade_kernel_matches_the_loop_reference(rng):
    texels = rng.random((6, 6, 7, 3)).astype(np.float32)
    smap = np.stack(np.meshgrid(rng.integers(0, 6, 9), rng.integers(0, 7, 8), indexing="ij"), -1)
    smap = np.ascontiguousarray(smap.transpose(1, 0, 2)[:, :, ::-1]).astype(np.int32)  # (8, 9, 2)
    smap[..., 0] %= 6
    smap[..., 1] %= 7
    m = 300  # two blocks of the kernel
    st = rng.uniform(-3, 3, (m, 2))
    table = np.arange(6).reshape(3, 2)
    a_idx, b_idx = rng.integers(0, 3, (m, 2, 4)), rng.integers(0, 2, (m, 2, 2))
    a_w, b_w = rng.uniform(-0.3, 1, (m, 2, 4)), rng.random((m, 2, 2))
    a_w[:, :, 3] = 0.0
    b_w[::3, :, 0] = 0.0  # a light tap of weight 0 is skipped
    a_w[:5] = -1.0  # a negative blend: clamped at 0
    gain = rng.uniform(1, 3, 6)
    scale = rng.random((m, 2, 3))
    scale[:5, 1] = 0.0  # a light that is off there
    got = lookup_kernels.shade(
        st,
        a_idx,
        a_w,
        b_idx,
        b_w,
        table,
        scale,
        # the texels times their gains, texel-major (H, W, k, C)
        np.ascontiguousarray(
            (texels * gain[:, None, None, None]).astype(np.float32).transpose(1, 2, 0, 3)
        ),
        smap,
    )
    expect = shade_reference(st, a_idx, a_w, b_idx, b_w, table, scale, gain, texels, smap)
    np.testing.assert_allclose(got, expect, rtol=1e-5, atol=1e-7)
    assert np.all(got[:5] == 0.0)


def test_bilinear_lookup_is_exact_at_texel_centres():
    texels = np.arange(4 * 4 * 3, dtype=np.float32).reshape(1, 4, 4, 3)
    rows, cols = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    st = np.stack([(cols.ravel() + 0.5) / 4 + 2, 1 - (rows.ravel() + 0.5) / 4 - 1], 1)
    one = np.ones((16, 1, 1))
    zeros = np.zeros((16, 1, 1), np.int64)
    got = lookup_kernels.shade(
        st,
        zeros,
        one,
        zeros,
        one,
        np.zeros((1, 1), np.int64),
        np.ones((16, 1, 3)),
        np.ascontiguousarray(texels.transpose(1, 2, 0, 3)),
        identity_map(4, 4),
    )
    np.testing.assert_allclose(got, texels[0].reshape(16, 3), atol=1e-4)


# --------------------------------------------------------------------------- scenes
@pytest.fixture(scope="module")
def flat_scene(tmp_path_factory):
    """A unit quad (one tile) facing a long-lens camera; light off the grid."""
    d = tmp_path_factory.mktemp("flat")
    store = make_store(d / "m.hdt", "medium", 32)
    pts, faces, st = quad()
    light = to_vector(np.radians(33.0), np.radians(47.0))
    asset = write_asset(
        d / "flat.usda",
        store,
        pts,
        faces,
        st,
        eye=(0, 0, 40),
        target=(0, 0, 0),
        vfov_deg=1.43,
        lights=(("distant", tuple(light), 1.0),),
    )
    return asset, store, light


@pytest.mark.parametrize(
    ("interp", "bound"), [("nearest", 0.16), ("idw", 0.1), ("barycentric", 0.045)]
)
def test_flat_quad_matches_the_btf_at_the_exact_angles(flat_scene, tmp_path, interp, bound):
    asset, _, light = flat_scene
    s = render(
        asset, RenderParams(width=32, height=32, interp=interp, angles="pixel"), tmp_path / "f.exr"
    )
    img = read_image(tmp_path / "f.exr")
    assert s["pixels_covered"] >= 30 * 30
    scene = read_asset(asset, angles=False)
    theta_l, phi_l = np.radians(33.0), np.radians(47.0)
    # the view is the normal to within 0.02 degrees here: compare with theta_v = 0
    truth = analytic_btf(np.array([[0.0, 0.0, theta_l, phi_l]]), 32)[0]
    covered = img[..., 3] == 1
    rel = np.abs(img[..., :3] - truth)[covered].mean() / truth.mean()
    assert rel < bound, (interp, rel)
    assert scene.lights[0].kind == "distant"
    np.testing.assert_allclose(scene.lights[0].vector, light, atol=1e-6)


def test_vertex_and_pixel_angles_agree_on_a_fine_sphere(tmp_path):
    store = make_store(tmp_path / "s.hdt", "coarse", 16)
    pts, faces, st = uv_sphere(48, 96, 2.0)
    asset = write_asset(
        tmp_path / "sph.usda",
        store,
        pts,
        faces,
        st,
        normals=pts,
        eye=(0, 0, 4),
        target=(0, 0, 0),
        lights=(("distant", (1, 1, 2), 1.0),),
    )
    a = render(asset, RenderParams(64, 64, angles="vertex"), tmp_path / "v.exr")
    b = render(asset, RenderParams(64, 64, angles="pixel"), tmp_path / "p.exr")
    va, vb = read_image(tmp_path / "v.exr"), read_image(tmp_path / "p.exr")
    assert a["pixels_covered"] == b["pixels_covered"] > 1500
    lit = (va[..., 3] == 1) & (vb[..., :3].sum(-1) > 0.05)
    diff = np.abs(va[..., :3] - vb[..., :3])[lit].mean() / vb[..., :3][lit].mean()
    assert diff < 0.03


@pytest.mark.parametrize("angles", ["pixel", "vertex"])  # vertex angles ignored it before #22
def test_sphere_light_falls_off_with_distance_squared(tmp_path, angles):
    store = make_store(tmp_path / "s.hdt", "coarse", 16)
    pts, faces, st = quad()
    kw = dict(eye=(0, 0, 40), target=(0, 0, 0), vfov_deg=1.43)
    near = write_asset(
        tmp_path / "a.usda", store, pts, faces, st, **kw, lights=(("sphere", (0, 0, 200.0), 8.0e4),)
    )
    far = write_asset(
        tmp_path / "b.usda", store, pts, faces, st, **kw, lights=(("distant", (0, 0, 1.0), 2.0),)
    )
    render(near, RenderParams(16, 16, angles=angles), tmp_path / "a.exr")
    render(far, RenderParams(16, 16, angles=angles), tmp_path / "b.exr")
    a, b = read_image(tmp_path / "a.exr"), read_image(tmp_path / "b.exr")
    np.testing.assert_allclose(a[..., :3], b[..., :3], rtol=0.01)  # 8e4 / 200^2 = 2


def test_only_the_conditions_used_are_read(flat_scene, tmp_path, monkeypatch):
    shading_module = importlib.import_module("hdt_pipeline.lookup.shading")
    asset, store_path, _ = flat_scene
    asked = []
    real = shading_module.read_conditions

    def spy(store, index, *dtype):
        asked.append(np.asarray(index).copy())
        return real(store, index, *dtype)

    monkeypatch.setattr(shading_module, "read_conditions", spy)
    scene = read_asset(asset)
    store = open_store(store_path)
    _, stats = render_scene(scene, store, RenderParams(24, 24, interp="barycentric"))
    assert len(asked) == 1
    assert stats["conditions_read"] == asked[0].size == np.unique(asked[0]).size
    # the view stays within 0.7 deg of the normal: the 6 triangles around theta = 0 of
    # the medium grid's views (7 views) times one light triangle (3 lights)
    assert 0 < stats["conditions_read"] <= 21 < store.n == stats["conditions_total"]


def test_light_below_the_horizon_adds_nothing(tmp_path):
    store = make_store(tmp_path / "s.hdt", "coarse", 8)
    pts, faces, st = quad()
    asset = write_asset(
        tmp_path / "a.usda",
        store,
        pts,
        faces,
        st,
        eye=(0, 0, 3),
        target=(0, 0, 0),
        lights=(("distant", (0.3, 0, -1), 1.0),),
    )
    for mode in ("vertex", "pixel"):
        s = render(asset, RenderParams(16, 16, angles=mode), tmp_path / f"{mode}.exr")
        img = read_image(tmp_path / f"{mode}.exr")
        assert s["pixels_covered"] > 0 and s["conditions_read"] == 0
        assert np.all(img[..., :3] == 0)


# --------------------------------------------------------------------------- CLI
def test_cli_writes_tagged_exr_and_png(flat_scene, tmp_path, hdt):
    asset, _, _ = flat_scene
    r = hdt(
        "render",
        asset,
        "--out",
        tmp_path / "o.exr",
        "--png",
        tmp_path / "o.png",
        "--width",
        "20",
        "--height",
        "10",
        "--interp",
        "idw",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["conditions_total"] == 55 * 55
    info = read_info(tmp_path / "o.exr")
    assert (info.width, info.height, info.channels) == (20, 10, 4)
    assert canonical_colorspace(info.colorspace) == "Linear Rec.709 (sRGB)"
    png = read_info(tmp_path / "o.png")
    assert png.dtype == "uint8"
    # written as the display's space; OIIO reads a PNG's sRGB tag back as the sRGB encoding
    assert canonical_colorspace(png.colorspace) in ("sRGB - Display", "sRGB Encoded Rec.709 (sRGB)")


@pytest.mark.parametrize("broken", ["store", "camera", "file", "param"])
def test_bad_asset_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, broken):
    """Through the CLI's ``main`` in-process (the subprocess path is covered above)."""
    from hdt_pipeline.cli.main import main

    store = make_store(tmp_path / "s.hdt", "coarse", 8)
    pts, faces, st = quad()
    asset = write_asset(
        tmp_path / "a.usda",
        store,
        pts,
        faces,
        st,
        eye=(0, 0, 3),
        target=(0, 0, 0),
        camera=broken != "camera",
    )
    args = [
        "render",
        str(asset),
        "--out",
        str(tmp_path / "o.exr"),
        "--png",
        str(tmp_path / "o.png"),
    ]
    if broken == "store":
        import shutil

        shutil.rmtree(store)
    if broken == "file":
        args[1] = str(tmp_path / "missing.usda")
    if broken == "param":
        args += ["--width", "0"]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert {"store": "s.hdt", "camera": "camera", "file": "missing.usda", "param": "--width"}[
        broken
    ] in lines[0]
    assert not (tmp_path / "o.exr").exists() and not (tmp_path / "o.png").exists()


def test_missing_angle_primvars_name_the_primvar(tmp_path):
    from pxr import Usd

    store = make_store(tmp_path / "s.hdt", "coarse", 8)
    pts, faces, st = quad()
    asset = write_asset(tmp_path / "a.usda", store, pts, faces, st, eye=(0, 0, 3), target=(0, 0, 0))
    stage = Usd.Stage.Open(str(asset))
    stage.GetPrimAtPath("/Asset/geo/mesh").RemoveProperty("primvars:hdt:thetaLight0")
    stage.Save()
    with pytest.raises(MeshError, match="thetaLight0"):
        read_asset(asset)
    read_asset(asset, angles=False)  # per-pixel angles do not need it


def test_the_frames_are_read_for_pixel_angles_only(tmp_path):
    from pxr import Usd

    store = make_store(tmp_path / "s.hdt", "coarse", 8)
    pts, faces, st = quad()
    asset = write_asset(tmp_path / "a.usda", store, pts, faces, st, eye=(0, 0, 3), target=(0, 0, 0))
    vertex, pixel = read_asset(asset), read_asset(asset, angles=False)
    assert vertex.normals is vertex.tangents is vertex.signs is None
    assert pixel.view_dirs is None
    np.testing.assert_allclose(pixel.normals, np.broadcast_to([0.0, 0.0, 1.0], (2, 3, 3)))
    np.testing.assert_allclose(pixel.tangents, np.broadcast_to([1.0, 0.0, 0.0], (2, 3, 3)))
    assert np.all(pixel.signs == 1.0)
    stage = Usd.Stage.Open(str(asset))
    stage.GetPrimAtPath("/Asset/geo/mesh").RemoveProperty("primvars:hdt:tangents")
    stage.Save()
    read_asset(asset)  # vertex angles do not need them
    with pytest.raises(MeshError, match="tangents"):
        read_asset(asset, angles=False)


def test_same_image_at_one_and_two_threads(tmp_path, hdt):
    store = make_store(tmp_path / "s.hdt", "coarse", 16)
    pts, faces, st = uv_sphere(16, 32, 2.0)
    asset = write_asset(
        tmp_path / "a.usda",
        store,
        pts,
        faces,
        st,
        normals=pts,
        eye=(0.5, 1, 3),
        target=(0, 0, 0),
        lights=(("distant", (1, 1, 1), 1.0), ("sphere", (-2, 1, 2), 5.0)),
    )
    outs = []
    for n in ("1", "2"):
        out = tmp_path / f"t{n}.exr"
        r = hdt(
            "render",
            asset,
            "--out",
            out,
            "--width",
            "300",
            "--height",
            "200",
            env=thread_env(n),
        )
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
