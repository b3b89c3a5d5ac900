"""The names of the hdt USD asset, written once (``schemas/usd/README.md`` documents them).

Prim paths, primvar names and the attributes of the codeless ``HdtMaterialAPI``
schema (``schemas/usd/generatedSchema.usda``, the single source of those
attributes: :func:`schema_attributes` reads it, and a test checks that the
tokens here are exactly its attributes). The writer (:mod:`.writer`), the reader
(:mod:`.reader`) and every test that inspects an asset use these names.
"""

from __future__ import annotations

from pathlib import Path

# --------------------------------------------------------------------------- prims
ROOT = "/Asset"
GEO = f"{ROOT}/geo"
MTL = f"{ROOT}/mtl"
SCENE = f"{ROOT}/scene"
SCOPES = (GEO, MTL, SCENE)
MESH = f"{GEO}/mesh"
MATERIAL = f"{MTL}/hdt"
CAMERA = f"{SCENE}/camera"
#: the preview network's shaders under MATERIAL
ST_READER, ST_TO_TEXTURE, BAKED, PREVIEW = "stReader", "stToTexture", "baked", "preview"


def light_path(index: int, root: str = ROOT) -> str:
    """``{root}/scene/light{index}`` (``/Asset/scene/light{index}`` in a flattened asset)."""
    return f"{root}/scene/light{index}"


# --------------------------------------------------------------------------- override layers
#: the scope an override layer adds under the asset's default prim (or at the top) for what
#: it owns: ``{root}/mtl/hdt``, ``{root}/scene/camera``, ``{root}/scene/light{i}``
LAYER_SCOPE = "hdt"


def material_path(root: str = ROOT) -> str:
    """``{root}/mtl/hdt``: the hdt material under an owned root (``/Asset`` when flattened)."""
    return f"{root}/mtl/hdt"


def camera_path(root: str = ROOT) -> str:
    """``{root}/scene/camera``."""
    return f"{root}/scene/camera"


def owned_root(material: str) -> str:
    """The owned root of a material at ``{root}/mtl/hdt`` (the inverse of :func:`material_path`)."""
    return material.rsplit("/", 2)[0] or "/"


# --------------------------------------------------------------------------- primvars
#: the namespace of our primvars (and attributes)
NAMESPACE = "hdt:"
#: ours are namespaced so that an override layer never shadows the asset's own st or tangents
ST = "hdt:st"
TANGENTS = "hdt:tangents"
TANGENT_SIGNS = "hdt:tangentSigns"
#: the direction names of the angle primvars: the camera's, and each light's
VIEW = "View"


def light_direction(index: int) -> str:
    """The direction name of light ``index`` in the angle primvars (``Light{index}``)."""
    return f"Light{index}"


def theta(direction: str) -> str:
    """``hdt:theta{direction}``: float[] vertex, radians in [0, pi/2]."""
    return f"hdt:theta{direction}"


def phi(direction: str) -> str:
    """``hdt:phi{direction}``: float[] faceVarying (the indices of st), radians in [0, 2 pi)."""
    return f"hdt:phi{direction}"


def below_horizon(direction: str) -> str:
    """``hdt:belowHorizon{direction}``: bool[] faceVarying, one flag per face-vertex, *not*
    indexed: USD's ``UsdGeomPrimvar::ComputeFlattened`` (the one taking a VtValue, which
    Blender's importer calls) cannot expand an indexed bool array, and Blender 5.0.1 then
    imports every flag False."""
    return f"hdt:belowHorizon{direction}"


# --------------------------------------------------------------------------- HdtMaterialAPI
API_SCHEMA = "HdtMaterialAPI"
STORE = "hdt:store"
SYNTHESIS = "hdt:synthesis"
TILE_SIZE = "hdt:tileSize"
WORKING_COLORSPACE = "hdt:workingColorSpace"
LIGHT_COUNT = "hdt:lightCount"
MATERIAL_ATTRIBUTES = (STORE, SYNTHESIS, TILE_SIZE, WORKING_COLORSPACE, LIGHT_COUNT)

#: custom int attribute of each light prim: which ``Light{i}`` primvars belong to it
LIGHT_INDEX = "hdt:lightIndex"


def schema_attributes(schema_file: str | Path | None = None) -> dict[str, str]:
    """Attribute name -> USD type name of ``HdtMaterialAPI`` in ``generatedSchema.usda``."""
    from pxr import Sdf

    from ..usd_plugin import plugin_dir

    path = Path(schema_file) if schema_file else plugin_dir() / "generatedSchema.usda"
    layer = Sdf.Layer.FindOrOpen(str(path))
    spec = layer.GetPrimAtPath(f"/{API_SCHEMA}")
    return {str(a.name): str(a.typeName) for a in spec.attributes}
