"""Blender add-on ``hdt_btf``: hdt assets imported from USD render their measured BTF in Cycles.

A :class:`bpy.types.USDHook` runs after every USD import. For each imported
material whose prim applies ``HdtMaterialAPI``:

- colour: the scene's working space (``bpy.data.colorspace.working_space``) is set
  to the material's ``hdt:workingColorSpace`` (ACEScg by default), and the preview
  texture is tagged with that space, so Blender's scene-linear values are the
  store's (Blender's own import reads it as Non-Color);
- when the material also has the OSL shader of ``hdt package --target osl``
  (``outputs:osl:surface``), a Cycles-only output is added: a Script node running
  ``hdt_btf.osl`` (its textures and numbers from the USD shader's inputs, the
  lights' directions from the imported light objects, so they follow any
  transform), fed by the ``hdt:st`` UV map and the ``hdt:tangents`` /
  ``hdt:tangentSigns`` attributes, its emission to a Material Output of target Cycles; the preview
  network stays, its output set to EEVEE. The scene's Cycles shading system is
  switched to OSL (CPU only: Cycles runs OSL on the CPU).

Anything wrong (textures missing or not what the package's manifest says, the
store not there, lights not imported, the shader not compiling) is reported in
Blender's report and the material keeps its preview unchanged: the Cycles nodes
are built only once every check has passed.

This module imports only Blender's own modules (``bpy``, ``pxr``, ``OpenImageIO``
and Cycles' ``osl``), none of ``hdt_pipeline``: it is copied into Blender's
add-ons folder by ``hdt_pipeline/blender/install.py``.
"""

from __future__ import annotations

import json
import os
import sys

import bpy

bl_info = {
    "name": "hdt BTF (USD import)",
    "author": "hdt_pipeline",
    "version": (1, 0, 0),
    "blender": (5, 0, 0),
    "location": "File > Import > Universal Scene Description",
    "description": "Imports hdt assets' measured BTF as a Cycles OSL material",
    "category": "Import-Export",
}

# The asset contract's names (hdt_pipeline/asset/contract.py), copied: this add-on runs in
# Blender without hdt_pipeline (tests/test_asset_contract.py checks the copies).
API_SCHEMA = "HdtMaterialAPI"
STORE = "hdt:store"
WORKING_COLORSPACE = "hdt:workingColorSpace"
LIGHT_INDEX = "hdt:lightIndex"
#: the mesh primvars the shader reads; Blender's USD import names the UV map and the
#: attributes exactly so (the namespace kept: ``hdt:st``, not ``st``)
ST = "hdt:st"
TANGENTS = "hdt:tangents"
TANGENT_SIGNS = "hdt:tangentSigns"
MESH_PRIMVARS = tuple(f"primvars:{name}" for name in (ST, TANGENTS, TANGENT_SIGNS))
SHADER_PRIM = "btf"
PREVIEW_TEXTURE = "baked"
#: OCIO working-space names (as the store records them) -> Blender's working-space enum
WORKING_SPACES = {
    "ACEScg": "ACEScg",
    "Linear Rec.709 (sRGB)": "Linear Rec.709",
    "Linear Rec.2020": "Linear Rec.2020",
}
#: OCIO names -> Blender's input colour-space names
IMAGE_SPACES = {
    "ACEScg": "ACEScg",
    "Linear Rec.709 (sRGB)": "Linear Rec.709",
    "Linear Rec.2020": "Linear Rec.2020",
}
NODE_PREFIX = "hdt_btf"
MANIFEST = "manifest.json"
MAP_KEYS = tuple(f"{s}_{part}" for s in ("view", "light") for part in ("taps", "weights", "slopes"))
TEXTURE_KEYS = ("atlas", "source_map", *MAP_KEYS, "cells")


class HdtImportError(Exception):
    """A reason to keep the preview material, reported to the user."""


def bundled_site_packages() -> str:
    """Blender's bundled site-packages (``pxr``, ``oslquery``), not on sys.path in the bpy wheel."""
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    return os.path.join(bpy.utils.resource_path("LOCAL"), "python", "lib", py, "site-packages")


def ensure_bundled_modules() -> None:
    """Put Blender's bundled site-packages on sys.path when ``oslquery`` or ``pxr`` are missing."""
    try:
        import oslquery  # noqa: F401
        import pxr  # noqa: F401
    except ImportError:
        path = bundled_site_packages()
        if os.path.isdir(path) and path not in sys.path:
            sys.path.append(path)


