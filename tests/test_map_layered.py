"""``hdt map`` on USD assets: an override layer over the asset, targets, frames, time, reading.

Assets: a Z-up centimetre scene made here (quad grids under their own
transforms: translated, rotated with non-uniform and mirroring scale, an
animated one), the USD Mini Car Kit's sedan (``tests/data/usd/mini_car_kit``:
references, a variant set, materials bound to GeomSubsets), Spot's quad mesh
from ``tests/data/meshes/spot`` written as USD, and a mesh with holes and
non-manifold edges.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdValidation, Vt
from test_map import make_store

from hdt_pipeline.asset import Light, contract, read_asset
from hdt_pipeline.errors import InputError
from hdt_pipeline.mapping import BakeParams, MapParams, bake_asset, map_mesh, package_asset
from hdt_pipeline.render import RenderParams, render

CAR = Path(__file__).parent / "data" / "usd" / "mini_car_kit"
SEDAN = CAR / "assets" / "vehicles" / "sedan" / "asset" / "sedanFullAsset.usda"
RED = "/sedanAsset/Sedan/materials/redMaterial"
CAMERA = (40.0, -300.0, 250.0)  # centimetres, Z up: the scene's own frame
BAKE = 32


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    return make_store(tmp_path_factory.mktemp("store") / "s.hdt")


def validation_errors(path: Path) -> list:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    stage = Usd.Stage.Open(str(path))
    return [e.GetMessage() for e in UsdValidation.ValidationContext(validators).Validate(stage)]


def quad_grid(stage, path: str, n: int = 4, size: float = 100.0, holes=()) -> UsdGeom.Mesh:
    """An n x n grid of quads in the local XY plane (cm), st = the position over the size."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    xs = np.linspace(-size / 2, size / 2, n + 1)
    points = np.array([(x, y, 0.0) for y in xs for x in xs])
    quads = [
        [j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
        for j in range(n)
        for i in range(n)
        if (i, j) not in holes
    ]
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr(np.asarray(quads).ravel().tolist())
    mesh.CreateSubdivisionSchemeAttr("none")
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex")
    st.Set(Vt.Vec2fArray.FromNumpy(((points[:, :2] + size / 2) / size).astype(np.float32)))
    return mesh


def zup_cm_scene(path: Path, *, animated: bool = False) -> Path:
    """Z up, centimetres: seatA translated; seatB rotated, scaled (2, 0.5, -1): mirrored."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    a = UsdGeom.Xform.Define(stage, "/World/seatA")
    op = a.AddTranslateOp()
    if animated:
        op.Set(Gf.Vec3d(0, 0, 10), 1.0)
        op.Set(Gf.Vec3d(0, 40, 60), 5.0)
    else:
        op.Set(Gf.Vec3d(0, 0, 10))
    quad_grid(stage, "/World/seatA/mesh")
    b = UsdGeom.Xform.Define(stage, "/World/seatB")
    b.AddTranslateOp().Set(Gf.Vec3d(60, 30, 0))
    b.AddRotateXYZOp().Set(Gf.Vec3f(200, 10, 45))
    b.AddScaleOp().Set(Gf.Vec3f(2, 0.5, -1))
    quad_grid(stage, "/World/seatB/mesh")
    looks = UsdShade.Material.Define(stage, "/World/Looks/Leather")
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/World/seatB/mesh")).Bind(looks)
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def layered(tmp_path_factory, store) -> tuple[Path, Path, dict]:
    folder = tmp_path_factory.mktemp("layered")
    scene = zup_cm_scene(folder / "scene.usda")
    params = MapParams(
        camera_pos=CAMERA, lights=(Light("distant", (0.0, 0.0, 1.0)),), bake_size=BAKE
    )
    out = folder / "out" / "seats.usda"
    out.parent.mkdir()
    return scene, out, map_mesh(scene, store, params, out)


# --------------------------------------------------------------------------- the layer
def test_layer_sublayers_the_asset_and_adds_only_ours(layered):
    _scene, out, summary = layered
    assert summary["layered"] and summary["owned_root"] == "/World/hdt"
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../scene.usda"]
    assert layer.pseudoRoot.GetInfo("upAxis") == "Z"
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 0.01
    defined = []
    layer.Traverse(
        Sdf.Path.absoluteRootPath,
        lambda p: (
            defined.append(str(p))
            if p.IsPrimPath() and layer.GetPrimAtPath(p).specifier == Sdf.SpecifierDef
            else None
        ),
    )
    assert defined and all(p.startswith("/World/hdt") for p in defined)
    # the meshes get overs only: no points, topology or transforms of ours
    for mesh in ("/World/seatA/mesh", "/World/seatB/mesh"):
        spec = layer.GetPrimAtPath(mesh)
        assert spec.specifier == Sdf.SpecifierOver
        names = {p.name for p in spec.properties}
        assert names and all(n.startswith(("primvars:hdt:", "material:binding")) for n in names)
    for xf in ("/World/seatA", "/World/seatB"):
        assert not layer.GetPrimAtPath(xf).properties


def test_composed_geometry_names_and_units_are_the_assets(layered):
    scene, out, _ = layered
    before, after = Usd.Stage.Open(str(scene)), Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(after) == "Z" and UsdGeom.GetStageMetersPerUnit(after) == 0.01
    paths_before = {str(p.GetPath()) for p in before.Traverse()}
    paths_after = {str(p.GetPath()) for p in after.Traverse()}
    assert paths_before <= paths_after
    assert all(p.startswith("/World/hdt") for p in paths_after - paths_before)
    for mesh in ("/World/seatA/mesh", "/World/seatB/mesh"):
        a, b = UsdGeom.Mesh(before.GetPrimAtPath(mesh)), UsdGeom.Mesh(after.GetPrimAtPath(mesh))
        assert list(b.GetFaceVertexCountsAttr().Get()) == [4] * 16  # quads stay quads
        assert a.GetPointsAttr().Get() == b.GetPointsAttr().Get()
        assert a.GetFaceVertexIndicesAttr().Get() == b.GetFaceVertexIndicesAttr().Get()
        # our primvars are faceVarying on the authored corners
        for name in (
            contract.ST,
            contract.TANGENTS,
            contract.theta("View"),
            contract.phi("Light0"),
        ):
            pv = UsdGeom.PrimvarsAPI(b.GetPrim()).GetPrimvar(name)
            assert pv.GetInterpolation() == "faceVarying"
            assert len(pv.ComputeFlattened()) == 64
        # the bool flags flat, one per corner (Blender cannot flatten indexed bools),
        # set exactly where the view's theta is clamped at the horizon
        api = UsdGeom.PrimvarsAPI(b.GetPrim())
        below = api.GetPrimvar(contract.below_horizon("View"))
        assert below.GetInterpolation() == "faceVarying" and not below.IsIndexed()
        flags = np.asarray(below.Get())
        theta = np.asarray(api.GetPrimvar(contract.theta("View")).ComputeFlattened())
        assert flags.shape == (64,) and flags.dtype == bool
        np.testing.assert_array_equal(flags, theta >= np.float32(np.pi / 2))
        # the asset's own st is left alone
        assert UsdGeom.PrimvarsAPI(b.GetPrim()).GetPrimvar("st").GetInterpolation() == "vertex"
    # the other material is still there, but the mesh now shows ours
    assert after.GetPrimAtPath("/World/Looks/Leather").IsA(UsdShade.Material)
    bound = UsdShade.MaterialBindingAPI(after.GetPrimAtPath("/World/seatB/mesh"))
    assert str(bound.ComputeBoundMaterial()[0].GetPath()) == "/World/hdt/mtl/hdt"


def test_layered_and_flattened_assets_pass_every_usd_validator(layered, store, tmp_path):
    scene, out, _ = layered
    assert validation_errors(out) == []
    flat = tmp_path / "flat.usda"
    summary = map_mesh(
        scene, store, MapParams(flatten=True, camera_pos=CAMERA, bake_size=BAKE), flat
    )
    assert summary["faces"] == 2 * 32  # flattened: triangles, both meshes merged
    assert validation_errors(flat) == []
    assert UsdGeom.GetStageUpAxis(Usd.Stage.Open(str(flat))) == "Y"


# --------------------------------------------------------------------------- angles
def expected_angles(stage, mesh_path: str, eye, light_dir, time=None):
    """Per authored corner (theta_view, phi_view, theta_light): computed here from the composed
    stage's points and transform with Gf, plane normals of the quads and the st gradient."""
    time = Usd.TimeCode.Default() if time is None else time
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path))
    m = np.array(mesh.ComputeLocalToWorldTransform(time), dtype=np.float64)
    lin = m[:3, :3]
    points = np.asarray(mesh.GetPointsAttr().Get(time), dtype=np.float64) @ lin + m[3, :3]
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    n = np.array([0.0, 0.0, 1.0]) @ np.linalg.inv(lin).T  # the local +Z side, turned
    n /= np.linalg.norm(n)
    ds, dt = np.array([1.0, 0, 0]) @ lin, np.array([0, 1.0, 0]) @ lin  # dP/ds, dP/dt (st = xy)
    t = ds - n * (ds @ n)
    t /= np.linalg.norm(t)
    sign = 1.0 if np.cross(n, t) @ dt > 0 else -1.0
    b = sign * np.cross(n, t)
    view = np.asarray(eye, dtype=np.float64) - points[idx]
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    light = np.asarray(light_dir, dtype=np.float64) / np.linalg.norm(light_dir)
    theta_v = np.arccos(np.clip(view @ n, -1, 1))
    phi_v = np.mod(np.arctan2(view @ b, view @ t), 2 * np.pi)
    theta_l = np.full(idx.size, np.arccos(np.clip(light @ n, -1, 1)))
    return theta_v, phi_v, theta_l


