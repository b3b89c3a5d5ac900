"""Builders for the render tests: test stores and small USD assets that follow the
asset contract (``schemas/usd/README.md``), written here with pxr so that the
renderer's tests control every input exactly. No tests in this module."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.render import write_obj
from hdt_pipeline.asset import contract
from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.colour_names import LINEAR_REC709
from hdt_pipeline.grids import grid, to_vector
from hdt_pipeline.lookup.local_frame import local_angles, local_frame, unit

#: The analytic test BTF's spatial pattern frequencies (cycles per tile).
PATTERN = ((1, 0), (0, 2), (1, 1))


def analytic_btf(conditions: np.ndarray, size: int) -> np.ndarray:
    """A smooth BTF for tests: (n, size, size, 3) float32.

    A periodic colour pattern times ``cos(theta_l)`` times a smooth function of
    the view and light vectors (a broad lobe around the mirror direction), so it
    is continuous in every angle and interpolation errors shrink with density.
    """
    c = np.asarray(conditions, dtype=np.float64)
    v = to_vector(c[:, 0], c[:, 1])
    l = to_vector(c[:, 2], c[:, 3])
    mirror = l * np.array([-1.0, -1.0, 1.0])
    lobe = 0.5 + 0.5 * np.sum(v * mirror, axis=1)  # in [0, 1]
    angular = np.cos(c[:, 2]) * (0.35 + 0.4 * lobe**2 + 0.1 * v[:, 0])
    u = (np.arange(size) + 0.5) / size
    uu, vv = np.meshgrid(u, 1.0 - u)  # row 0 = top = t near 1
    pattern = np.stack(
        [0.55 + 0.35 * np.cos(2 * np.pi * (a * uu + b * vv)) for a, b in PATTERN], axis=-1
    )
    return (angular[:, None, None, None] * pattern[None]).astype(np.float32)


def make_store(
    path: Path, conditions: np.ndarray | str, size: int, btf=analytic_btf, dtype: str = "float32"
) -> Path:
    """A store holding ``btf(conditions, size)``; ``conditions`` a grid name or (n, 4)."""
    cond = grid(conditions).conditions if isinstance(conditions, str) else conditions
    return store_from_texels(path, conditions, btf(np.asarray(cond), size), dtype=dtype)


# --------------------------------------------------------------------------- meshes
def quad(center=(0.0, 0.0, 0.0), size=1.0, tiles=1.0):
    """A square in the z = c plane facing +Z: points (4, 3), faces (1, 4), st (4, 2)."""
    h = 0.5 * size
    pts = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], float) + center
    st = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * tiles
    return pts, np.array([[0, 1, 2, 3]]), st


def corner_tangents(points, faces, st, normals):
    """Per-face tangents along +s (UV gradient) at each corner: (F, k, 3), signs (F, k)."""
    p = points[faces[:, :3]]
    uv = st[faces[:, :3]]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    det = np.where(np.abs(det) > 1e-20, det, 1.0)
    t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / det[:, None]
    b = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / det[:, None]
    k = faces.shape[1]
    n = normals[faces]
    tt = np.repeat(t[:, None], k, axis=1)
    tt = unit(tt - np.sum(tt * n, -1, keepdims=True) * n)
    sign = np.sign(np.sum(np.cross(n, tt) * b[:, None], -1))
    return tt, np.where(sign < 0, -1.0, 1.0)


# --------------------------------------------------------------------------- assets
def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world (4, 4), column-vector convention, looking along local -Z."""
    eye, target, up = (np.asarray(x, float) for x in (eye, target, up))
    back = unit(eye - target)
    right = unit(np.cross(up, back))
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(back, right), back, eye
    return m


