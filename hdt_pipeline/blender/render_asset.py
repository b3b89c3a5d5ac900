"""Import an hdt asset into a fresh Blender and render it with Cycles on the CPU (run *in* Blender).

``BLENDER_PYTHON hdt_pipeline/blender/render_asset.py ASSET OUT.exr [--width W]
[--height H] [--output osl|preview] [--no-addon]`` (with the ``bpy`` wheel's Python,
or ``blender --background --python hdt_pipeline/blender/render_asset.py -- ARGS``).

The add-on is registered from this folder (not installed), the asset imported
with Blender's own USD importer, the scene rendered from the imported camera
with one sample per pixel at the pixel centre (box filter of width 0.01 px,
no denoising, no light paths beyond the camera ray: the material is emission
only), transparent film (alpha = coverage), the Standard view, written as a
float EXR in the scene-linear working space. ``--output preview`` renders the
preview network (the one EEVEE shows) with Cycles instead of the OSL output.
Prints one JSON line ``{"report": [...], "seconds": {...}, "working_space": ...}``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))


def _args() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    p = argparse.ArgumentParser(prog="render_asset.py")
    p.add_argument("asset")
    p.add_argument("out")
    p.add_argument("--width", type=int, default=512)
    p.add_argument("--height", type=int, default=512)
    p.add_argument("--output", choices=("osl", "preview"), default="osl")
    p.add_argument("--no-addon", action="store_true", help="Blender's own import only")
    return p.parse_args(argv)


def use_preview(material) -> None:
    """Make the preview network's output the one every engine renders."""
    outputs = [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    for node in outputs:
        if node.name.startswith("hdt_btf"):
            material.node_tree.nodes.remove(node)
    for node in material.node_tree.nodes:
        if node.bl_idname == "ShaderNodeOutputMaterial":
            node.target = "ALL"
            node.is_active_output = True


def setup_render(scene, width: int, height: int) -> None:
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.shading_system = True
    cy.samples = 1
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 0.01
    cy.max_bounces = 0
    cy.seed = 0
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    settings.color_mode = "RGBA"
    settings.exr_codec = "ZIP"


def main() -> None:
    args = _args()
    t0 = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon = None
    if not args.no_addon:
        sys.path.insert(0, HERE)
        import hdt_btf as addon

        addon.register()
    t1 = time.perf_counter()
    hook_error = ""
    try:
        bpy.ops.wm.usd_import(filepath=os.path.abspath(args.asset))
    except RuntimeError as exc:  # a hook's exception, as Blender reports it
        hook_error = str(exc).strip().splitlines()[-1] if str(exc).strip() else "error"
    t2 = time.perf_counter()
    scene = bpy.context.scene
    cameras = [o for o in scene.objects if o.type == "CAMERA"]
    if not cameras:
        raise SystemExit("render_asset.py: the asset has no camera")
    scene.camera = cameras[0]
    if args.output == "preview":
        for material in bpy.data.materials:
            if material.node_tree is not None:
                use_preview(material)
    setup_render(scene, args.width, args.height)
    scene.render.filepath = os.path.abspath(args.out)
    bpy.ops.render.render(write_still=True)
    t3 = time.perf_counter()
    nodes = {
        m.name: sorted(n.bl_idname for n in m.node_tree.nodes)
        for m in bpy.data.materials
        if m.node_tree is not None
    }
    print(
        "HDT_RESULT "
        + json.dumps(
            {
                "report": [list(r) for r in (addon.report_log if addon else [])],
                "hook_error": hook_error,
                "working_space": bpy.data.colorspace.working_space,
                "materials": nodes,
                "seconds": {
                    "start": round(t1 - t0, 3),
                    "import": round(t2 - t1, 3),
                    "render": round(t3 - t2, 3),
                },
            }
        ),
        flush=True,
    )
    if addon is not None:
        addon.unregister()


if __name__ == "__main__":
    main()