def written(stage, mesh_path: str, name: str, time=None) -> np.ndarray:
    time = Usd.TimeCode.Default() if time is None else time
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(mesh_path)).GetPrimvar(name)
    return np.asarray(pv.ComputeFlattened(time), dtype=np.float64)


def phi_err(a, b):
    d = np.abs(a - b) % (2 * np.pi)
    return np.minimum(d, 2 * np.pi - d)


def test_angles_on_the_transformed_zup_cm_asset_match_an_independent_computation(layered):
    _, out, _summary = layered
    stage = Usd.Stage.Open(str(out))
    for mesh in ("/World/seatA/mesh", "/World/seatB/mesh"):
        theta_v, phi_v, theta_l = expected_angles(stage, mesh, CAMERA, (0, 0, 1))
        below = theta_v > np.pi / 2
        got_theta = written(stage, mesh, contract.theta("View"))
        assert np.abs(got_theta[~below] - theta_v[~below]).max() <= 1e-6
        assert np.all(got_theta[below] == pytest.approx(np.pi / 2))
        ok = ~below & (theta_v > 1e-3)
        assert phi_err(written(stage, mesh, contract.phi("View"))[ok], phi_v[ok]).max() <= 1e-6
        got_l = written(stage, mesh, contract.theta("Light0"))
        lit = theta_l < np.pi / 2
        assert np.abs(got_l[lit] - theta_l[lit]).max() <= 1e-6
    # the light straight above seatA in the asset's own frame is at its normal
    assert written(stage, "/World/seatA/mesh", contract.theta("Light0")).max() <= 1e-6
    # seatB's transform is mirrored (scale z = -1): the reader turns its signs back
    signs_local = written(stage, "/World/seatB/mesh", contract.TANGENT_SIGNS)
    det = np.linalg.det(
        np.array(
            UsdGeom.Xformable(stage.GetPrimAtPath("/World/seatB")).ComputeLocalToWorldTransform(0)
        )[:3, :3]
    )
    assert det < 0 and np.unique(signs_local).size == 1


