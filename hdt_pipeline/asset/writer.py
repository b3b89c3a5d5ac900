"""Write the OpenUSD asset: layout, mesh with angle primvars, HdtMaterialAPI material, scene.

The one asset writer. The layout and every name are those of :mod:`.contract`
(``schemas/usd/README.md``), which :mod:`.reader` reads. The layer is written to
a hidden temporary sibling and renamed into place.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

from .. import atomic
from ..colour import interop_id
from . import contract as C
from .description import DirectionAngles
from .scene import Camera, Light, frame_towards

#: film height of the written camera (mm, USD's default); focalLength gives the fov
VERTICAL_APERTURE = 20.955


@dataclasses.dataclass(frozen=True)
class AssetGeometry:
    """The mapped mesh.

    Attributes
    ----------
    points : (V, 3) float; faces : (F, 3) int; normals : (V, 3) float unit
    st : (W, 2) float, wedge texture coordinates in tile units
    corner_wedge : (F * 3,) int, the wedge of each face corner (the primvars' indices)
    wedge_vertex : (W,) int
    tangents : (W, 3) float unit; signs : (W,) float +1/-1
    """

    points: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    st: np.ndarray
    corner_wedge: np.ndarray
    wedge_vertex: np.ndarray
    tangents: np.ndarray
    signs: np.ndarray


@dataclasses.dataclass(frozen=True)
class MaterialInfo:
    """What the material records.

    Attributes
    ----------
    store : str, the store path relative to the asset's folder
    synthesis : str, synthesis name or "none"
    tile_size : float, world units per tile (per unit of st)
    working_colorspace : str, OCIO name of the texels' colour space
    texture : str, the baked texture's path relative to the asset's folder
    st_lo, st_hi : (2,) float, the st rectangle the baked texture covers
    """

    store: str
    synthesis: str
    tile_size: float
    working_colorspace: str
    texture: str
    st_lo: tuple[float, float]
    st_hi: tuple[float, float]


def relative_asset_path(target: Path, layer_dir: Path) -> str:
    """``target`` relative to ``layer_dir`` as a USD anchored path ("./x" or "../x")."""
    rel = os.path.relpath(Path(target).resolve(), Path(layer_dir).resolve()).replace(os.sep, "/")
    return rel if rel.startswith("../") else f"./{rel}"


def write_asset(
    out_path: str | Path,
    geometry: AssetGeometry,
    view: list[DirectionAngles],
    lights: list[DirectionAngles],
    camera: Camera,
    scene_lights: tuple[Light, ...],
    material: MaterialInfo,
    meters_per_unit: float = 1.0,
) -> Path:
    """Write the asset layer atomically.

    Parameters
    ----------
    view : one DirectionAngles per camera time sample (one if static)
    lights : one DirectionAngles per light, in the order of ``scene_lights``
    """
    out_path = Path(out_path)
    with atomic.writing(out_path) as tmp:
        stage = Usd.Stage.CreateNew(str(tmp))
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, float(meters_per_unit))
        root = UsdGeom.Xform.Define(stage, C.ROOT)
        stage.SetDefaultPrim(root.GetPrim())
        Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)
        for scope in C.SCOPES:
            UsdGeom.Scope.Define(stage, scope)
        if camera.animated:
            stage.SetStartTimeCode(camera.times[0])
            stage.SetEndTimeCode(camera.times[-1])
        mesh = _write_mesh(stage, geometry)
        _write_angles(mesh, geometry, view, lights, camera)
        mat = _write_material(stage, material, len(scene_lights))
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
        _write_camera(stage, camera, geometry.points)
        _write_lights(stage, scene_lights)
        stage.GetRootLayer().Save()
        del stage
    return out_path


def _write_mesh(stage, g: AssetGeometry):
    mesh = UsdGeom.Mesh.Define(stage, C.MESH)
    pts = np.asarray(g.points, dtype=np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(axis=0), pts.max(axis=0)])))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(g.faces.shape[0], 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(g.faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(g.normals, dtype=np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)

    idx = Vt.IntArray.FromNumpy(np.asarray(g.corner_wedge, dtype=np.int32))
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    fv = UsdGeom.Tokens.faceVarying
    st = api.CreatePrimvar(C.ST, Sdf.ValueTypeNames.TexCoord2fArray, fv)
    st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(g.st, dtype=np.float32)))
    st.SetIndices(idx)
    tan = api.CreatePrimvar(C.TANGENTS, Sdf.ValueTypeNames.Float3Array, fv)
    tan.Set(Vt.Vec3fArray.FromNumpy(np.asarray(g.tangents, dtype=np.float32)))
    tan.SetIndices(idx)
    sign = api.CreatePrimvar(C.TANGENT_SIGNS, Sdf.ValueTypeNames.FloatArray, fv)
    sign.Set(Vt.FloatArray.FromNumpy(np.asarray(g.signs, dtype=np.float32)))
    sign.SetIndices(idx)
    return mesh


def _write_angles(mesh, g: AssetGeometry, view, lights, camera: Camera) -> None:
    """theta (vertex), phi and below-horizon (face-varying) primvars of every direction."""
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    idx = Vt.IntArray.FromNumpy(np.asarray(g.corner_wedge, dtype=np.int32))
    fv, vx = UsdGeom.Tokens.faceVarying, UsdGeom.Tokens.vertex

    def write(name: str, samples: list[DirectionAngles], times: tuple[float, ...]) -> None:
        theta = api.CreatePrimvar(C.theta(name), Sdf.ValueTypeNames.FloatArray, vx)
        phi = api.CreatePrimvar(C.phi(name), Sdf.ValueTypeNames.FloatArray, fv)
        below = api.CreatePrimvar(C.below_horizon(name), Sdf.ValueTypeNames.BoolArray, fv)
        phi.SetIndices(idx)  # the flags are written flat: C.below_horizon
        codes = [Usd.TimeCode.Default()] + [Usd.TimeCode(t) for t in times]
        values = [samples[0], *samples] if times else samples
        for code, a in zip(codes, values, strict=True):
            theta.Set(Vt.FloatArray.FromNumpy(np.asarray(a.theta, dtype=np.float32)), code)
            phi.Set(Vt.FloatArray.FromNumpy(np.asarray(a.phi, dtype=np.float32)), code)
            corner = np.asarray(a.below)[g.wedge_vertex][g.corner_wedge]
            below.Set(Vt.BoolArray.FromNumpy(np.ascontiguousarray(corner, dtype=bool)), code)

    write(C.VIEW, view, camera.times if camera.animated else ())
    for i, a in enumerate(lights):
        write(C.light_direction(i), [a], ())


def _write_material(stage, m: MaterialInfo, light_count: int):
    mat = UsdShade.Material.Define(stage, C.MATERIAL)
    prim = mat.GetPrim()
    prim.ApplyAPI(C.API_SCHEMA)
    prim.GetAttribute(C.STORE).Set(Sdf.AssetPath(m.store))
    prim.GetAttribute(C.SYNTHESIS).Set(m.synthesis)
    prim.GetAttribute(C.TILE_SIZE).Set(float(m.tile_size))
    prim.GetAttribute(C.WORKING_COLORSPACE).Set(m.working_colorspace)
    prim.GetAttribute(C.LIGHT_COUNT).Set(int(light_count))

    f2, f3 = Sdf.ValueTypeNames.Float2, Sdf.ValueTypeNames.Float3
    reader = UsdShade.Shader.Define(stage, f"{C.MATERIAL}/{C.ST_READER}")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set(C.ST)
    reader.CreateOutput("result", f2)

    lo = np.asarray(m.st_lo, dtype=np.float64)
    span = np.maximum(np.asarray(m.st_hi, dtype=np.float64) - lo, 1e-12)
    xform = UsdShade.Shader.Define(stage, f"{C.MATERIAL}/{C.ST_TO_TEXTURE}")
    xform.CreateIdAttr("UsdTransform2d")
    xform.CreateInput("in", f2).ConnectToSource(reader.ConnectableAPI(), "result")
    xform.CreateInput("scale", f2).Set(tuple(float(x) for x in 1.0 / span))
    xform.CreateInput("translation", f2).Set(tuple(float(x) for x in -lo / span))
    xform.CreateOutput("result", f2)

    tex = UsdShade.Shader.Define(stage, f"{C.MATERIAL}/{C.BAKED}")
    tex.CreateIdAttr("UsdUVTexture")
    file_input = tex.CreateInput("file", Sdf.ValueTypeNames.Asset)
    file_input.Set(Sdf.AssetPath(m.texture))
    cs = interop_id(m.working_colorspace)
    if cs:
        file_input.GetAttr().SetColorSpace(cs)
    tex.CreateInput("st", f2).ConnectToSource(xform.ConnectableAPI(), "result")
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateOutput("rgb", f3)

    # The bake already holds the lighting (radiance towards the camera): the preview
    # emits it and reflects nothing (black diffuse, ior 1: no specular), so a DCC shows
    # the bake whatever lights it has and never lights the BTF a second time.
    surf = UsdShade.Shader.Define(stage, f"{C.MATERIAL}/{C.PREVIEW}")
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.ConnectableAPI(), "rgb"
    )
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((0.0, 0.0, 0.0))
    surf.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(1.0)
    surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
    surf.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    surf.CreateOutput("surface", Sdf.ValueTypeNames.Token)
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    return mat


def _write_camera(stage, camera: Camera, points: np.ndarray) -> None:
    cam = UsdGeom.Camera.Define(stage, C.CAMERA)
    op = cam.AddTransformOp()
    if camera.animated:
        for t, m in zip(camera.times, camera.matrices, strict=True):
            op.Set(Gf.Matrix4d(m.tolist()), Usd.TimeCode(t))
    else:
        op.Set(Gf.Matrix4d(camera.matrices[0].tolist()))
    half = np.tan(camera.vfov / 2.0)
    cam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    cam.CreateVerticalApertureAttr(VERTICAL_APERTURE)
    cam.CreateHorizontalApertureAttr(VERTICAL_APERTURE)
    cam.CreateFocalLengthAttr(float(VERTICAL_APERTURE / (2.0 * half)))
    center = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = 0.5 * float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    far = float(np.max(np.linalg.norm(camera.positions - center, axis=1))) + 2.0 * radius
    cam.CreateClippingRangeAttr(Gf.Vec2f(max(far * 1e-4, 1e-6), far * 2.0))


def _write_lights(stage, lights: tuple[Light, ...]) -> None:
    for i, light in enumerate(lights):
        path = C.light_path(i)
        if light.kind == "distant":
            lux = UsdLux.DistantLight.Define(stage, path)
            lux.AddTransformOp().Set(Gf.Matrix4d(frame_towards(light.vector).tolist()))
        else:
            lux = UsdLux.SphereLight.Define(stage, path)
            lux.AddTranslateOp().Set(Gf.Vec3d(*light.vector))
            lux.CreateTreatAsPointAttr(True)
            lux.CreateRadiusAttr(0.0)
        lux.CreateIntensityAttr(float(light.intensity))
        attr = lux.GetPrim().CreateAttribute(C.LIGHT_INDEX, Sdf.ValueTypeNames.Int, custom=True)
        attr.Set(i)


# --------------------------------------------------------------------------- override layers
#: layer metadata an override layer repeats from the asset it sublayers (a stage reads them
#: from its root layer only)
LAYER_METADATA = (
    "upAxis",
    "metersPerUnit",
    "defaultPrim",
    "startTimeCode",
    "endTimeCode",
    "timeCodesPerSecond",
    "framesPerSecond",
)


@dataclasses.dataclass(frozen=True)
class MeshOverride:
    """What an override layer adds to one mesh of the asset: faceVarying primvars on its
    authored faces, indexed by ``corner_wedge`` (but the below-horizon flags, one per
    corner: :func:`.contract.below_horizon`), and our material's binding.

    Attributes
    ----------
    path : the mesh prim
    corner_wedge : (C,) int, the wedge of each authored face corner (C = len(faceVertexIndices))
    st : (W, 2) float, texture coordinates in tile units
    tangents : one (W, 3) float array of unit tangents in the mesh's own space per sample of
        ``tangent_times`` (one, written as the default, when the mesh does not move)
    signs : (W,) float +1/-1, handedness in the mesh's own space
    angles : direction name (``View``, ``Light{i}``) -> one DirectionAngles (theta, phi and
        below, all per wedge) per entry of ``times`` (one when static)
    times : the time codes of the angle samples; empty when static
    tangent_times : the time codes of the tangent samples; empty when static
    bind : the prims our material is bound to (the mesh, or GeomSubsets of it)
    """

    path: str
    corner_wedge: np.ndarray
    st: np.ndarray
    tangents: list
    signs: np.ndarray
    angles: dict
    times: tuple[float, ...]
    tangent_times: tuple[float, ...]
    bind: tuple[str, ...]


def _set_samples(primvar, to_vt, samples: list, times: tuple[float, ...]) -> None:
    """Default value = the first sample, plus one time sample per time code."""
    primvar.Set(to_vt(samples[0]))
    for t, value in zip(times, samples if times else [], strict=True):
        primvar.Set(to_vt(value), Usd.TimeCode(t))


def _write_override(stage, m: MeshOverride) -> None:
    api = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(m.path))
    idx = Vt.IntArray.FromNumpy(np.asarray(m.corner_wedge, dtype=np.int32))
    fv, names = UsdGeom.Tokens.faceVarying, Sdf.ValueTypeNames

    def primvar(name, type_name):
        pv = api.CreatePrimvar(name, type_name, fv)
        if type_name != names.BoolArray:  # the flags are written flat: C.below_horizon
            pv.SetIndices(idx)
        return pv

    def floats(a):
        return Vt.FloatArray.FromNumpy(np.asarray(a, dtype=np.float32))

    def vec3(a):
        return Vt.Vec3fArray.FromNumpy(np.asarray(a, dtype=np.float32))

    primvar(C.ST, names.TexCoord2fArray).Set(
        Vt.Vec2fArray.FromNumpy(np.asarray(m.st, dtype=np.float32))
    )
    _set_samples(primvar(C.TANGENTS, names.Float3Array), vec3, m.tangents, m.tangent_times)
    primvar(C.TANGENT_SIGNS, names.FloatArray).Set(floats(m.signs))
    for name, samples in m.angles.items():
        _set_samples(
            primvar(C.theta(name), names.FloatArray), floats, [a.theta for a in samples], m.times
        )
        _set_samples(
            primvar(C.phi(name), names.FloatArray), floats, [a.phi for a in samples], m.times
        )
        _set_samples(
            primvar(C.below_horizon(name), names.BoolArray),
            lambda b: Vt.BoolArray.FromNumpy(np.asarray(b, dtype=bool)[m.corner_wedge]),
            [a.below for a in samples],
            m.times,
        )


def _copy_owned(layer, root: str, material: MaterialInfo, camera, lights, points) -> None:
    """Our material, camera and lights, made by the flattened writer's functions in a scratch
    stage, copied under ``root`` (connections inside them follow the copy). The camera and
    lights reset the transform stack: their matrices are in the asset's world frame."""
    scratch = Usd.Stage.CreateInMemory()
    _write_material(scratch, material, len(lights))
    _write_camera(scratch, camera, points)
    _write_lights(scratch, lights)
    for i in range(-1, len(lights)):
        path = C.CAMERA if i < 0 else C.light_path(i)
        UsdGeom.Xformable(scratch.GetPrimAtPath(path)).SetResetXformStack(True)
    for scope in (root, f"{root}/mtl", f"{root}/scene"):
        spec = Sdf.CreatePrimInLayer(layer, scope)
        spec.specifier = Sdf.SpecifierDef
        spec.typeName = "Scope"
    pairs = [(C.MATERIAL, C.material_path(root)), (C.CAMERA, C.camera_path(root))]
    pairs += [(C.light_path(i), C.light_path(i, root)) for i in range(len(lights))]
    for src, dst in pairs:
        Sdf.CopySpec(scratch.GetRootLayer(), src, layer, dst)


def write_override_layer(
    out_path: str | Path,
    asset: str | Path,
    meshes: list[MeshOverride],
    camera: Camera,
    scene_lights: tuple[Light, ...],
    material: MaterialInfo,
    root: str,
    points: np.ndarray,
) -> Path:
    """Write a layer that sublayers ``asset`` and adds only what hdt owns, atomically.

    The layer repeats the asset's layer metadata (:data:`LAYER_METADATA`: up axis,
    units, default prim, time range, widened to the samples written) and adds
    ``over`` opinions on the targeted meshes (:class:`MeshOverride`), our
    material at ``{root}/mtl/hdt`` and the camera and lights at
    ``{root}/scene/...``. ``points`` (N, 3): world points of the mapped meshes
    (for the camera's clipping range).
    """
    out_path, asset = Path(out_path), Path(asset)
    source = Sdf.Layer.FindOrOpen(str(asset))
    with atomic.writing(out_path) as tmp:
        layer = Sdf.Layer.CreateNew(str(tmp))
        for key in LAYER_METADATA:
            if source.pseudoRoot.HasInfo(key):
                layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
        layer.subLayerPaths.append(relative_asset_path(asset, out_path.parent))
        times = sorted({t for m in meshes for t in m.times} | set(camera.times))
        if times:
            lo = min([times[0]] + ([source.startTimeCode] if source.HasStartTimeCode() else []))
            hi = max([times[-1]] + ([source.endTimeCode] if source.HasEndTimeCode() else []))
            layer.startTimeCode, layer.endTimeCode = lo, hi
        _copy_owned(layer, root, material, camera, scene_lights, points)
        stage = Usd.Stage.Open(layer)
        mat = UsdShade.Material(stage.GetPrimAtPath(C.material_path(root)))
        for m in meshes:
            _write_override(stage, m)
            for path in m.bind:
                UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath(path)).Bind(mat)
        layer.Save()
        del stage
    return out_path