def write_asset(
    path: Path,
    store: Path,
    points: np.ndarray,
    faces: np.ndarray,
    st: np.ndarray,
    *,
    eye,
    target,
    vfov_deg: float = 30.0,
    lights=(("distant", (0.0, 0.0, 1.0), 1.0),),
    normals: np.ndarray | None = None,
    up=(0.0, 1.0, 0.0),
    camera: bool = True,
    clipping=(0.01, 1000.0),
    synthesis: str = "none",
) -> Path:
    """Write an asset following the contract; angle primvars from the exact geometry.

    ``lights``: (kind, vector, intensity) with kind "distant" (vector = direction
    towards the light) or "sphere" (vector = position). ``st`` is per vertex.
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

    import hdt_pipeline  # noqa: F401  (registers HdtMaterialAPI before pxr loads)

    points = np.asarray(points, float)
    faces = np.asarray(faces)
    if normals is None:
        e = np.cross(
            points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]]
        )
        normals = np.zeros_like(points)
        for k in range(faces.shape[1]):
            np.add.at(normals, faces[:, k], e)
    normals = unit(np.asarray(normals, float))
    tangents, signs = corner_tangents(points, faces, st, normals)
    eye = np.asarray(eye, float)

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Asset")
    stage.SetDefaultPrim(root.GetPrim())
    for scope in ("geo", "mtl", "scene"):
        UsdGeom.Scope.Define(stage, f"/Asset/{scope}")
    mesh = UsdGeom.Mesh.Define(stage, "/Asset/geo/mesh")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([faces.shape[1]] * faces.shape[0]))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(faces.ravel().tolist()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    api = UsdGeom.PrimvarsAPI(mesh)
    n_corners = faces.size
    corner_idx = Vt.IntArray(list(range(n_corners)))

    def fv(name, type_name, values, indexed=True):
        pv = api.CreatePrimvar(name, type_name, UsdGeom.Tokens.faceVarying)
        pv.Set(values)
        if indexed:
            pv.SetIndices(corner_idx)
        return pv

    fv(
        contract.ST,
        Sdf.ValueTypeNames.TexCoord2fArray,
        Vt.Vec2fArray.FromNumpy(st[faces.ravel()].astype(np.float32)),
    )
    fv(
        contract.TANGENTS,
        Sdf.ValueTypeNames.Float3Array,
        Vt.Vec3fArray.FromNumpy(tangents.reshape(-1, 3).astype(np.float32)),
    )
    fv(
        contract.TANGENT_SIGNS,
        Sdf.ValueTypeNames.FloatArray,
        Vt.FloatArray(signs.ravel().astype(np.float32).tolist()),
    )

    corner_pts = points[faces.ravel()]
    frame = local_frame(normals[faces.ravel()], tangents.reshape(-1, 3), signs.ravel())
    dirs = [("View", unit(eye - corner_pts))]
    for i, (kind, vec, _) in enumerate(lights):
        vec = np.asarray(vec, float)
        d = (
            np.broadcast_to(unit(vec), corner_pts.shape)
            if kind == "distant"
            else unit(vec - corner_pts)
        )
        dirs.append((f"Light{i}", d))
    for name, d in dirs:
        theta, phi = local_angles(d, frame)
        below = theta > np.pi / 2
        theta_v = np.zeros(points.shape[0])
        theta_v[faces.ravel()] = np.minimum(theta, np.pi / 2)  # vertex: same at every corner
        pv = api.CreatePrimvar(
            f"hdt:theta{name}", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
        )
        pv.Set(Vt.FloatArray(theta_v.astype(np.float32).tolist()))
        fv(
            f"hdt:phi{name}",
            Sdf.ValueTypeNames.FloatArray,
            Vt.FloatArray(phi.astype(np.float32).tolist()),
        )
        fv(
            f"hdt:belowHorizon{name}",
            Sdf.ValueTypeNames.UCharArray,
            Vt.UCharArray(below.astype(np.uint8).tolist()),
            indexed=False,
        )

    mat = UsdShade.Material.Define(stage, "/Asset/mtl/hdt")
    prim = mat.GetPrim()
    prim.AddAppliedSchema("HdtMaterialAPI")
    rel = Path(store).resolve().relative_to(Path(path).resolve().parent)
    prim.CreateAttribute("hdt:store", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(str(rel)))
    prim.CreateAttribute("hdt:synthesis", Sdf.ValueTypeNames.String).Set(synthesis)
    prim.CreateAttribute("hdt:tileSize", Sdf.ValueTypeNames.Float).Set(1.0)
    prim.CreateAttribute("hdt:workingColorSpace", Sdf.ValueTypeNames.Token).Set(LINEAR_REC709)
    prim.CreateAttribute("hdt:lightCount", Sdf.ValueTypeNames.Int).Set(len(lights))
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)

    if camera:
        cam = UsdGeom.Camera.Define(stage, "/Asset/scene/camera")
        aperture = 20.955
        cam.CreateVerticalApertureAttr(aperture)
        cam.CreateHorizontalApertureAttr(aperture)
        cam.CreateFocalLengthAttr(0.5 * aperture / np.tan(np.radians(vfov_deg) / 2))
        cam.CreateClippingRangeAttr(Gf.Vec2f(*clipping))
        m = look_at(eye, target, up)
        cam.AddTransformOp().Set(Gf.Matrix4d(m.T.tolist()))
    for i, (kind, vec, intensity) in enumerate(lights):
        where = f"/Asset/scene/light{i}"
        if kind == "distant":
            light = UsdLux.DistantLight.Define(stage, where)
            v = unit(np.asarray(vec, float))
            m = look_at(v, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0) if abs(v[1]) < 0.99 else (1, 0, 0))
            m[:3, 3] = 0.0
            light.AddTransformOp().Set(Gf.Matrix4d(m.T.tolist()))
        else:
            light = UsdLux.SphereLight.Define(stage, where)
            light.AddTranslateOp().Set(Gf.Vec3d(*map(float, vec)))
        light.CreateIntensityAttr(float(intensity))
        light.GetPrim().CreateAttribute("hdt:lightIndex", Sdf.ValueTypeNames.Int).Set(i)
    stage.GetRootLayer().Save()
    return path


def drape_obj(path: Path, n: int = 48, tiles: float = 2.0) -> Path:
    """A cloth draped over a ball (a bump with radial folds), Y up, as an OBJ with UVs."""
    u = np.linspace(-1.0, 1.0, n + 1)
    xx, zz = np.meshgrid(u, u)
    rho, ang = np.hypot(xx, zz), np.arctan2(zz, xx)
    skirt = np.clip((rho - 0.35) / 0.65, 0.0, 1.0)
    yy = 0.6 * np.exp(-1.5 * (rho / 0.6) ** 2) + 0.07 * np.sin(7 * ang) * skirt**2
    pts = np.stack([xx, yy, zz], -1).reshape(-1, 3)
    st = np.stack([(xx + 1) / 2 * tiles, (1 - zz) / 2 * tiles], -1).reshape(-1, 2)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return write_obj(path, pts, faces, st)