def test_render_and_bake_read_the_layered_asset(layered, tmp_path):
    _, out, _summary = layered
    scene = read_asset(out)
    assert scene.n_triangles == 64 and scene.material.light_count == 1
    assert scene.camera.position == pytest.approx(CAMERA)
    result = render(out, RenderParams(width=96, height=72), tmp_path / "r.exr", tmp_path / "r.png")
    assert result["pixels_covered"] > 500
    baked = bake_asset(out, BakeParams(size=32), tmp_path / "b.exr")
    assert baked["coverage"] > 0.5
    # the stage's time is all of it, the read of the asset included (as render's)
    assert set(baked["seconds"]) == {"read", "bake", "write"}
    assert all(v > 0 for v in baked["seconds"].values())
    spec = oiio.ImageInput.open(str(tmp_path / "b.exr")).spec()  # no clock in the file
    assert spec.get_string_attribute("DateTime") == "2000:01:01 00:00:00"


def test_package_holds_the_layer_and_the_asset_it_sublayers(layered, tmp_path):
    _, out, _ = layered
    usdz = tmp_path / "seats.usdz"
    summary = package_asset(out, usdz)
    assert summary["files"][0] == "seats.usda" and len(summary["files"]) == 3
    stage = Usd.Stage.Open(str(usdz))
    assert stage.GetPrimAtPath("/World/seatB/mesh").IsA(UsdGeom.Mesh)
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/seatA/mesh")).GetPrimvar(contract.ST)
    assert pv.HasValue()