# --------------------------------------------------------------------------- USD side
def is_hdt_material(prim) -> bool:
    """True when the prim applies HdtMaterialAPI (read from its metadata: codeless schema)."""
    ops = prim.GetMetadata("apiSchemas")
    return ops is not None and API_SCHEMA in ops.ApplyOperations([])


def _resolved(attr_value, layer_dir: str) -> str:
    path = getattr(attr_value, "resolvedPath", "") or getattr(attr_value, "path", "")
    return path if os.path.isabs(path) else os.path.normpath(os.path.join(layer_dir, path))


def _authored_dir(prim, attr_name: str) -> str:
    """The folder of the layer that authored an attribute (asset paths are anchored there)."""
    for spec in prim.GetAttribute(attr_name).GetPropertyStack():
        return os.path.dirname(spec.layer.realPath)
    return ""


def shader_inputs(shader_prim) -> dict:
    """Input name -> value of the package's shader prim (asset paths resolved to absolute)."""
    from pxr import Sdf

    out = {}
    for attr in shader_prim.GetAttributes():
        name = attr.GetName()
        if not name.startswith("inputs:"):
            continue
        value = attr.Get()
        if isinstance(value, Sdf.AssetPath):
            value = _resolved(value, _authored_dir(shader_prim, name))
        out[name[len("inputs:") :]] = value
    return out


def check_mesh(mesh_prim) -> None:
    """The shader's frame needs the asset's tangents and their signs (and the st primvar)."""
    for name in MESH_PRIMVARS:
        attr = mesh_prim.GetAttribute(name)
        if not attr or not attr.HasValue():
            raise HdtImportError(f"{mesh_prim.GetPath()}.{name}: missing (run `hdt map`)")


def check_store(mat_prim) -> None:
    value = mat_prim.GetAttribute(STORE).Get()
    where = f"{mat_prim.GetPath()}.{STORE}"
    if value is None:
        raise HdtImportError(f"{where}: missing")
    path = _resolved(value, _authored_dir(mat_prim, STORE))
    if not os.path.isdir(path):
        raise HdtImportError(f"{where}: names a store that is not there: {path}")


