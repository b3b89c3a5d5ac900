"""A procedural cushion: the demo mesh, and meshes of any size for tests and benchmarks.

Two inflated square panels (front +Z, back -Z) sewn together along their
border: the border vertices are shared (a welded seam), and each panel is
its own UV chart, so the seam is where two charts meet. The front chart
covers st [0, tiles] x [0, tiles], the back chart [tiles, 2 tiles] x [0,
tiles], mirrored in s so that the cloth is not mirrored on the back (both
charts have handedness +1). One st unit is one BTF tile.
"""

from __future__ import annotations

import numpy as np

from .meshio import MeshData


def cushion_mesh(
    segments: int = 64,
    size: float = 0.5,
    thickness: float = 0.16,
    bulge: float = 0.06,
    tiles: int = 4,
) -> MeshData:
    """A cushion of ``2 * segments**2 * 2`` triangles.

    Parameters
    ----------
    segments : int >= 2, quads along each side of a panel
    size : float, side length of the flat square (world units; metres by default)
    thickness : float, full thickness at the centre
    bulge : float, how far the middle of each side bows out, relative to ``size``
    tiles : int >= 1, BTF tiles across one panel

    Returns
    -------
    MeshData with per-corner UVs (tile units).
    """
    n = int(segments)
    u = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(u, u, indexing="ij")  # (n+1, n+1), i along x, j along y
    puff = (1.0 - x**2) ** 0.4 * (1.0 - y**2) ** 0.4
    px = 0.5 * size * x * (1.0 + bulge * 2.0 * (1.0 - y**2))
    py = 0.5 * size * y * (1.0 + bulge * 2.0 * (1.0 - x**2))
    pz = 0.5 * thickness * puff

    front = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    border = np.zeros((n + 1, n + 1), dtype=bool)
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    back = front.copy()
    interior = ~border
    back[interior] = (n + 1) ** 2 + np.arange(int(interior.sum()))
    points = np.concatenate(
        [
            np.stack([px.ravel(), py.ravel(), pz.ravel()], axis=1),
            np.stack([px[interior], py[interior], -pz[interior]], axis=1),
        ]
    )

    qi, qj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    # diagonals run towards the panel's corners, so that no triangle has three
    # border vertices (front and back would share it: a duplicate face)
    towards_corner = ((qi < n // 2) == (qj < n // 2)).ravel()

    def quads(idx: np.ndarray) -> np.ndarray:
        a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
        c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        k = towards_corner
        first = np.where(k[:, None], np.stack([a, b, c], 1), np.stack([a, b, d], 1))
        second = np.where(k[:, None], np.stack([a, c, d], 1), np.stack([b, c, d], 1))
        return np.concatenate([first, second])

    s_front = (x + 1.0) / 2.0 * tiles
    t_panel = (y + 1.0) / 2.0 * tiles
    s_back = tiles + (1.0 - x) / 2.0 * tiles
    uv_front = np.stack([s_front, t_panel], axis=-1).reshape(-1, 2)
    uv_back = np.stack([s_back, t_panel], axis=-1).reshape(-1, 2)
    grid = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    f_front = quads(front)
    f_back = quads(back)[:, ::-1]  # the back panel faces -Z
    g_front = quads(grid)
    g_back = quads(grid)[:, ::-1]
    corner_uv = np.concatenate([uv_front[g_front.ravel()], uv_back[g_back.ravel()]])
    return MeshData(
        points=points,
        faces=np.concatenate([f_front, f_back]).astype(np.int64),
        corner_uv=corner_uv,
    )


def write_obj(path, mesh: MeshData, header: str = "") -> None:
    """Write a MeshData with per-corner UVs as OBJ (``v``, deduplicated ``vt``, ``f v/vt``)."""
    uv = np.asarray(mesh.corner_uv, dtype=np.float64)
    uv_values, uv_index = np.unique(np.round(uv, 6), axis=0, return_inverse=True)
    uv_index = uv_index.reshape(-1, 3) + 1
    faces = mesh.faces + 1
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in mesh.points]
    lines += [f"vt {t[0]:.6f} {t[1]:.6f}" for t in uv_values]
    lines += [
        f"f {a}/{ta} {b}/{tb} {c}/{tc}"
        for (a, b, c), (ta, tb, tc) in zip(faces.tolist(), uv_index.tolist(), strict=True)
    ]
    with open(path, "w", encoding="ascii") as fh:
        fh.write("\n".join(lines) + "\n")
