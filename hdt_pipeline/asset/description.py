"""The one description of an asset that baking and rendering read: :class:`Scene`.

Everything is *per triangle corner*: an attribute, whatever its USD
interpolation, is an array ``(T, 3, ...)``, so interpolating it at a sample of
triangle ``f`` with barycentrics ``b`` is ``sum_k b[k] * attr[f, k]``
(:func:`hdt_pipeline.raster.interpolate`). Geometry (points, normals, tangents,
camera, lights) is in world space. :func:`hdt_pipeline.asset.read_asset` builds
it from a file; :func:`corner_scene` from what the writer is given (``hdt map``
bakes from it before anything is written).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..grids import to_vector
from .scene import Camera, Light


@dataclasses.dataclass(frozen=True)
class DirectionAngles:
    """The angle primvars of one direction (the camera's or a light's) over a mesh.

    Attributes
    ----------
    theta : (V,) float32 radians, per vertex
    phi : (W,) float32 radians, per wedge
    below : (V,) bool, the direction was below the horizon at the vertex
    """

    theta: np.ndarray
    phi: np.ndarray
    below: np.ndarray

    @property
    def below_count(self) -> int:
        return int(self.below.sum())


@dataclasses.dataclass(frozen=True)
class Material:
    """The ``HdtMaterialAPI`` attributes of the asset's material.

    ``store`` is absolute (resolved against the asset's folder).
    """

    store: Path
    synthesis: str
    tile_size: float
    working_colorspace: str
    light_count: int


@dataclasses.dataclass(frozen=True)
class Scene:
    """A triangulated mesh with its camera, lights and material.

    Attributes (``T`` = number of triangles, ``L`` = number of lights)
    ----------
    path : the asset file (or the one about to be written)
    points : (T, 3, 3) float64 world positions per corner
    normals : (T, 3, 3) float64 world unit normals per corner, or None
    st : (T, 3, 2) float64 texture coordinates in tile units
    tangents : (T, 3, 3) float64 world unit tangents along +s, or None
    signs : (T, 3) float64 tangent handedness (+1 / -1), or None
    view_dirs : (T, 3, 3) float64 unit vector of the view per corner in the local
        frame (from the ``hdt:thetaView`` / ``hdt:phiView`` primvars), or None
    light_dirs : (L, T, 3, 3) float64 the same per light, or None
    light_below : (L, T, 3) float64 1 where the light is below the horizon (the
        ``hdt:belowHorizonLight{i}`` flags, or theta clamped at pi/2 without them), or None
    cull : int
        +1 cull faces wound clockwise as seen (right-handed), -1 the opposite,
        0 double-sided (no culling).
    camera : the camera at the time read (one sample)
    lights : in the order of their ``hdt:lightIndex``
    material
    """

    path: Path
    points: np.ndarray
    normals: np.ndarray | None
    st: np.ndarray
    tangents: np.ndarray | None
    signs: np.ndarray | None
    view_dirs: np.ndarray | None
    light_dirs: np.ndarray | None
    light_below: np.ndarray | None
    cull: int
    camera: Camera
    lights: tuple[Light, ...]
    material: Material

    @property
    def n_triangles(self) -> int:
        return int(self.points.shape[0])


def corner_directions(
    angles: DirectionAngles, corner_vertex: np.ndarray, corner_wedge: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit local vectors (T, 3, 3) and below flags (T, 3) float64 of one direction's angles."""
    theta = np.asarray(angles.theta, dtype=np.float64)[corner_vertex]
    phi = np.asarray(angles.phi, dtype=np.float64)[corner_wedge]
    below = np.asarray(angles.below)[corner_vertex]
    return to_vector(theta, phi), below.astype(np.float64)


def corner_scene(
    path: Path,
    points: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray,
    st: np.ndarray,
    corner_wedge: np.ndarray,
    tangents: np.ndarray,
    signs: np.ndarray,
    view: DirectionAngles,
    lights: list[DirectionAngles],
    camera: Camera,
    scene_lights: tuple[Light, ...],
    material: Material,
) -> Scene:
    """The :class:`Scene` of a mapped mesh in memory (what :func:`.write_asset` is given).

    Parameters
    ----------
    points : (V, 3); faces : (F, 3) int; normals : (V, 3) unit
    st : (W, 2) wedge texture coordinates; corner_wedge : (F * 3,) int
    tangents : (W, 3); signs : (W,)
    view : the camera's angles (one time sample); lights : one per light
    """
    vertex = np.asarray(faces, dtype=np.int64)
    wedge = np.asarray(corner_wedge, dtype=np.int64).reshape(-1, 3)
    per_light = [corner_directions(a, vertex, wedge) for a in lights]
    return Scene(
        path=Path(path),
        points=np.asarray(points, dtype=np.float64)[vertex],
        normals=np.asarray(normals, dtype=np.float64)[vertex],
        st=np.asarray(st, dtype=np.float64)[wedge],
        tangents=np.asarray(tangents, dtype=np.float64)[wedge],
        signs=np.where(np.asarray(signs)[wedge] < 0, -1.0, 1.0),
        view_dirs=corner_directions(view, vertex, wedge)[0],
        light_dirs=np.stack([d for d, _ in per_light]),
        light_below=np.stack([b for _, b in per_light]),
        cull=1,
        camera=camera,
        lights=tuple(scene_lights),
        material=material,
    )
