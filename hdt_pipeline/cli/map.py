"""``hdt map MESH --store STORE.hdt --out ASSET.usda``: the mesh as an OpenUSD asset."""

from __future__ import annotations

import argparse

from ..errors import InputError
from .args import floats
from .context import Context


class _LightAction(argparse.Action):
    """``--light-dir``/``--light-pos`` append a light; ``--light-intensity`` sets the last one's."""

    def __call__(self, parser, namespace, values, option_string=None):
        lights = list(getattr(namespace, "lights", None) or [])
        if option_string == "--light-intensity":
            if not lights:
                parser.error("--light-intensity must follow a --light-dir or --light-pos")
            kind, vec, _ = lights[-1]
            lights[-1] = (kind, vec, values)
        else:
            kind = "distant" if option_string == "--light-dir" else "sphere"
            try:
                vec = floats(option_string, values, 3)
            except InputError as exc:
                parser.error(str(exc))
            lights.append((kind, vec, None))
        namespace.lights = lights


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", help="OBJ, PLY, STL, OFF or USD mesh")
    p.add_argument("--store", required=True, help="the .hdt store whose BTF is mapped")
    p.add_argument("--synthesis", default="none", help='synthesis name, or "none" (the exemplar)')
    p.add_argument("--out", required=True, help="the asset to write (.usda, .usd, .usdc)")
    p.add_argument("--scene", help="USD scene with a camera and/or lights to map for")
    p.add_argument("--camera-pos", help="X,Y,Z camera position (replaces the scene's camera)")
    p.add_argument("--camera-target", help="X,Y,Z the camera looks at (default: mesh centre)")
    p.add_argument("--camera-up", default="0,1,0", help="X,Y,Z up direction (default 0,1,0)")
    p.add_argument("--fov", type=float, default=40.0, help="vertical field of view, degrees")
    light = dict(action=_LightAction, dest="lights", default=[])
    p.add_argument(
        "--light-dir",
        metavar="X,Y,Z",
        help="direction towards a distant light (repeatable)",
        **light,
    )
    p.add_argument(
        "--light-pos",
        metavar="X,Y,Z",
        help="position of a point (sphere) light (repeatable)",
        **light,
    )
    p.add_argument(
        "--light-intensity",
        metavar="I",
        type=float,
        help="intensity of the light just given (default 1)",
        **light,
    )
    p.add_argument("--tile-size", type=float, help="world units one tile covers")
    p.add_argument(
        "--unwrap",
        default="auto",
        choices=("auto", "always", "never"),
        help="auto: xatlas only when the mesh has no UVs",
    )
    p.add_argument("--bake-size", type=int, default=1024, help="baked texture size (longer side)")
    p.add_argument("--meters-per-unit", type=float, help="stage metersPerUnit (default: input's)")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..asset import Light
    from ..mapping import MapParams, map_mesh

    lights = tuple(
        Light(kind, vec, 1.0 if intensity is None else intensity)
        for kind, vec, intensity in args.lights
    )
    params = MapParams(
        synthesis=args.synthesis,
        scene=args.scene,
        camera_pos=floats("--camera-pos", args.camera_pos, 3) if args.camera_pos else None,
        camera_target=floats("--camera-target", args.camera_target, 3)
        if args.camera_target
        else None,
        camera_up=floats("--camera-up", args.camera_up, 3),
        fov=args.fov,
        lights=lights,
        tile_size=args.tile_size,
        unwrap=args.unwrap,
        bake_size=args.bake_size,
        meters_per_unit=args.meters_per_unit,
    )
    summary = map_mesh(args.mesh, args.store, params, args.out, ctx.progress("map"))
    ctx.info(
        f"wrote {summary['asset']} ({summary['faces']} faces, {summary['wedges']} wedges, "
        f"{len(summary['lights'])} light(s)) and {summary['texture']}"
    )
    return summary
