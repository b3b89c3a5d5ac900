"""Property-based stress tests of the numerical kernels (hypothesis, derandomized).

- grids: ``to_vector`` / ``from_vector`` round trips at any length, phi in [0, 2 pi).
- mapping: per-vertex angles with D parallel / antiparallel / grazing to N, non-unit
  and near-zero vectors, denormals; tangent frames on degenerate UVs.
- analysis: inverse-distance weights and condition supports (weight 1 on a sample,
  sum 1, no division by zero); the residual (SAD) kernel over millions of texels
  against a float64 reference.
- render: the condition interpolations ``nearest`` / ``idw`` / ``barycentric``.
- ingest: HDR values near the float16 limit.

Every test uses :data:`BOUNDED` (or a smaller variant): a fixed example count,
no deadline, derandomized, no example database, so CI runs are reproducible.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_map_kernels import ref_angles

from hdt_pipeline.analysis import _kernels as analysis_kernels
from hdt_pipeline.analysis.interpolation import (
    ON_SAMPLE,
    Neighbourhood,
    idw_weights,
    interpolate_direction,
)
from hdt_pipeline.errors import ImageError
from hdt_pipeline.grids import TWO_PI, directions, from_vector, grid, to_vector
from hdt_pipeline.images import write_image
from hdt_pipeline.ingest import IngestParams, ingest
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.lookup.registry import INTERPOLATIONS
from hdt_pipeline.mapping.angles import surface_angles
from hdt_pipeline.mapping.tangents import tangent_frames, vertex_normals
from hdt_pipeline.mapping.unwrap import weld_wedges
from hdt_pipeline.store import open_store, read_conditions

BOUNDED = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
#: for examples that cost tens of milliseconds or more
FEW = settings(BOUNDED, max_examples=12)

angle_theta = st.floats(0.0, math.pi, allow_nan=False)
angle_phi = st.floats(0.0, TWO_PI, allow_nan=False, exclude_max=True)
hemisphere_theta = st.floats(0.0, math.pi / 2, allow_nan=False)
#: decimal exponent of a direction's length: from just above the kernels' "no direction"
#: (1e-30) to far beyond where squaring the components overflows (1e154)
log_scale = st.floats(-29.0, 290.0, allow_nan=False)


def circular_gap(a: float, b: float) -> float:
    """Smallest angle between two azimuths (radians)."""
    d = abs(a - b) % TWO_PI
    return min(d, TWO_PI - d)


@st.composite
def frames(draw):
    """A random orthonormal frame: unit normal N, unit tangent T perpendicular to it, sign."""
    u = draw(st.floats(-1.0, 1.0))
    a = draw(angle_phi)
    n = np.array([math.sqrt(1 - u * u) * math.cos(a), math.sqrt(1 - u * u) * math.sin(a), u])
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    g = draw(angle_phi)
    t = math.cos(g) * e1 + math.sin(g) * e2
    sign = draw(st.sampled_from([-1.0, 1.0]))
    return n, t, sign


def local_to_world(n, t, sign, local):
    """World vector of local (x along T, y along sign * N x T, z along N) coordinates."""
    b = sign * np.cross(n, t)
    return local[0] * t + local[1] * b + local[2] * n


def angles_of(n, t, sign, d, normal_scale=1.0):
    """The mapping kernels on one vertex / one wedge: (theta, phi, below)."""
    a = surface_angles(
        (n * normal_scale)[None], t[None], np.array([sign]), np.zeros(1, np.int64), d[None]
    )
    return float(a.theta[0]), float(a.phi[0]), bool(a.below[0])


# --------------------------------------------------------------------------- grids
@BOUNDED
@given(angle_theta, angle_phi, st.floats(-300.0, 300.0))
def test_from_vector_inverts_to_vector_at_any_length(theta, phi, log_s):
    v = to_vector(theta, phi) * 10.0**log_s
    t2, p2 = from_vector(v)
    assert 0.0 <= t2 <= math.pi and 0.0 <= p2 < TWO_PI
    assert abs(t2 - theta) < 1e-12
    if math.sin(theta) > 1e-11:
        assert circular_gap(p2, phi) < 1e-12
    elif theta < 1e-12:
        assert p2 == 0.0  # along the normal: phi is 0 by convention


@BOUNDED
@given(st.lists(st.floats(-1e-307, 1e-307), min_size=3, max_size=3))
def test_from_vector_on_denormal_and_zero_vectors_stays_in_range(v):
    t, p = from_vector(np.array(v))
    assert np.isfinite(t) and np.isfinite(p)
    assert 0.0 <= t <= math.pi and 0.0 <= p < TWO_PI


@BOUNDED
@given(st.floats(-1e-15, 0.0, exclude_max=True))
def test_phi_just_below_zero_wraps_inside_the_range(eps):
    _, p = from_vector(to_vector(1.0, eps))
    assert 0.0 <= p < TWO_PI


# --------------------------------------------------------------------------- mapping angles
@BOUNDED
@given(frames(), angle_theta, angle_phi, log_scale, st.floats(-10.0, 10.0))
def test_vertex_angles_match_the_reference_at_any_length(frame, theta, phi, log_s, log_n):
    """The kernels at any length of D and N agree with the float64 reference at unit length."""
    n, t, sign = frame
    unit = local_to_world(n, t, sign, to_vector(theta, phi))
    got_t, got_p, below = angles_of(n, t, sign, unit * 10.0**log_s, 10.0**log_n)
    ref_t, ref_p, ref_below = ref_angles(n.tolist(), t.tolist(), sign, unit.tolist())
    assert 0.0 <= got_t <= np.float32(math.pi / 2) and 0.0 <= got_p < TWO_PI
    if abs(theta - math.pi / 2) > 1e-9:  # the horizon itself may round either way
        assert below == ref_below == (theta > math.pi / 2)
    assert abs(got_t - ref_t) < 2e-6
    if not below and math.sin(theta) > 1e-5:
        assert circular_gap(got_p, ref_p) < 2e-6
        assert circular_gap(got_p, phi) < 2e-6


@BOUNDED
@given(frames(), log_scale)
def test_direction_along_the_normal(frame, log_s):
    n, t, sign = frame
    s = 10.0**log_s
    theta, phi, below = angles_of(n, t, sign, n * s)
    assert theta < 1e-7 and phi == 0.0 and not below  # N is unit only to rounding
    theta, phi, below = angles_of(n, t, sign, -n * s)
    assert below and theta == np.float32(math.pi / 2) and phi == 0.0


@BOUNDED
@given(frames(), angle_phi, log_scale)
def test_grazing_direction(frame, phi, log_s):
    n, t, sign = frame
    d = local_to_world(n, t, sign, np.array([math.cos(phi), math.sin(phi), 0.0])) * 10.0**log_s
    theta, got_phi, _ = angles_of(n, t, sign, d)
    assert abs(theta - math.pi / 2) < 1e-6
    assert circular_gap(got_phi, phi) < 2e-6


@BOUNDED
@given(frames(), st.lists(st.floats(-1e-31, 1e-31), min_size=3, max_size=3))
def test_near_zero_and_denormal_directions_give_zero_angles(frame, d):
    """|D| below the kernels' TINY_LENGTH (1e-30) is "no direction": theta = phi = 0."""
    n, t, sign = frame
    assert angles_of(n, t, sign, np.array(d)) == (0.0, 0.0, False)


