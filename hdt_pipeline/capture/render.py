"""The procedural BTF: images of a material under any (view, light) condition.

Radiance convention
-------------------
A pixel is the linear Rec.709 radiance leaving the surface towards the view
under a distant light of unit irradiance at normal incidence, so values
include ``cos(theta_light)`` (a white Lambertian plane lit from the normal
reads ``1 / pi``). No cosine of the view angle is applied (radiance, not
flux). The camera is orthographic and the image is rectified to the mean
plane of the relief: pixel ``(row, col)`` shows the first point of the
height field met by the ray through that point of the mean plane.

Model
-----
Per view, each pixel's visible point (parallax and masking by the relief) and
the normal and albedo there; per light, a soft self-shadow map (horizon test
along the light's azimuth); per condition, a Lambert + GGX reflectance with a
fill term for light scattered between fibres (:func:`._kernels.shade`).
Every step is deterministic and continuous in the angles, so the images are
a smooth function of the condition except where the relief occludes itself.

Cost and memory
---------------
Views and lights are factorised (:class:`~hdt_pipeline.grids.Grid`): the
shadow test runs once per distinct light and the ray marching once per
distinct view and batch (batches hold whole views when a view's conditions
fit in one); a condition is then a gather and a reflectance evaluation per
pixel. The shadow maps of all lights are kept (``n_lights * N * N * 4``
bytes: 8 MB for paper127 at 128 px); conditions are rendered in batches of
about :data:`BATCH_BYTES` of output.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator

import numpy as np

from ..errors import ParameterError
from ..grids import Grid, grid_from_conditions, to_vector
from ..params import MAX_SEED, check_range
from ..progress import ProgressFn, report
from . import _kernels
from .materials import MaterialParams, material_params
from .params import MAX_SIZE, MIN_SIZE

#: Largest theta (radians) a view or light may have: just below the horizon.
MAX_THETA = np.radians(89.0)
#: Approximate size of one batch of rendered conditions.
BATCH_BYTES = 48 * 2**20
RADIANCE_CONVENTION = (
    "linear Rec.709 radiance under a distant light of unit irradiance at normal incidence "
    "(values include cos(theta_light)); orthographic view rectified to the mean plane"
)


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A material drawn at one size and seed, in the units the kernels use.

    Attributes
    ----------
    params : MaterialParams
    height : (N, N) float32, pixels
    normal : (N, N, 3) float32, unit normals in the surface frame
    albedo : (N, N, 3) float32
    z_ref : float, mean height (the plane images are rectified to), pixels
    """

    params: MaterialParams
    height: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray
    z_ref: float

    @property
    def size(self) -> int:
        return int(self.height.shape[0])


def check_size(size: int) -> None:
    """Raise :class:`ParameterError` unless ``size`` is an integer in [MIN_SIZE, MAX_SIZE]."""
    check_range("size", size, MIN_SIZE, MAX_SIZE, integer=True)


def check_seed(seed: int) -> None:
    """Raise :class:`ParameterError` unless ``seed`` is a non-negative integer."""
    check_range("seed", seed, 0, MAX_SEED, integer=True)


def normals_from_height(height: np.ndarray) -> np.ndarray:
    """Unit normals of a periodic height field (pixels): (N, N) -> (N, N, 3) float32.

    Central differences; ``u`` runs along columns and ``v`` up the rows.
    """
    h = height.astype(np.float64)
    dh_du = 0.5 * (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1))
    dh_dv = 0.5 * (np.roll(h, 1, axis=0) - np.roll(h, -1, axis=0))
    n = np.stack([-dh_du, -dh_dv, np.ones_like(h)], axis=-1)
    return (n / np.linalg.norm(n, axis=-1, keepdims=True)).astype(np.float32)


def prepare(material: str | MaterialParams, size: int, seed: int = 0) -> Prepared:
    """Draw a material's surface at ``size`` px with ``seed`` (validated)."""
    params = material_params(material)
    check_size(size)
    check_seed(seed)
    surf = params.surface(int(size), np.random.default_rng(int(seed)))
    height = np.ascontiguousarray(surf.height * np.float32(size), dtype=np.float32)
    return Prepared(
        params=params,
        height=height,
        normal=normals_from_height(height),
        albedo=surf.albedo,
        z_ref=float(height.mean(dtype=np.float64)),
    )


def _vectors(directions: np.ndarray) -> np.ndarray:
    """(m, 2) theta, phi -> (m, 3) float64 C-contiguous unit vectors."""
    return np.ascontiguousarray(to_vector(directions[:, 0], directions[:, 1]))


def shadow_maps(prep: Prepared, lights: np.ndarray) -> np.ndarray:
    """Self-shadowing of every texel under each light: (m, 2) radians -> (m, N, N) float32."""
    out = np.empty((lights.shape[0], prep.size, prep.size), np.float32)
    half = 0.5 * np.radians(prep.params.penumbra_deg)
    _kernels.shadow_maps(prep.height, _vectors(lights), half, out)
    return out


