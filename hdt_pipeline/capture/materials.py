"""The procedural materials: a tileable height field, an albedo pattern and a reflectance.

Each material is a frozen parameter dataclass (validated on construction)
whose :meth:`~MaterialParams.surface` draws a :class:`Surface` for an image
size and a seeded generator; the seed changes the random details (jitter,
per-thread and per-loop variation, rotations) but not the kind of pattern.
Lengths are in tile units (1 = the image width), so a material looks the same
at every size.

Registry: :data:`MATERIALS` maps a name to the default parameters.

``towel``    a large floral print (a few flowers and a diamond lattice per tile)
             on terry-cloth loops: ring-shaped bumps on a jittered lattice
``weave``    a plain weave: warp threads along v and weft threads along u going
             over and under each other, with slightly different dyes and ply twist
``leather``  pebbled grain: rounded cells separated by dark creases
``lacquer``  the floral print under a smooth glossy coat: Lambert plus a GGX lobe
             of roughness 0.35 on an almost flat surface, a sharp specular peak
             (the accuracy benchmark of the render's angular interpolation)
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..params import check_choice, check_range
from .patterns import band_noise, jittered_points, nearest_points, pixel_uv, smoothstep, wrap


@dataclasses.dataclass(frozen=True)
class Surface:
    """A material sampled on the pixel grid.

    Attributes
    ----------
    height : (N, N) float32, tile units (1 = image width), 0 at the lowest point
    albedo : (N, N, 3) float32, diffuse reflectance in linear Rec.709, in [0, 1)
    """

    height: np.ndarray
    albedo: np.ndarray


@dataclasses.dataclass(frozen=True)
class MaterialParams:
    """Parameters every material has.

    Attributes
    ----------
    relief : float, (0, 0.1], default per material
        Peak-to-valley height of the relief, in tile units (0.02 = 2.56 px at 128 px).
    roughness : float, [0.1, 1]
        GGX roughness (alpha) of the specular lobe: 0.1 glossy, 1 very rough.
    specular : float, [0, 0.2]
        Fresnel reflectance at normal incidence (0.04 is a typical dielectric).
    fill : float, [0, 0.5]
        Light scattered between fibres, as a fraction of the diffuse response
        to an unshadowed light; keeps shadows from being pitch black.
    penumbra_deg : float, [0.5, 20]
        Angular width of the shadow edge (the light's apparent size), degrees.
    """

    name: ClassVar[str] = ""
    relief: float = 0.02
    roughness: float = 0.5
    specular: float = 0.04
    fill: float = 0.1
    penumbra_deg: float = 3.0

    def __post_init__(self) -> None:
        check_range("relief", self.relief, 0.0, 0.1, lo_open=True)
        check_range("roughness", self.roughness, 0.1, 1.0)
        check_range("specular", self.specular, 0.0, 0.2)
        check_range("fill", self.fill, 0.0, 0.5)
        check_range("penumbra_deg", self.penumbra_deg, 0.5, 20.0)

    def surface(self, size: int, rng: np.random.Generator) -> Surface:
        """Height field and albedo at ``size`` x ``size`` pixels."""
        raise NotImplementedError(f"{type(self).__name__} defines no surface")


def _check_colour(name: str, rgb: tuple[float, ...]) -> None:
    if len(rgb) != 3:
        raise ParameterError(name, f"expected 3 values (R, G, B), got {rgb!r}", value=rgb)
    for c in rgb:
        check_range(name, c, 0.0, 0.95)


def _finish(height: np.ndarray, albedo: np.ndarray, relief: float) -> Surface:
    """Normalise the height to [0, relief] and clip the albedo into [0, 0.95]."""
    h = height - height.min()
    top = h.max()
    h = h * (relief / top) if top > 0 else h
    return Surface(
        height=np.ascontiguousarray(h, dtype=np.float32),
        albedo=np.ascontiguousarray(np.clip(albedo, 0.0, 0.95), dtype=np.float32),
    )


def _mix(base: np.ndarray, colour: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``base`` (H, W, 3) blended towards ``colour`` ((3,) or (H, W, 3)) by ``mask`` (H, W)."""
    return base + (colour - base) * mask[..., None]


# --------------------------------------------------------------------------- towel
@dataclasses.dataclass(frozen=True)
class TowelParams(MaterialParams):
    """Terry towel with a floral print.

    Attributes
    ----------
    loops : int, [4, 96], default 16
        Terry loops per tile side.
    flowers : int, [1, 4], default 2
        Flowers per tile side (two kinds alternate like a chequerboard).
    """

    name: ClassVar[str] = "towel"
    relief: float = 0.012
    roughness: float = 0.7
    specular: float = 0.03
    fill: float = 0.2
    penumbra_deg: float = 4.0
    loops: int = 16
    flowers: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("loops", self.loops, 4, 96, integer=True)
        check_range("flowers", self.flowers, 1, 4, integer=True)

    def surface(self, size: int, rng: np.random.Generator) -> Surface:
        u, v = pixel_uv(size)
        pile, loop_tint = _terry_loops(u, v, self.loops, rng)
        fibres = band_noise(size, rng, 24, 64)
        colour = _floral_print(u, v, self.flowers, 1.0 / size, rng)
        albedo = colour * ((0.5 + 0.5 * pile) * loop_tint)[..., None]
        return _finish(pile + 0.03 * fibres, albedo, self.relief)


def _terry_loops(u, v, loops, rng) -> tuple[np.ndarray, np.ndarray]:
    """Pile height in [0, 1] and a per-loop brightness: both (H, W) float64."""
    points = jittered_points(loops, rng, 0.3)
    n = loops * loops
    scale = rng.uniform(0.7, 1.0, n)
    radius = rng.uniform(0.26, 0.36, n)
    angle = rng.uniform(0.0, np.pi, n)
    tint = rng.uniform(0.9, 1.05, n)
    _, du, dv, idx = nearest_points(u, v, points, count=4)
    ca, sa = np.cos(angle[idx]), np.sin(angle[idx])
    along = (du * ca + dv * sa) * loops / 1.25  # elongated loops, random orientation
    across = (-du * sa + dv * ca) * loops / 0.8
    x = np.hypot(along, across)
    ring = np.exp(-(((x - radius[idx]) / 0.2) ** 2))
    bump = np.exp(-((x / 0.42) ** 2))
    each = scale[idx] * (0.6 * ring + 0.4 * bump)
    top = np.argmax(each, axis=-1)[..., None]
    pile = np.take_along_axis(each, top, axis=-1)[..., 0]
    return pile / pile.max(), np.take_along_axis(tint[idx], top, axis=-1)[..., 0]


def _floral_print(u, v, flowers, px, rng) -> np.ndarray:
    """Colour print: a diamond lattice with a flower in every diamond. (H, W, 3) float64."""
    cream = np.array([0.72, 0.63, 0.47])
    teal = np.array([0.05, 0.32, 0.34])
    leaf = np.array([0.10, 0.33, 0.08])
    kinds = [  # (petal base, petal tip, heart)
        (np.array([0.55, 0.04, 0.08]), np.array([0.85, 0.30, 0.32]), np.array([0.90, 0.62, 0.08])),
        (np.array([0.16, 0.10, 0.50]), np.array([0.45, 0.40, 0.80]), np.array([0.92, 0.78, 0.30])),
    ]
    out = np.broadcast_to(cream, (*u.shape, 3)).copy()
    width = 0.035
    line = np.minimum(np.abs(wrap(flowers * (u + v) + 0.5)), np.abs(wrap(flowers * (u - v) + 0.5)))
    out = _mix(out, teal, smoothstep(width + px * flowers, width - px * flowers, line))
    radius = 0.3 / flowers
    for j in range(flowers):
        for i in range(flowers):
            base, tip, heart = kinds[(i + j) % 2]
            centre = (np.array([i, j]) + 0.5 + rng.uniform(-0.04, 0.04, 2)) / flowers
            petals = int(rng.integers(5, 8))
            turn = rng.uniform(0.0, 2.0 * np.pi)
            du, dv = wrap(u - centre[0]), wrap(v - centre[1])
            r = np.hypot(du, dv)
            ang = np.arctan2(dv, du) - turn
            for beta in (turn + np.pi / petals, turn + np.pi + np.pi / petals):
                a = du * np.cos(beta) + dv * np.sin(beta)
                b = -du * np.sin(beta) + dv * np.cos(beta)
                e = np.hypot((a - 1.0 * radius) / (0.42 * radius), b / (0.17 * radius))
                vein = (0.8 + 0.4 * np.abs(b) / (0.17 * radius))[..., None]
                out = _mix(out, leaf * vein, _edge(e, 1.0, px / (0.17 * radius)))
            lobe = np.abs(np.cos(0.5 * petals * ang))
            edge = radius * (0.5 + 0.5 * lobe)
            shade = np.clip(r / edge, 0.0, 1.0)[..., None]
            petal = (base + (tip - base) * shade) * (0.8 + 0.2 * lobe)[..., None]
            out = _mix(out, petal, _edge(r, edge, px))
            out = _mix(out, heart, _edge(r, 0.2 * radius, px))
    return out


def _edge(x: np.ndarray, limit: np.ndarray | float, px: float) -> np.ndarray:
    """Antialiased mask of ``x < limit``, softened over ``px`` (one pixel in units of ``x``)."""
    return smoothstep(limit + px, limit - px, x)


# --------------------------------------------------------------------------- weave
@dataclasses.dataclass(frozen=True)
class WeaveParams(MaterialParams):
    """Plain weave of round threads.

    Attributes
    ----------
    threads : int, [4, 128], default 24
        Threads per tile side, in each direction.
    warp, weft : (R, G, B) each in [0, 0.95]
        Dye (diffuse albedo) of the warp threads (along v) and weft threads (along u).
    """

    name: ClassVar[str] = "weave"
    relief: float = 0.014
    roughness: float = 0.35
    specular: float = 0.05
    fill: float = 0.08
    penumbra_deg: float = 2.0
    threads: int = 24
    warp: tuple[float, float, float] = (0.07, 0.11, 0.32)
    weft: tuple[float, float, float] = (0.26, 0.27, 0.36)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("threads", self.threads, 4, 128, integer=True)
        _check_colour("warp", self.warp)
        _check_colour("weft", self.weft)

    def surface(self, size: int, rng: np.random.Generator) -> Surface:
        u, v = pixel_uv(size)
        t = self.threads
        h_warp, streak_warp, id_warp = _threads(u, v, t, rng, over_when_even=True)
        h_weft, streak_weft, id_weft = _threads(v, u, t, rng, over_when_even=False)
        tints = rng.uniform(0.88, 1.08, (2, t))
        on_top = h_warp >= h_weft
        warp = np.asarray(self.warp) * (tints[0][id_warp] * (0.85 + 0.15 * streak_warp))[..., None]
        weft = np.asarray(self.weft) * (tints[1][id_weft] * (0.85 + 0.15 * streak_weft))[..., None]
        height = np.maximum(h_warp, h_weft)
        albedo = np.where(on_top[..., None], warp, weft) * (0.55 + 0.45 * height)[..., None]
        fuzz = band_noise(size, rng, 48, 128)
        return _finish(height + 0.03 * fuzz, albedo, self.relief)


def _threads(across_coord, along_coord, count, rng, over_when_even):
    """Height in [0, 1], ply-twist streaks in [0, 1] and thread id of one thread family.

    The threads run along ``along_coord`` and sit at ``(k + 0.5) / count`` in
    ``across_coord``; thread ``k`` passes over crossing thread ``m`` when
    ``k + m`` is even (``over_when_even``) or odd, so the two families interlace.
    """
    offset = rng.uniform(-0.06, 0.06, count)
    width = rng.uniform(0.86, 1.0, count)
    k = np.floor(across_coord * count).astype(np.int64) % count
    across = wrap(across_coord - (k + 0.5 + offset[k]) / count) * count  # in thread spacings
    s = along_coord * count - 0.5  # crossing threads at integer s
    undulation = np.cos(np.pi * (s - k)) * (1.0 if over_when_even else -1.0)
    profile = np.sqrt(np.clip(1.0 - (across / (0.46 * width[k])) ** 2, 0.0, 1.0))
    height = np.sqrt(profile) * (0.4 + 0.6 * (0.5 + 0.5 * undulation))
    streak = 0.5 + 0.5 * np.sin(2.0 * np.pi * (3.0 * s + 1.5 * across))
    return height * (0.96 + 0.04 * streak), streak, k


# --------------------------------------------------------------------------- leather
@dataclasses.dataclass(frozen=True)
class LeatherParams(MaterialParams):
    """Pebbled leather grain.

    Attributes
    ----------
    cells : int, [4, 64], default 16
        Grain cells per tile side.
    colour : (R, G, B) each in [0, 0.95]
        Albedo of the grain tops.
    """

    name: ClassVar[str] = "leather"
    relief: float = 0.01
    roughness: float = 0.3
    specular: float = 0.045
    fill: float = 0.06
    penumbra_deg: float = 2.0
    cells: int = 16
    colour: tuple[float, float, float] = (0.22, 0.09, 0.035)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("cells", self.cells, 4, 64, integer=True)
        _check_colour("colour", self.colour)

    def surface(self, size: int, rng: np.random.Generator) -> Surface:
        u, v = pixel_uv(size)
        points = jittered_points(self.cells, rng, 0.45)
        lift = rng.uniform(0.75, 1.0, self.cells * self.cells)
        dist, _, _, idx = nearest_points(u, v, points, count=2)
        gap = (dist[..., 1] - dist[..., 0]) * self.cells
        pebble = smoothstep(0.0, 0.3, gap)
        dome = pebble * lift[idx[..., 0]] * (1.0 - 0.5 * (dist[..., 0] * self.cells) ** 2)
        mottle = band_noise(u.shape[0], rng, 2, 6)
        pores = band_noise(u.shape[0], rng, 40, 90)
        albedo = (
            np.asarray(self.colour) * ((0.85 + 0.1 * mottle) * (0.45 + 0.55 * pebble))[..., None]
        )
        return _finish(dome + 0.05 * pores, albedo, self.relief)


# --------------------------------------------------------------------------- lacquer
@dataclasses.dataclass(frozen=True)
class LacquerParams(MaterialParams):
    """A printed panel under a glossy coat: little relief, a strong, fairly sharp lobe.

    Attributes
    ----------
    flowers : int, [1, 4], default 2
        Flowers of the print per tile side.
    """

    name: ClassVar[str] = "lacquer"
    relief: float = 0.002
    roughness: float = 0.35
    specular: float = 0.2
    fill: float = 0.0
    penumbra_deg: float = 3.0
    flowers: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("flowers", self.flowers, 1, 4, integer=True)

    def surface(self, size: int, rng: np.random.Generator) -> Surface:
        u, v = pixel_uv(size)
        albedo = 0.5 * _floral_print(u, v, self.flowers, 1.0 / size, rng)
        return _finish(band_noise(size, rng, 2, 6), albedo, self.relief)


#: name -> default parameters of every built-in material.
MATERIALS: dict[str, MaterialParams] = {
    p.name: p for p in (TowelParams(), WeaveParams(), LeatherParams(), LacquerParams())
}


def material_params(name: str | MaterialParams) -> MaterialParams:
    """Parameters of a material given by name (defaults) or as parameters already."""
    if isinstance(name, MaterialParams):
        return name
    check_choice("material", name, MATERIALS)
    return MATERIALS[name]
