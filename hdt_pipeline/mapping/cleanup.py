"""Mesh cleanup with pymeshlab, keeping per-corner texture coordinates.

The texture coordinates travel through pymeshlab as wedge coordinates (one
per face corner), which its filters carry with the faces they keep; so merged
vertices, removed faces and split non-manifold vertices keep their UVs.
"""

from __future__ import annotations

import numpy as np

from .meshio import MeshData

#: (summary key, pymeshlab filter, what it counts) in the order they run.
STEPS = (
    ("duplicate_vertices", "meshing_remove_duplicate_vertices", "vertices"),
    ("unreferenced_vertices", "meshing_remove_unreferenced_vertices", "vertices"),
    ("null_faces", "meshing_remove_null_faces", "faces"),
    ("duplicate_faces", "meshing_remove_duplicate_faces", "faces"),
    ("non_manifold_edge_faces", "meshing_repair_non_manifold_edges", "faces"),
    ("non_manifold_vertices_split", "meshing_repair_non_manifold_vertices", "vertices"),
)


def clean_mesh(mesh: MeshData) -> tuple[MeshData, dict[str, int]]:
    """Remove duplicate/unreferenced vertices, null/duplicate faces; repair non-manifold parts.

    Returns
    -------
    cleaned : MeshData (texture coordinates kept per corner, float32 precision)
    counts : dict, per step the number of vertices or faces removed (or, for the
        non-manifold vertex repair, vertices added by splitting)
    """
    import pymeshlab

    kwargs = {}
    if mesh.corner_uv is not None:
        kwargs["w_tex_coords_matrix"] = np.asarray(mesh.corner_uv, dtype=np.float64)
    m = pymeshlab.Mesh(
        np.asarray(mesh.points, dtype=np.float64),
        np.asarray(mesh.faces, dtype=np.int32),
        **kwargs,
    )
    ms = pymeshlab.MeshSet()
    ms.add_mesh(m)
    counts: dict[str, int] = {}
    for key, name, what in STEPS:
        cur = ms.current_mesh()
        before = cur.vertex_number() if what == "vertices" else cur.face_number()
        getattr(ms, name)()
        cur = ms.current_mesh()
        after = cur.vertex_number() if what == "vertices" else cur.face_number()
        counts[key] = abs(before - after)
    cur = ms.current_mesh()
    faces = np.asarray(cur.face_matrix(), dtype=np.int64).reshape(-1, 3)
    uv = None
    if mesh.corner_uv is not None:
        uv = np.asarray(cur.wedge_tex_coord_matrix(), dtype=np.float64).reshape(-1, 2)
    cleaned = MeshData(
        points=np.asarray(cur.vertex_matrix(), dtype=np.float64).reshape(-1, 3),
        faces=faces,
        corner_uv=uv,
        meters_per_unit=mesh.meters_per_unit,
    )
    return cleaned, counts