def view_maps(prep: Prepared, views: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Visible points and what is there, per view: (m, 2) radians ->

    hit (m, N, N, 2), normal (m, N, N, 3), albedo (m, N, N, 3), all float32.
    """
    m, n = views.shape[0], prep.size
    hit = np.empty((m, n, n, 2), np.float32)
    normal = np.empty((m, n, n, 3), np.float32)
    albedo = np.empty((m, n, n, 3), np.float32)
    _kernels.view_maps(
        prep.height, prep.normal, prep.albedo, _vectors(views), prep.z_ref, hit, normal, albedo
    )
    return hit, normal, albedo


def check_conditions(conditions: np.ndarray, where: str = "conditions") -> np.ndarray:
    """Validated (n, 4) float64 radians: finite, theta in [0, 89 deg]."""
    c = np.asarray(conditions, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 4 or c.shape[0] == 0:
        raise ParameterError(where, f"expected an (n, 4) array of angles, got shape {c.shape}")
    if not np.isfinite(c).all():
        raise ParameterError(where, "angles must be finite")
    theta = c[:, [0, 2]]
    if theta.min() < 0.0 or theta.max() > MAX_THETA:
        raise ParameterError(where, "theta must lie in [0, 89] degrees (radians in code)")
    return c


def batch_conditions(size: int) -> int:
    """How many conditions of ``size`` px make one batch (at least 1)."""
    return max(1, BATCH_BYTES // (size * size * 3 * 4))


@dataclasses.dataclass(frozen=True)
class Scene:
    """A material ready to be rendered under the conditions of a grid.

    Attributes
    ----------
    prep : Prepared
    grid : Grid
    shadows : (n_lights, N, N) float32, self-shadowing per light of ``grid``
    """

    prep: Prepared
    grid: Grid
    shadows: np.ndarray


def build_scene(material: str | MaterialParams, grid: Grid, size: int, seed: int = 0) -> Scene:
    """Draw the material and compute the shadow maps of every light of ``grid``."""
    check_conditions(grid.conditions)
    prep = prepare(material, size, seed)
    return Scene(prep=prep, grid=grid, shadows=shadow_maps(prep, grid.lights))


def render_batch(scene: Scene, index: np.ndarray) -> np.ndarray:
    """Images of some conditions of the scene's grid.

    Parameters
    ----------
    index : (k,) int, condition rows of ``scene.grid`` (any order; best grouped by view)

    Returns
    -------
    (k, N, N, 3) float32
    """
    g, p, n = scene.grid, scene.prep.params, scene.prep.size
    index = np.asarray(index, dtype=np.int64)
    vidx = g.view_index[index]
    lidx = g.light_index[index]
    needed, slot = np.unique(vidx, return_inverse=True)
    hit, normal, albedo = view_maps(scene.prep, g.views[needed])
    out = np.empty((index.size, n, n, 3), np.float32)
    _kernels.shade(
        slot.astype(np.int64).ravel(),
        lidx.astype(np.int64),
        _vectors(g.views[vidx]),
        _vectors(g.lights[lidx]),
        hit,
        normal,
        albedo,
        scene.shadows,
        p.roughness,
        p.specular,
        p.fill,
        out,
    )
    return out


def batches(grid: Grid, size: int) -> list[np.ndarray]:
    """Condition rows of ``grid`` in view order, cut into batches of :func:`batch_conditions`.

    A batch never mixes more views than it must: cuts fall on view boundaries
    when a view's conditions fit in one batch.
    """
    order = np.argsort(grid.view_index, kind="stable")
    step = batch_conditions(size)
    per_view = np.bincount(grid.view_index, minlength=grid.views.shape[0])
    if per_view.max() <= step:  # whole views per batch
        views_per_batch = max(1, step // int(per_view.max()))
        bounds = np.concatenate([[0], np.cumsum(per_view)])[::views_per_batch]
        bounds = np.unique(np.append(bounds, grid.n))
        return [order[a:b] for a, b in itertools.pairwise(bounds)]
    return [order[a : a + step] for a in range(0, grid.n, step)]


def iter_render(
    material: str | MaterialParams,
    grid: Grid,
    size: int,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Render every condition of ``grid`` in batches, in view order.

    Yields
    ------
    index : (k,) int64, condition rows of ``grid``
    images : (k, N, N, 3) float32, the radiance images of those conditions
    (a fresh array per batch).
    """
    scene = build_scene(material, grid, size, seed)
    done = 0
    report(progress, 0, grid.n, "render")
    for index in batches(grid, scene.prep.size):
        images = render_batch(scene, index)
        done += index.size
        report(progress, done, grid.n, "render")
        yield index, images


def render_conditions(
    material: str,
    conditions: np.ndarray,
    size: int,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> np.ndarray:
    """The oracle: images of ``material`` under arbitrary conditions, on or off a grid.

    Parameters
    ----------
    material : str, a name of :data:`~hdt_pipeline.capture.MATERIALS`
        (or a :class:`~hdt_pipeline.capture.materials.MaterialParams`)
    conditions : (n, 4) float radians ``(theta_view, phi_view, theta_light, phi_light)``,
        theta in [0, 89 deg]
    size : int in [8, 1024], image width = height in pixels
    seed : int >= 0, varies the random details of the pattern
    progress : optional callback ``(done, total, message)``

    Returns
    -------
    (n, size, size, 3) float32 linear Rec.709 radiance (see the module
    docstring), finite and non-negative; row 0 is the top of the image.
    Conditions within 1e-4 degrees of each other share their direction.
    """
    c = check_conditions(conditions)
    check_size(size)
    grid = grid_from_conditions(c, name="oracle")
    out = np.empty((grid.n, int(size), int(size), 3), np.float32)
    for index, images in iter_render(material, grid, size, seed, progress):
        out[index] = images
    return out
