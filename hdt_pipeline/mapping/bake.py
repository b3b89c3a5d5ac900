"""Bake the BTF an asset's camera and lights see into a texture in UV space.

Per texel of the bake (which covers the st rectangle of the mesh, row 0 at
the top = the largest t):

1. the UV triangle covering the texel centre and its barycentric weights;
2. the per-corner view and light directions (rebuilt from the corners'
   theta, phi in the local frame) interpolated over the triangle, so phi
   never wraps through 0 wrongly;
3. the nearest condition of the store (nearest (view, light) pair, the
   squared chord distances of view and light added);
4. the tile texel ``row = (1 - frac(t)) * H``, ``col = frac(s) * W`` of the
   synthesis, gathered through its source map into the exemplar;
5. the sum over lights of irradiance (intensity, or intensity / d^2 for a
   sphere light, interpolated) times that texel; a light below the horizon
   adds nothing.

Texels no triangle covers are filled from the nearest covered texel within
``GUTTER`` pixels (so mip-mapping does not bleed black into the charts),
then left black.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from ..errors import MeshError
from ..grids import from_vector, to_vector
from ..progress import ProgressFn, report
from ..store import Store, read_conditions
from ..tiles import source_map
from . import _kernels
from .angles import DirectionAngles

#: pixels of dilation around the charts
GUTTER = 4
#: conditions read from the store at once
CONDITION_BATCH = 32


@dataclasses.dataclass(frozen=True)
class BakeInputs:
    """What a bake needs of an asset.

    Attributes
    ----------
    points : (V, 3) float; faces : (F, 3) int
    st : (W, 2) float wedge texture coordinates (tile units)
    corner_wedge : (F * 3,) int; wedge_vertex : (W,) int
    view : DirectionAngles of the camera (one time sample)
    lights : list of DirectionAngles, one per light
    irradiance : list of (V,) float, one per light
    """

    points: np.ndarray
    faces: np.ndarray
    st: np.ndarray
    corner_wedge: np.ndarray
    wedge_vertex: np.ndarray
    view: DirectionAngles
    lights: list[DirectionAngles]
    irradiance: list[np.ndarray]


def bake_shape(st: np.ndarray, size: int) -> tuple[int, int]:
    """(height, width) of a bake of the st rectangle: its longer side gets ``size`` pixels."""
    span = np.maximum(st.max(axis=0) - st.min(axis=0), 1e-12)
    if span[0] >= span[1]:
        return max(1, round(size * span[1] / span[0])), size
    return size, max(1, round(size * span[0] / span[1]))


def bake_texture(
    inputs: BakeInputs,
    store: Store,
    synthesis: str | None,
    size: int,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, dict]:
    """The baked texture and what it covers.

    Returns
    -------
    pixels : (H, W, C) float32 in the store's working colour space, row 0 = top
    info : dict with ``st_lo``, ``st_hi`` (the covered st rectangle), ``width``,
        ``height``, ``coverage`` (fraction of texels on a triangle),
        ``conditions_used`` and ``seconds``
    """
    t0 = time.perf_counter()
    st = np.asarray(inputs.st, dtype=np.float64)
    lo, hi = st.min(axis=0), st.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    height, width = bake_shape(st, size)
    corner_st = st[inputs.corner_wedge].reshape(-1, 3, 2)
    corner_xy = np.empty_like(corner_st)
    corner_xy[..., 0] = (corner_st[..., 0] - lo[0]) / span[0] * width
    corner_xy[..., 1] = (hi[1] - corner_st[..., 1]) / span[1] * height
    face, bary = _kernels.rasterize(np.ascontiguousarray(corner_xy), width, height)
    pix = np.flatnonzero(face.ravel() >= 0)
    f = face.ravel()[pix].astype(np.int64)
    b = bary.reshape(-1, 3)[pix].astype(np.float64)
    rows, cols = np.divmod(pix, width)

    # tile texel of each bake texel, through the source map into the exemplar
    smap = source_map(store, synthesis)
    tile_h, tile_w = smap.shape[:2]
    s = lo[0] + (cols + 0.5) / width * span[0]
    t = hi[1] - (rows + 0.5) / height * span[1]
    tile_row = np.floor((1.0 - (t - np.floor(t))) * tile_h).astype(np.int64) % tile_h
    tile_col = np.floor((s - np.floor(s)) * tile_w).astype(np.int64) % tile_w
    ex = smap[tile_row, tile_col]

    corners_w = inputs.corner_wedge.reshape(-1, 3)[f]  # (P, 3) wedges
    corners_v = inputs.wedge_vertex[corners_w]  # (P, 3) vertices
    view_dir = _interpolate_direction(inputs.view, corners_v, corners_w, b)
    tree = cKDTree(_condition_vectors(store.conditions))
    channels = store.shape[2]
    out = np.zeros((pix.size, channels), dtype=np.float64)
    used: set[int] = set()
    for i, (light, irr) in enumerate(zip(inputs.lights, inputs.irradiance, strict=True)):
        light_dir = _interpolate_direction(light, corners_v, corners_w, b)
        lit = np.where(light.below, 0.0, np.asarray(irr, dtype=np.float64))
        weight = np.sum(lit[corners_v] * b, axis=1)
        _, cond = tree.query(np.concatenate([view_dir, light_dir], axis=1))
        cond = np.asarray(cond, dtype=np.int64)
        _accumulate(out, store, cond, weight, ex, progress, i, len(inputs.lights))
        used.update(np.unique(cond).tolist())

    image = np.zeros((height * width, channels), dtype=np.float32)
    image[pix] = out.astype(np.float32)
    image = _dilate(image.reshape(height, width, channels), face >= 0)
    info = {
        "st_lo": [float(x) for x in lo],
        "st_hi": [float(x) for x in hi],
        "width": width,
        "height": height,
        "coverage": float(pix.size / (width * height)),
        "conditions_used": len(used),
        "seconds": time.perf_counter() - t0,
    }
    return image, info


def _condition_vectors(conditions: np.ndarray) -> np.ndarray:
    """(n, 6) unit view and light vectors of the store's conditions."""
    c = np.asarray(conditions, dtype=np.float64)
    return np.concatenate([to_vector(c[:, 0], c[:, 1]), to_vector(c[:, 2], c[:, 3])], axis=1)