def check_package(shader_path: str, inputs: dict) -> dict:
    """The package's manifest, its textures checked (present, resolution, channels)."""
    import OpenImageIO as oiio

    folder = os.path.dirname(shader_path)
    manifest = os.path.join(folder, MANIFEST)
    if not os.path.isfile(shader_path):
        raise HdtImportError(f"{shader_path}: shader file is missing")
    try:
        with open(manifest) as f:
            doc = json.load(f)
    except (OSError, ValueError) as exc:
        raise HdtImportError(f"{manifest}: unreadable manifest ({exc})") from None
    try:
        ex, atlas, maps = doc["exemplar"], doc["atlas"], doc["maps"]
        rows = -(-atlas["cells"] // atlas["columns"])
        expected = {
            "atlas": (atlas["columns"] * ex["width"], rows * ex["height"], 3),
            "source_map": (doc["tile"]["width"], doc["tile"]["height"], 3),
            **{key: (maps["size"], maps["size"], 3) for key in MAP_KEYS},
            "cells": (len(doc["light_directions"]), len(doc["view_directions"]), 3),
        }
    except (KeyError, TypeError, ZeroDivisionError) as exc:
        raise HdtImportError(f"{manifest}: not an hdt.portable/1 manifest ({exc})") from None
    for key in TEXTURE_KEYS:
        path = inputs.get(f"{key}_file", "")
        if not path or not os.path.isfile(path):
            raise HdtImportError(f"{path or folder}: inputs:{key}_file: texture is missing")
        inp = oiio.ImageInput.open(path)
        if inp is None:
            raise HdtImportError(f"{path}: inputs:{key}_file: cannot open texture")
        spec = inp.spec()
        inp.close()
        got = (spec.width, spec.height, spec.nchannels)
        if got != expected[key]:
            raise HdtImportError(
                f"{path}: inputs:{key}_file: is {'x'.join(map(str, got))}, "
                f"the manifest says {'x'.join(map(str, expected[key]))}"
            )
    return doc


# --------------------------------------------------------------------------- Blender side
def _objects(prim_map, path: str, kind):
    return [x for x in prim_map.get(path, []) if isinstance(x, kind)]


def _prim_map(import_context) -> dict:
    return {str(k): v for k, v in import_context.get_prim_map().items()}


def blender_lights(stage, prim_map, inputs: dict) -> dict:
    """The shader's light parameters in Blender's world space, from the imported light objects."""
    from pxr import Usd

    out = {}
    by_index = {}
    # the importer has not evaluated the new objects' world matrices yet
    bpy.context.view_layer.update()
    for prim in Usd.PrimRange(stage.GetPseudoRoot()):
        attr = prim.GetAttribute(LIGHT_INDEX)
        if attr and attr.HasValue():
            by_index[int(attr.Get())] = str(prim.GetPath())
    for i in range(int(inputs.get("light_count", 0))):
        path = by_index.get(i)
        objs = _objects(prim_map, path, bpy.types.Object) if path else []
        if not objs:
            raise HdtImportError(
                f"{path or f'light {i}'}: the asset's light was not imported "
                "(import with lights on: the BTF needs them)"
            )
        m = objs[0].matrix_world
        if int(inputs[f"light{i}_kind"]) == 0:
            vec = m.col[2].to_3d().normalized()
        else:
            vec = m.translation
        out[f"light{i}_vector"] = tuple(vec)
    return out


def set_working_space(colorspace: str, report) -> str | None:
    """Set Blender's scene-linear space to the store's; the Blender image space name, or None."""
    space = WORKING_SPACES.get(colorspace)
    if space is None:
        report({"WARNING"}, f"hdt_btf: working space {colorspace!r} has no Blender equivalent")
        return None
    if bpy.data.colorspace.working_space != space:
        # the file's colours (lights, world) are converted along
        bpy.ops.wm.set_working_color_space(working_space=space, convert_colors=True)
    return IMAGE_SPACES[colorspace]


def tag_preview(material, image_space: str) -> None:
    """Tag the preview texture's image with the store's space (Blender read it as Non-Color)."""
    for node in material.node_tree.nodes:
        if node.bl_idname == "ShaderNodeTexImage" and node.image is not None:
            node.image.colorspace_settings.name = image_space


def compile_script(node) -> None:
    """Compile the script node's shader and create its sockets (Cycles' own code)."""
    ensure_bundled_modules()
    from cycles import osl

    messages = []

    def collect(kind, text):
        messages.append((kind, text))

    ok = osl.update_script_node(node, collect)
    failed = ok is False or any("ERROR" in kind for kind, _ in messages)
    if failed or "Emission" not in node.outputs:
        detail = "; ".join(t for _, t in messages) or "no sockets created"
        raise HdtImportError(f"{node.filepath}: OSL shader does not compile: {detail}")


def build_cycles_output(material, shader_path: str, inputs: dict, lights: dict, scale: float):
    """Add the Script node network and a Cycles Material Output; the preview goes to EEVEE."""
    tree = material.node_tree
    script = tree.nodes.new("ShaderNodeScript")
    try:
        script.name = script.label = NODE_PREFIX
        script.mode = "EXTERNAL"
        script.filepath = shader_path
        compile_script(script)
        values = dict(inputs) | lights | {"world_per_unit": scale}
        for name, value in values.items():
            sock = script.inputs.get(name)
            if sock is None:
                continue
            if isinstance(value, str) or not hasattr(value, "__len__"):
                sock.default_value = value
            else:
                value = tuple(float(x) for x in value)
                # colour sockets hold RGBA
                sock.default_value = value + (1.0,) * (len(sock.default_value) - len(value))
    except Exception:
        tree.nodes.remove(script)
        raise
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = ST
    tangent = tree.nodes.new("ShaderNodeAttribute")
    tangent.attribute_name = TANGENTS
    sign = tree.nodes.new("ShaderNodeAttribute")
    sign.attribute_name = TANGENT_SIGNS
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.target = "CYCLES"
    for node in (uv, tangent, sign, out):
        node.name = node.label = f"{NODE_PREFIX}_{node.bl_idname}"
    tree.links.new(uv.outputs["UV"], script.inputs["UV"])
    tree.links.new(tangent.outputs["Vector"], script.inputs["Tangent"])
    tree.links.new(sign.outputs["Fac"], script.inputs["TangentSign"])
    tree.links.new(script.outputs["Emission"], out.inputs["Surface"])
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeOutputMaterial" and node.name != out.name:
            node.target = "EEVEE"
    out.is_active_output = True
    script.location, uv.location = (-300, -400), (-600, -300)
    tangent.location, sign.location, out.location = (-600, -450), (-600, -600), (0, -400)


def world_scale(stage, prim_map, mesh_path: str | None) -> float:
    """Blender world length of one asset world unit (the import may scale the scene)."""
    from pxr import UsdGeom

    if not mesh_path:
        return 1.0
    objs = _objects(prim_map, mesh_path, bpy.types.Object)
    if not objs:
        return 1.0
    usd = UsdGeom.Xformable(stage.GetPrimAtPath(mesh_path)).ComputeLocalToWorldTransform(0)
    usd_len = usd.GetRow3(0).GetLength()
    return float(objs[0].matrix_world.col[0].to_3d().length / max(usd_len, 1e-300))


def _bound_mesh(stage, material_path: str) -> str | None:
    from pxr import Usd, UsdShade

    for prim in Usd.PrimRange(stage.GetPseudoRoot()):
        if prim.GetTypeName() != "Mesh":
            continue
        mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        if mat and str(mat.GetPath()) == material_path:
            return str(prim.GetPath())
    return None


def import_hdt_material(stage, prim_map, prim, material, report) -> str:
    """Convert one imported material; returns what was done (raises HdtImportError)."""
    image_space = set_working_space(str(prim.GetAttribute(WORKING_COLORSPACE).Get() or ""), report)
    if image_space:
        tag_preview(material, image_space)
    shader_prim = prim.GetChild(SHADER_PRIM)
    if not shader_prim:
        return "preview only (no OSL shader: run `hdt package --target osl`)"
    check_store(prim)
    src = shader_prim.GetAttribute("info:osl:sourceAsset").Get()
    shader_path = _resolved(src, _authored_dir(shader_prim, "info:osl:sourceAsset"))
    inputs = shader_inputs(shader_prim)
    check_package(shader_path, inputs)
    mesh = _bound_mesh(stage, str(prim.GetPath()))
    if mesh:
        check_mesh(stage.GetPrimAtPath(mesh))
    lights = blender_lights(stage, prim_map, inputs)
    scale = world_scale(stage, prim_map, mesh)
    build_cycles_output(material, shader_path, inputs, lights, scale)
    # script nodes run only with Cycles' OSL shading system (CPU)
    bpy.context.scene.cycles.shading_system = True
    return "Cycles OSL BTF + EEVEE preview"


def _report(kind, text) -> None:
    """Blender's own report (Info log, status bar; the console in background mode)."""
    level = next(iter(kind))
    report_log.append((level, text))
    bpy.ops.hdt_btf.report(level=level, message=f"hdt_btf: {text}")


class HDT_BTF_OT_report(bpy.types.Operator):
    """Put a message into Blender's report (a hook has no operator of its own to report with)."""

    bl_idname = "hdt_btf.report"
    bl_label = "hdt BTF report"
    bl_options = frozenset({"INTERNAL"})

    level: bpy.props.EnumProperty(
        items=[(k, k.title(), "") for k in ("INFO", "WARNING", "ERROR")], default="INFO"
    )
    message: bpy.props.StringProperty()

    def execute(self, context):
        self.report({self.level}, self.message)
        return {"FINISHED"}


#: (level, text) of the last import, for scripts and tests to read
report_log: list[tuple[str, str]] = []


class HdtUSDHook(bpy.types.USDHook):
    """Turns HdtMaterialAPI materials into Cycles OSL BTF materials after a USD import."""

    bl_idname = "hdt_btf_usd_hook"
    bl_label = "hdt BTF"
    bl_description = "hdt assets: the measured BTF as a Cycles OSL material, the preview for EEVEE"

    @staticmethod
    def on_import(import_context) -> bool:
        report_log.clear()
        stage = import_context.get_stage()
        prim_map = _prim_map(import_context)
        for path, ids in prim_map.items():
            prim = stage.GetPrimAtPath(path)
            if not prim or prim.GetTypeName() != "Material" or not is_hdt_material(prim):
                continue
            for material in (x for x in ids if isinstance(x, bpy.types.Material)):
                try:
                    done = import_hdt_material(stage, prim_map, prim, material, _report)
                    _report({"INFO"}, f"{path}: {done}")
                except HdtImportError as exc:
                    _report({"ERROR"}, f"{exc} (kept the preview material)")
        return True


CLASSES = (HDT_BTF_OT_report, HdtUSDHook)


def register() -> None:
    ensure_bundled_modules()
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