@BOUNDED
@given(st.lists(st.floats(-1e-300, 1e-300), min_size=3, max_size=3), angle_theta, angle_phi)
def test_degenerate_normal_never_gives_nan(nvec, theta, phi):
    n = np.array(nvec)
    d = to_vector(theta, phi)
    a = surface_angles(n[None], np.array([[1.0, 0, 0]]), np.ones(1), np.zeros(1, np.int64), d[None])
    assert np.isfinite(a.theta).all() and np.isfinite(a.phi).all()
    assert 0.0 <= a.theta[0] <= np.float32(math.pi / 2) and 0.0 <= a.phi[0] < TWO_PI


# --------------------------------------------------------------------------- tangent frames
@st.composite
def degenerate_uv_meshes(draw):
    """A bumpy grid mesh whose UVs are collapsed to points or lines on some faces."""
    k = draw(st.integers(2, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.linspace(0, 1, k + 1), np.linspace(0, 1, k + 1))
    points = np.column_stack([xs.ravel(), ys.ravel(), 0.2 * rng.random(xs.size)])
    idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(),
                  idx[1:, :-1].ravel())  # fmt: skip
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    uv = (points[:, :2] * draw(st.floats(0.01, 100.0)))[faces.ravel()].reshape(-1, 3, 2)
    kinds = draw(
        st.lists(
            st.sampled_from(["keep", "point", "line", "pair", "sliver"]),
            min_size=faces.shape[0],
            max_size=faces.shape[0],
        )
    )
    for f, kind in enumerate(kinds):
        if kind == "point":
            uv[f] = uv[f, 0]
        elif kind == "line":  # exactly collinear, even in float32
            uv[f, :, 1] = uv[f, 0, 1]
        elif kind == "pair":
            uv[f, 1] = uv[f, 0]
        elif kind == "sliver":  # nearly collinear: a usable (if extreme) UV triangle
            du, dv = uv[f, 1] - uv[f, 0]
            uv[f, 2] = 0.5 * (uv[f, 0] + uv[f, 1]) + 1e-3 * np.array([-dv, du])
    degenerate = sum(kind in ("point", "line", "pair") for kind in kinds)
    return points, faces, uv.reshape(-1, 2), degenerate