# --------------------------------------------------------------------------- targets, frames
def test_prims_patterns_and_camera_prim(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(scene))
    cam = UsdGeom.Camera.Define(stage, "/World/cam")
    cam.AddTransformOp().Set(Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 0, 400)))
    cam.CreateFocalLengthAttr(30.0)
    stage.GetRootLayer().Save()
    out = tmp_path / "a.usda"
    summary = map_mesh(
        scene,
        store,
        MapParams(prims="/World/seatA*", camera_prim="/World/cam", bake_size=BAKE),
        out,
    )
    assert [m["path"] for m in summary["meshes"]] == ["/World/seatA/mesh"]
    assert summary["camera"]["source"] == "/World/cam"
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert not layer.GetPrimAtPath("/World/seatB/mesh")
    # camera straight above seatA's centre: theta of the centre vertex (index 12) is 0
    composed = Usd.Stage.Open(str(out))
    theta = written(composed, "/World/seatA/mesh", contract.theta("View"))
    centre = (
        np.asarray(
            UsdGeom.Mesh(composed.GetPrimAtPath("/World/seatA/mesh"))
            .GetFaceVertexIndicesAttr()
            .Get()
        )
        == 12
    )
    assert np.abs(theta[centre]).max() <= 1e-6
    with pytest.raises(InputError, match="no mesh matching /nothing"):
        map_mesh(scene, store, MapParams(prims="/nothing"), tmp_path / "b.usda")
    with pytest.raises(InputError, match="is not a UsdGeomCamera"):
        map_mesh(scene, store, MapParams(camera_prim="/World/seatA"), tmp_path / "b.usda")
    assert not (tmp_path / "b.usda").exists()


def test_real_asset_material_on_geom_subsets(store, tmp_path):
    out = tmp_path / "sedan.usda"
    summary = map_mesh(SEDAN, store, MapParams(material=RED, bake_size=BAKE), out)
    (mesh,) = summary["meshes"]
    assert mesh["path"] == "/sedanAsset/Sedan/geo"
    assert mesh["bound"] == ["/sedanAsset/Sedan/geo/_7_redMax"]
    assert mesh["authored_normals"]  # primvars:normals (faceVarying) of the asset
    stage = Usd.Stage.Open(str(out))
    subset = stage.GetPrimAtPath("/sedanAsset/Sedan/geo/_7_redMax")
    bound = UsdShade.MaterialBindingAPI(subset).ComputeBoundMaterial()[0]
    assert str(bound.GetPath()) == "/sedanAsset/hdt/mtl/hdt"
    window = stage.GetPrimAtPath("/sedanAsset/Sedan/geo/_8_windowMax")
    other = UsdShade.MaterialBindingAPI(window).ComputeBoundMaterial()[0]
    assert str(other.GetPath()) == "/sedanAsset/Sedan/materials/windowMaterial"
    # the variant-selected wheels and everything else compose as before
    source = Usd.Stage.Open(str(SEDAN))
    before = {str(p.GetPath()) for p in source.Traverse()}
    assert before <= {str(p.GetPath()) for p in stage.Traverse()}
    assert validation_errors(out) == validation_errors(SEDAN)
    scene = read_asset(out)
    assert scene.n_triangles == 114  # only the faces of the red subset
    assert np.isfinite(scene.view_dirs).all()


