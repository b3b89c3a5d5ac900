"""``hdt package ASSET --out ASSET.usdz`` (the asset and its baked texture in one file) or
``hdt package ASSET --target osl --out DIR`` (the portable BTF package and its OSL shader,
:mod:`hdt_pipeline.portable`; the options besides the outputs are the fields of
:class:`~hdt_pipeline.portable.PortableParams`).
"""

from __future__ import annotations

import argparse

from .context import Context
from .options import add_options, build

TARGETS = ("usdz", "osl")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..portable.params import PortableParams

    p.add_argument("asset", help="an asset written by `hdt map`")
    p.add_argument(
        "--target",
        choices=TARGETS,
        default="usdz",
        help="usdz: one .usdz file; osl: a folder with the BTF as textures, the OSL shader, "
        "its manifest and a USD layer adding the shader to the material (default: usdz)",
    )
    p.add_argument("--out", required=True, help="the .usdz (usdz) or the folder (osl) to write")
    add_options(p, PortableParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    if args.target == "osl":
        from ..portable import PortableParams, write_portable

        summary = write_portable(
            args.asset, args.out, build(PortableParams, args), ctx.progress("package")
        )
        ctx.info(
            f"wrote {summary['out']}: {summary['conditions_held']} of "
            f"{summary['conditions_total']} conditions, {summary['bytes'] / 1e6:.1f} MB "
            f"(store {summary['store_bytes'] / 1e6:.1f} MB)"
        )
        return summary
    from ..mapping import package_asset

    summary = package_asset(args.asset, args.out)
    ctx.info(f"wrote {summary['usdz']} ({', '.join(summary['files'])})")
    return summary
