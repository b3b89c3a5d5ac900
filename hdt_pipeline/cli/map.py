"""``hdt map MESH --store STORE.hdt --out ASSET.usda``: the mesh as an OpenUSD asset."""

from __future__ import annotations

import argparse

from ..errors import InputError, ParameterError
from .args import floats
from .context import Context
from .options import add_options, build

#: The flag a light's field (or, for its vector, its kind) is given by.
LIGHT_FLAGS = {"distant": "--light-dir", "sphere": "--light-pos", "intensity": "--light-intensity"}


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
    from ..mapping.params import MapParams

    p.add_argument(
        "mesh",
        help="OBJ, PLY, STL, OFF or USD mesh; a USD asset gets an override layer over it "
        "(--flatten: one self-contained asset)",
    )
    p.add_argument(
        "--store",
        required=True,
        help="the .hdt store whose BTF is mapped, or a UBO2014 .btf file (with --synthesis none)",
    )
    p.add_argument("--out", required=True, help="the asset to write (.usda, .usd, .usdc)")
    add_options(p, MapParams)
    light = dict(action=_LightAction, dest="lights", default=[])
    p.add_argument(
        "--light-dir",
        metavar="X,Y,Z",
        help="direction towards a distant light, in the input's own world frame (repeatable)",
        **light,
    )
    p.add_argument(
        "--light-pos",
        metavar="X,Y,Z",
        help="position of a point (sphere) light, in the input's own world frame and units "
        "(repeatable)",
        **light,
    )
    p.add_argument(
        "--light-intensity",
        metavar="I",
        type=float,
        help="intensity of the light just given (default 1)",
        **light,
    )


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..asset import Light
    from ..mapping import MapParams, map_mesh

    lights = []
    for kind, vec, intensity in args.lights:
        try:
            lights.append(Light(kind, vec, 1.0 if intensity is None else intensity))
        except ParameterError as exc:
            flag = LIGHT_FLAGS[kind if exc.field == "vector" else exc.field]
            raise ParameterError(flag, exc.problem, value=exc.value) from None
    lights = tuple(lights)
    params = build(MapParams, args, lights=lights)
    summary = map_mesh(args.mesh, args.store, params, args.out, ctx.progress("map"))
    ctx.info(
        f"wrote {summary['asset']} ({summary['faces']} faces, {summary['wedges']} wedges, "
        f"{len(summary['lights'])} light(s)) and {summary['texture']}"
    )
    return summary