def test_instanced_meshes_are_a_clear_error(store, tmp_path):
    src = Usd.Stage.Open(str(SEDAN))
    path = tmp_path / "instanced.usda"
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(SEDAN))
    layer.defaultPrim = "sedanAsset"
    stage = Usd.Stage.Open(layer)
    stage.GetPrimAtPath("/sedanAsset/wheel1").SetInstanceable(True)
    layer.Save()
    assert src  # opened fine before
    with pytest.raises(InputError, match=r"inside the instance /sedanAsset/wheel1"):
        map_mesh(path, store, MapParams(prims="/sedanAsset/wheel*"), tmp_path / "o.usda")
    assert not (tmp_path / "o.usda").exists()


def test_holes_and_non_manifold_edges(store, tmp_path):
    path = tmp_path / "torn.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    mesh = quad_grid(stage, "/World/torn", n=4, holes={(1, 1), (2, 2)})
    # two fins on the edge between vertices 0 and 1: three faces share it (non-manifold)
    fins = [(-50, -50, 30), (-25, -50, 30), (-50, -50, -30), (-25, -50, -30)]
    points = [*mesh.GetPointsAttr().Get(), *(Gf.Vec3f(*p) for p in fins)]
    mesh.GetPointsAttr().Set(points)
    counts = [*mesh.GetFaceVertexCountsAttr().Get(), 4, 4]
    indices = [*mesh.GetFaceVertexIndicesAttr().Get(), 0, 1, 26, 25, 1, 0, 27, 28]
    mesh.GetFaceVertexCountsAttr().Set(counts)
    mesh.GetFaceVertexIndicesAttr().Set(indices)
    mesh.GetPrim().GetAttribute("primvars:st").Clear()  # no UVs: xatlas unwraps it
    stage.GetRootLayer().Save()
    summary = map_mesh(
        path, store, MapParams(camera_pos=(0, 40, 200), bake_size=BAKE), tmp_path / "l.usda"
    )
    assert summary["meshes"][0]["unwrapped"] and summary["meshes"][0]["faces"] == 16
    composed = Usd.Stage.Open(str(tmp_path / "l.usda"))
    api = UsdGeom.PrimvarsAPI(composed.GetPrimAtPath("/World/torn"))
    for name in (contract.ST, contract.TANGENTS, contract.theta("View"), contract.phi("View")):
        values = np.asarray(api.GetPrimvar(name).ComputeFlattened(), dtype=np.float64)
        assert len(values) == 4 * 16 and np.isfinite(values).all(), name
    assert validation_errors(tmp_path / "l.usda") == []
    flat = map_mesh(path, store, MapParams(flatten=True, bake_size=BAKE), tmp_path / "f.usda")
    assert flat["cleanup"]["non_manifold_edge_faces"] > 0


def test_spot_quads_as_usd_keep_their_faces(test_data, store, tmp_path):
    src = test_data / "meshes" / "spot" / "spot_quadrangulated.obj"
    v, vt, faces = [], [], []
    for line in src.read_text().splitlines():
        parts = line.split()
        if parts[:1] == ["v"]:
            v.append([float(x) for x in parts[1:4]])
        elif parts[:1] == ["vt"]:
            vt.append([float(x) for x in parts[1:3]])
        elif parts[:1] == ["f"]:
            faces.append([tuple(int(i) - 1 for i in c.split("/")[:2]) for c in parts[1:]])
    path = tmp_path / "spot.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mesh = UsdGeom.Mesh.Define(stage, "/spot")
    stage.SetDefaultPrim(mesh.GetPrim())
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(v, np.float32)))
    mesh.CreateFaceVertexCountsAttr([len(f) for f in faces])
    mesh.CreateFaceVertexIndicesAttr([c[0] for f in faces for c in f])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying"
    )
    st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(vt, np.float32)))
    st.SetIndices(Vt.IntArray([c[1] for f in faces for c in f]))
    stage.GetRootLayer().Save()
    out = tmp_path / "spot_layer.usda"
    summary = map_mesh(path, store, MapParams(bake_size=BAKE), out)
    assert summary["faces"] == len(faces)  # the asset's own mesh is the default prim: /hdt
    assert summary["owned_root"] == "/hdt"
    composed = Usd.Stage.Open(str(out))
    ours = written(composed, "/spot", contract.ST).reshape(-1, 2)
    theirs = np.asarray(st.ComputeFlattened(), dtype=np.float64)
    assert np.abs(ours - theirs).max() < 1e-6  # [0, 1] = one tile: their UVs unchanged
    assert validation_errors(out) == []