@FEW
@given(degenerate_uv_meshes())
def test_tangent_frames_on_degenerate_uvs_are_orthonormal(mesh):
    points, faces, corner_uv, degenerate = mesh
    # one wedge per corner, so that collapsing a face's UVs cannot merge wedges
    st_w = corner_uv.astype(np.float32).astype(np.float64)
    wv = faces.ravel().astype(np.int64)
    cw = np.arange(faces.size, dtype=np.int64)
    normals = vertex_normals(points, faces)
    frames_ = tangent_frames(points, faces, normals, st_w, wv, cw)
    assert frames_.degenerate_uv_faces == degenerate
    t = frames_.tangents
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-9)
    assert np.max(np.abs(np.sum(t * normals[wv], axis=1))) < 1e-9
    assert set(np.unique(frames_.signs)) <= {-1.0, 1.0}
    # and the angles computed on such frames stay defined
    a = surface_angles(normals, t, frames_.signs, wv, np.ones_like(points))
    assert np.isfinite(a.phi).all() and (a.phi >= 0).all() and (a.phi < TWO_PI).all()


@FEW
@given(degenerate_uv_meshes())
def test_welded_degenerate_uvs_keep_frames_finite(mesh):
    points, faces, corner_uv, _ = mesh
    st_w, wv, cw = weld_wedges(faces, corner_uv)
    normals = vertex_normals(points, faces)
    t = tangent_frames(points, faces, normals, st_w, wv, cw).tangents
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-9)


# --------------------------------------------------------------------------- analysis weights
distances = st.floats(0.0, 10.0, allow_nan=False, allow_subnormal=True)


@BOUNDED
@given(st.lists(distances, min_size=1, max_size=40))
def test_idw_weights_sum_to_one_without_division_by_zero(d):
    w = idw_weights(np.array(d))
    assert np.isfinite(w).all() and (w >= 0).all()
    assert abs(w.sum() - 1.0) < 1e-12
    on = np.array(d) < ON_SAMPLE
    if on.any():
        assert np.all(w[~on] == 0.0)  # a sample under the query takes all the weight


@BOUNDED
@given(
    st.sampled_from(["coarse", "medium", "paper127", "ubo81"]),
    hemisphere_theta,
    angle_phi,
    st.integers(0, 2**32 - 1),
)
def test_interpolate_direction_weights(name, theta, phi, seed):
    dirs = directions(name)
    avail = np.random.default_rng(seed).random(dirs.shape[0]) < 0.6
    assume(avail.any())
    idx, w = interpolate_direction(dirs, theta, phi, avail)
    assert idx.size >= 1 and avail[idx].all()
    assert np.isfinite(w).all() and (w >= 0).all() and abs(w.sum() - 1.0) < 1e-12


@BOUNDED
@given(st.sampled_from(["coarse", "medium", "paper127", "ubo151"]), st.data())
def test_interpolate_direction_on_a_sample_gives_weight_one(name, data):
    dirs = directions(name)
    i = data.draw(st.integers(0, dirs.shape[0] - 1))
    idx, w = interpolate_direction(dirs, dirs[i, 0], dirs[i, 1])
    assert idx.tolist() == [i] and w.tolist() == [1.0]


@pytest.fixture(scope="module")
def neighbourhoods():
    return {name: Neighbourhood.from_grid(grid(name)) for name in ("coarse", "coarse-light")}