def _interpolate_direction(
    a: DirectionAngles, corners_v: np.ndarray, corners_w: np.ndarray, bary: np.ndarray
) -> np.ndarray:
    """(P, 3) unit local directions: the corners' directions blended by ``bary``."""
    vec = to_vector(a.theta[corners_v], a.phi[corners_w])  # (P, 3, 3)
    d = np.einsum("pk,pkj->pj", bary, vec)
    theta, phi = from_vector(d)
    return to_vector(theta, phi)


def _accumulate(out, store, cond, weight, ex, progress, light, n_lights) -> None:
    """out[p] += weight[p] * texels[cond[p], ex[p, 0], ex[p, 1]], conditions read in batches."""
    order = np.argsort(cond, kind="stable")
    unique, starts = np.unique(cond[order], return_index=True)
    bounds = np.append(starts, cond.size)
    for k in range(0, unique.size, CONDITION_BATCH):
        batch = unique[k : k + CONDITION_BATCH]
        block = read_conditions(store, batch)
        for j in range(batch.size):
            sel = order[bounds[k + j] : bounds[k + j + 1]]
            texel = block[j][ex[sel, 0], ex[sel, 1]].astype(np.float64)
            out[sel] += weight[sel, None] * texel
        report(
            progress,
            light * unique.size + min(k + CONDITION_BATCH, unique.size),
            n_lights * unique.size,
            "bake",
        )