# --------------------------------------------------------------------------- time
def test_time_samples_of_the_mesh_give_angle_samples_and_render_any(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "anim.usda", animated=True)
    out = tmp_path / "anim_layer.usda"
    params = MapParams(camera_pos=CAMERA, lights=(Light("distant", (0, 0, 1)),), bake_size=BAKE)
    summary = map_mesh(scene, store, params, out)
    assert summary["time_samples"] == 2
    stage = Usd.Stage.Open(str(out))
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/seatA/mesh")).GetPrimvar(
        contract.theta("View")
    )
    assert pv.GetAttr().GetTimeSamples() == [1.0, 5.0]
    for t in (1.0, 5.0):
        code = Usd.TimeCode(t)
        theta_v, _, _ = expected_angles(stage, "/World/seatA/mesh", CAMERA, (0, 0, 1), code)
        got = written(stage, "/World/seatA/mesh", contract.theta("View"), code)
        assert np.abs(got - theta_v).max() <= 1e-6
    images = []
    for t in (1.0, 5.0):
        r = render(out, RenderParams(width=64, height=48, time=t), tmp_path / f"r{t}.exr")
        images.append(r["pixels_covered"])
    assert images[0] != images[1]  # the seat moved between the samples


def test_animated_camera_prim_gives_view_samples(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(scene))
    rig = UsdGeom.Xform.Define(stage, "/World/rig")
    op = rig.AddTranslateOp()
    op.Set(Gf.Vec3d(0, -300, 200), 10.0)
    op.Set(Gf.Vec3d(300, 0, 200), 20.0)
    cam = UsdGeom.Camera.Define(stage, "/World/rig/cam")
    cam.CreateFocalLengthAttr(30.0)
    stage.GetRootLayer().Save()
    out = tmp_path / "a.usda"
    summary = map_mesh(scene, store, MapParams(camera_prim="/World/rig/cam", bake_size=BAKE), out)
    assert summary["camera"]["time_samples"] == 2 and summary["time_samples"] == 2
    composed = Usd.Stage.Open(str(out))
    for t, eye in ((10.0, (0, -300, 200)), (20.0, (300, 0, 200))):
        code = Usd.TimeCode(t)
        theta_v, _, _ = expected_angles(composed, "/World/seatA/mesh", eye, (0, 0, 1), code)
        got = written(composed, "/World/seatA/mesh", contract.theta("View"), code)
        assert np.abs(got - theta_v).max() <= 1e-6
        assert read_asset(out, t).camera.position == pytest.approx(eye)
    # tangents do not move with the camera: one default value, no samples
    tan = UsdGeom.PrimvarsAPI(composed.GetPrimAtPath("/World/seatA/mesh")).GetPrimvar(
        contract.TANGENTS
    )
    assert tan.GetAttr().GetNumTimeSamples() == 0