@BOUNDED
@given(st.sampled_from(["coarse", "coarse-light"]), st.integers(0, 2**32 - 1))
def test_condition_supports_use_alive_conditions_and_sum_to_one(neighbourhoods, name, seed):
    nb = neighbourhoods[name]
    rng = np.random.default_rng(seed)
    alive = rng.random(nb.n) < rng.uniform(0.02, 1.0)
    assume(alive.sum() >= 2)
    sup = nb.supports(alive)
    for c in range(nb.n):
        lo, hi = sup.indptr[c], sup.indptr[c + 1]
        assert hi > lo
        nbr, w = sup.nbr[lo:hi], sup.weight[lo:hi].astype(np.float64)
        assert c not in nbr and alive[nbr].all()
        assert np.isfinite(w).all() and (w > 0).all()
        # the neighbour weights sum to 1 once the cosine ratio is divided out
        assert abs(np.sum(w * nb.gain[c] / nb.gain[nbr]) - 1.0) < 1e-6


# --------------------------------------------------------------------------- SAD accumulation
#: texels x channels of one condition: a 1024 x 1024 x 2 block (two million values)
BIG_T = 1024 * 1024 * 2


def residual_reference(X: np.ndarray, c: int, nbr: np.ndarray, w: np.ndarray) -> tuple:
    """float64 sum |d| of d = sum_j w_j X[nbr_j] - X[c], and the sum of the magnitudes."""
    acc = -X[c].astype(np.float64)
    mag = np.abs(X[c]).astype(np.float64)
    for j, wj in zip(nbr, w, strict=True):
        acc += np.float64(wj) * X[j]
        mag += abs(np.float64(wj)) * np.abs(X[j])
    return float(np.abs(acc).sum()), float(mag.sum())