def _dilate(image: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Copy the nearest covered texel into uncovered texels within GUTTER pixels."""
    if covered.all() or not covered.any():
        return image
    dist, (ri, ci) = distance_transform_edt(~covered, return_indices=True)
    fill = (~covered) & (dist <= GUTTER)
    image[fill] = image[ri[fill], ci[fill]]
    return image


# --------------------------------------------------------------------------- from an asset
def read_bake_inputs(
    asset_path: str | Path, time_code: float | None = None
) -> tuple[BakeInputs, dict]:
    """Read what :func:`bake_texture` needs from an asset written by ``hdt map``.

    Parameters
    ----------
    time_code : the time to read the view angles at (None: the default value,
        which is the first sample of an animated camera)

    Returns
    -------
    inputs : BakeInputs
    material : dict with ``store`` (absolute Path), ``synthesis``, ``working``

    Raises
    ------
    MeshError : not an hdt asset (missing mesh, primvars or material attributes).
    """
    from pxr import Usd, UsdGeom

    from .meshio import triangulate
    from .scene import read_scene
    from .usd_writer import MATERIAL, MESH

    asset_path = Path(asset_path)
    if not asset_path.is_file():
        raise MeshError(str(asset_path), "asset not found")
    try:
        stage = Usd.Stage.Open(str(asset_path))
    except Exception as exc:  # Tf.ErrorException
        raise MeshError(str(asset_path), f"cannot open USD asset: {str(exc).strip()}") from None
    prim = stage.GetPrimAtPath(MESH)
    mat = stage.GetPrimAtPath(MATERIAL)
    if not prim or not prim.IsA(UsdGeom.Mesh) or not mat:
        raise MeshError(str(asset_path), f"not an hdt asset: no {MESH} mesh or {MATERIAL}")
    code = Usd.TimeCode.Default() if time_code is None else Usd.TimeCode(time_code)
    mesh = UsdGeom.Mesh(prim)
    api = UsdGeom.PrimvarsAPI(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
    tri = triangulate(counts, indices)
    faces = indices[tri]

    default = Usd.TimeCode.Default()

    def primvar(name: str, at=default):
        pv = api.GetPrimvar(name)
        if not pv or not pv.HasValue():
            raise MeshError(str(asset_path), "missing primvar", field=f"primvars:{name}")
        return np.asarray(pv.Get(at)), pv

    st, st_pv = primvar("st")
    corner_wedge_poly = np.asarray(st_pv.GetIndices(), dtype=np.int64)
    if corner_wedge_poly.size != indices.size:
        raise MeshError(str(asset_path), "st must be face-varying and indexed", field="primvars:st")
    corner_wedge = corner_wedge_poly[tri].ravel()
    wedge_vertex = np.zeros(st.shape[0], dtype=np.int64)
    wedge_vertex[corner_wedge] = faces.ravel()

    def angles(suffix: str, at) -> DirectionAngles:
        theta, _ = primvar(f"hdt:theta{suffix}", at)
        phi, _ = primvar(f"hdt:phi{suffix}", at)
        below_w, _ = primvar(f"hdt:belowHorizon{suffix}", at)
        below = np.zeros(theta.shape[0], dtype=bool)
        below[wedge_vertex] = below_w.astype(bool)
        return DirectionAngles(theta.astype(np.float32), phi.astype(np.float32), below)

    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    _, lights, _ = read_scene(asset_path)
    n_lights = int(mat.GetAttribute("hdt:lightCount").Get() or 0)
    if n_lights != len(lights) or n_lights == 0:
        raise MeshError(
            str(asset_path),
            f"hdt:lightCount is {n_lights} but the scene has {len(lights)} light(s)",
            field="hdt:lightCount",
        )
    inputs = BakeInputs(
        points=points,
        faces=faces,
        st=st.astype(np.float64),
        corner_wedge=corner_wedge,
        wedge_vertex=wedge_vertex,
        view=angles("View", code),
        lights=[angles(f"Light{i}", default) for i in range(n_lights)],
        irradiance=[light.irradiance(points) for light in lights],
    )
    store_attr = mat.GetAttribute("hdt:store").Get()
    store_rel = store_attr.path if store_attr is not None else ""
    if not store_rel:
        raise MeshError(str(asset_path), "material has no store", field="hdt:store")
    material = {
        "store": (asset_path.parent / store_rel).resolve(),
        "synthesis": str(mat.GetAttribute("hdt:synthesis").Get()),
        "working": str(mat.GetAttribute("hdt:workingColorSpace").Get()),
    }
    return inputs, material