def test_light_prims_of_the_asset(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(scene))
    sun = UsdLux.DistantLight.Define(stage, "/World/sun")
    sun.AddRotateXYZOp().Set(Gf.Vec3f(0, 0, 0))  # shines along -Z: from straight above
    stage.GetRootLayer().Save()
    out = tmp_path / "a.usda"
    summary = map_mesh(
        scene, store, MapParams(light_prims="/World/sun", camera_pos=CAMERA, bake_size=BAKE), out
    )
    assert summary["lights"][0]["vector"] == pytest.approx([0, 0, 1])
    composed = Usd.Stage.Open(str(out))
    assert written(composed, "/World/seatA/mesh", contract.theta("Light0")).max() <= 1e-6
    with pytest.raises(InputError, match="is not a DistantLight or SphereLight"):
        map_mesh(scene, store, MapParams(light_prims="/World/seatA"), tmp_path / "b.usda")


def test_flattened_zup_asset_takes_the_cli_in_the_assets_frame(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    out = tmp_path / "flat.usda"
    params = MapParams(
        flatten=True,
        prims="/World/seatA",
        camera_pos=CAMERA,
        lights=(Light("distant", (0.0, 0.0, 1.0)),),
        bake_size=BAKE,
    )
    summary = map_mesh(scene, store, params, out)
    assert summary["faces"] == 32  # seatA only, triangulated
    flat = read_asset(out)
    # the asset's +Z light is the flattened asset's +Y, at seatA's normal
    assert flat.lights[0].vector == pytest.approx((0.0, 1.0, 0.0))
    assert np.abs(flat.light_dirs[0][..., 2] - 1.0).max() <= 1e-6
    assert flat.camera.position == pytest.approx((CAMERA[0], CAMERA[2], -CAMERA[1]))


def test_layered_output_is_deterministic(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    outs = []
    for name in ("a", "b"):
        folder = tmp_path / name
        folder.mkdir()
        map_mesh(scene, store, MapParams(camera_pos=CAMERA, bake_size=BAKE), folder / "l.usda")
        outs.append(folder)
    for f in ("l.usda", "l.baked.exr"):
        assert (outs[0] / f).read_bytes() == (outs[1] / f).read_bytes(), f


def test_cli_layered_map_help_and_errors(hdt, store, tmp_path):
    help_text = " ".join(hdt("map", "--help").stdout.split())
    assert "in the input's own world frame (its up axis and units)" in help_text
    assert "--flatten" in help_text and "--camera PRIM" in help_text
    scene = zup_cm_scene(tmp_path / "scene.usda")
    out = tmp_path / "o.usda"
    bad = hdt("map", scene, "--store", store, "--out", out, "--material", "/World/Looks/Nope")
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        f"error: {scene}: /World/Looks/Nope: is not a material of the asset"
    ]
    assert not out.exists() and not (tmp_path / "o.baked.exr").exists()
    with pytest.raises(InputError, match=r"^meters_per_unit: only with flatten"):
        map_mesh(scene, store, MapParams(meters_per_unit=1.0), out)
    map_mesh(scene, store, MapParams(bake_size=BAKE), out)
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["./scene.usda"]


def test_group_rows_is_the_exact_grouping(rng):
    from hdt_pipeline.mapping.layered import group_rows

    keys = rng.integers(0, 6, size=(5000, 4)).astype(np.uint32)
    keys[:, 1:] = np.float32(0.25).view(np.uint32) + keys[:, 1:]
    first, group = group_rows(keys)
    _, ref = np.unique(keys, axis=0, return_inverse=True)
    assert np.array_equal(keys[first[group]], keys)  # every row equals its group's first row
    assert len(first) == len(np.unique(ref))  # and no two groups hold equal rows


def test_scene_file_lights_land_in_the_assets_frame(store, tmp_path):
    scene = zup_cm_scene(tmp_path / "scene.usda")
    lights = tmp_path / "lights.usda"
    stage = Usd.Stage.CreateNew(str(lights))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    sun = UsdLux.DistantLight.Define(stage, "/sun")
    sun.AddRotateXOp().Set(-90.0)  # its +Z turned to +Y: a light from straight above, Y up
    stage.GetRootLayer().Save()
    summary = map_mesh(
        scene,
        store,
        MapParams(scene=str(lights), camera_pos=CAMERA, bake_size=BAKE),
        tmp_path / "l.usda",
    )
    assert summary["lights"][0]["vector"] == pytest.approx([0, 0, 1], abs=1e-12)  # Z up here
