"""Run by Blender's Python: import USD assets, each into an empty scene; print what Blender made.

``python blender_import_usd.py JOB...``, a job ``ASSET`` or ``ASSET::OPTION=0|1,...``
whose options go to ``bpy.ops.wm.usd_import`` (``a.usda::merge_parent_xform=0``).
Prints one line ``HDT_RESULT {json}``: per job, per object its type, parent, world matrix and,
for a mesh, each face's vertex indices, world-space vertices, each face's
material, the UV maps, the attributes (name: [domain, type]) and the values of
the ``hdt:`` ones (one per corner, in Blender's corner order).
"""

import json
import sys

import bpy


def mesh_record(obj) -> dict:
    mesh = obj.data
    world = obj.matrix_world
    slots = [s.material.name if s.material else None for s in obj.material_slots]
    ours = [a for a in mesh.attributes if a.name.startswith("hdt:")]
    return {
        "face_vertices": [list(p.vertices) for p in mesh.polygons],
        "world_vertices": [list(world @ v.co) for v in mesh.vertices],
        "face_materials": [slots[p.material_index] if slots else None for p in mesh.polygons],
        "uv_maps": [uv.name for uv in mesh.uv_layers],
        "attributes": {a.name: [a.domain, a.data_type] for a in mesh.attributes},
        "values": {a.name: [_plain(d) for d in a.data] for a in ours},
    }


def _plain(datum):
    for key in ("value", "vector"):
        if hasattr(datum, key):
            v = getattr(datum, key)
            return v if isinstance(v, (bool, int, float)) else list(v)
    raise TypeError(f"attribute data {datum!r} has no value")


def scene_record() -> dict:
    objects = {}
    for obj in bpy.data.objects:
        objects[obj.name] = {
            "type": obj.type,
            "parent": obj.parent.name if obj.parent else None,
            "matrix_world": [list(row) for row in obj.matrix_world],
            **({"mesh": mesh_record(obj)} if obj.type == "MESH" else {}),
        }
    return objects


def main() -> None:
    result = {}
    for job in sys.argv[1:]:
        asset, _, spec = job.partition("::")
        options = {k: bool(int(v)) for k, v in (o.split("=", 1) for o in spec.split(",") if o)}
        bpy.ops.wm.read_factory_settings(use_empty=True)
        if bpy.ops.wm.usd_import(filepath=asset, **options) != {"FINISHED"}:
            raise SystemExit(f"usd_import failed on {job}")
        result[job] = scene_record()
    print("HDT_RESULT " + json.dumps(result))


if __name__ == "__main__":
    main()