def residuals(X: np.ndarray, nbr: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The kernel: condition 0 interpolated from ``nbr`` with ``w``; returns sum |d|."""
    indptr = np.array([0, nbr.size] + [nbr.size] * (X.shape[0] - 1), np.int64)
    sad = np.zeros(X.shape[0])
    sq = np.zeros(X.shape[0])
    energy = np.zeros(X.shape[0])
    analysis_kernels.residual_sums(X, indptr, nbr.astype(np.int64), w, sad, sq, energy)
    return sad


@pytest.fixture(scope="module")
def big_rows():
    """Three conditions of two million float32 values each (reused across examples)."""
    return np.random.default_rng(7).random((3, BIG_T), dtype=np.float32)


@FEW
@given(
    st.floats(-6.0, 6.0),
    st.floats(0.0, 1.0),
    st.floats(0.05, 0.95),
    st.floats(-0.01, 0.01),
)
def test_sad_over_millions_of_texels_has_bounded_error(big_rows, log_scale_, offset, w1, noise):
    """float32 texels, float64 accumulation: error within a few float32 ulps of the magnitudes.

    ``offset`` lifts every texel (cancellation: the residual shrinks while the
    magnitudes do not) and ``noise`` makes the residual anywhere from tiny to large.
    """
    scale = np.float32(10.0**log_scale_)
    X = big_rows * scale + np.float32(offset) * scale
    X[0] = (w1 * X[1] + (1 - w1) * X[2]) * np.float32(1 + noise)
    X = X.astype(np.float32)
    nbr = np.array([1, 2])
    w = np.array([w1, 1 - w1], np.float32)
    got = residuals(X, nbr, w)[0]
    ref, mag = residual_reference(X, 0, nbr, w)
    eps = float(np.finfo(np.float32).eps)
    assert abs(got - ref) <= 4 * eps * mag
    if ref > 1e-3 * mag:  # a residual that is not mostly cancellation: tight relative error
        assert abs(got - ref) <= 1e-5 * ref


def test_the_sad_bound_catches_a_float32_running_sum(big_rows):
    """The bound above has teeth: summing |d| sequentially in float32 breaks it."""
    X = big_rows
    nbr = np.array([1, 2])
    w = np.array([0.5, 0.5], np.float32)
    ref, mag = residual_reference(X, 0, nbr, w)
    d = np.abs(0.5 * X[1] + 0.5 * X[2] - X[0]).astype(np.float32)
    running = float(np.cumsum(d, dtype=np.float32)[-1])
    eps = float(np.finfo(np.float32).eps)
    assert abs(running - ref) > 4 * eps * mag
    assert abs(residuals(X, nbr, w)[0] - ref) <= 4 * eps * mag


@FEW
@given(st.integers(0, 2**32 - 1), st.floats(-4.0, 4.0))
def test_exact_sad_table_over_long_texel_vectors(seed, log_scale_):
    """The pairwise texel SAD (D = 262144 values per texel) against float64."""
    V = (np.random.default_rng(seed).random((6, 262_144)) * 10.0**log_scale_).astype(np.float32)
    got = analysis_kernels.sad_table(V)
    V64 = V.astype(np.float64)
    ref = np.abs(V64[:, None, :] - V64[None, :, :]).sum(axis=-1)
    np.testing.assert_allclose(got, ref, rtol=2e-7)
    assert np.all(np.diag(got) == 0.0) and np.array_equal(got, got.T)


# --------------------------------------------------------------------------- render weights
@pytest.fixture(scope="module")
def render_methods():
    conditions = grid("coarse").conditions
    return conditions, {name: build_interpolation(name, conditions) for name in INTERPOLATIONS}


@BOUNDED
@given(
    st.sampled_from(sorted(INTERPOLATIONS)),
    st.lists(st.tuples(hemisphere_theta, angle_phi, hemisphere_theta, angle_phi), min_size=1,
             max_size=8),
)  # fmt: skip
def test_render_taps_weights_sum_to_one(render_methods, name, queries):
    conditions, methods = render_methods
    q = np.array(queries)
    idx, w = methods[name].taps(to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])[:, None])
    assert idx.shape == w.shape and idx.shape[:2] == (q.shape[0], 1)
    assert ((idx >= 0) & (idx < conditions.shape[0])).all()
    # cubic's Catmull-Rom lobes go negative (the shading clamps the blend); no other's do
    assert np.isfinite(w).all() and (name.startswith("cubic") or (w >= -1e-12).all())
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-9)


@BOUNDED
@given(st.sampled_from(sorted(INTERPOLATIONS)), st.data())
def test_render_query_on_a_condition_takes_it_alone(render_methods, name, data):
    conditions, methods = render_methods
    c = data.draw(st.integers(0, conditions.shape[0] - 1))
    tv, pv, tl, pl = conditions[c]
    idx, w = methods[name].taps(to_vector(tv, pv)[None], to_vector(tl, pl)[None, None])
    assert w[0, 0][idx[0, 0] == c].sum() == pytest.approx(1.0, abs=1e-9)


# --------------------------------------------------------------------------- HDR ingest
def _hdr_capture(folder, value: float):
    """A one-image capture (ACEScg in, ACEScg working: no conversion) holding ``value``."""
    folder.mkdir(parents=True, exist_ok=True)
    pixels = np.full((4, 4, 3), 0.5, np.float32)
    pixels[1, 2, 0] = value
    write_image(folder / "img.exr", pixels, "ACEScg", "float")
    (folder / "capture.json").write_text(
        '{"schema": "hdt.capture/1", "colorspace": "ACEScg", "images": [{"file": "img.exr",'
        ' "theta_view": 0, "phi_view": 0, "theta_light": 0, "phi_light": 0}]}'
    )
    return folder


HDR_PARAMS = IngestParams(working_space="ACEScg", threads=1, hash_images="stat")


@FEW
@given(st.floats(60000.0, 65520.0, exclude_max=True), st.sampled_from([1.0, -1.0]))
def test_hdr_values_below_the_half_overflow_are_kept(tmp_path_factory, value, sign):
    """Up to 65504 exactly; [65504, 65520) rounds to 65504, as IEEE half rounding does."""
    folder = _hdr_capture(tmp_path_factory.mktemp("hdr"), sign * value)
    out = folder / "s.hdt"
    ingest(folder, out, HDR_PARAMS)
    texels = read_conditions(open_store(out), 0)
    assert texels[1, 2, 0] == np.float32(np.float16(sign * value))
    assert np.isfinite(texels).all() and abs(texels[1, 2, 0]) <= 65504.0


@FEW
@given(st.floats(65520.0, 1e30), st.sampled_from([1.0, -1.0]))
def test_hdr_values_that_overflow_half_are_refused(tmp_path_factory, value, sign):
    folder = _hdr_capture(tmp_path_factory.mktemp("hdr"), sign * value)
    out = folder / "s.hdt"
    with pytest.raises(ImageError, match="float16") as info:
        ingest(folder, out, HDR_PARAMS)
    assert info.value.file.endswith("img.exr") and info.value.field == "pixels"
    assert sorted(p.name for p in folder.iterdir()) == ["capture.json", "img.exr"]


def test_hdr_overflow_is_kept_in_a_float32_store(tmp_path):
    folder = _hdr_capture(tmp_path / "cap", 1e6)
    ingest(folder, tmp_path / "s.hdt", IngestParams(working_space="ACEScg", dtype="float32"))
    assert read_conditions(open_store(tmp_path / "s.hdt"), 0)[1, 2, 0] == np.float32(1e6)
