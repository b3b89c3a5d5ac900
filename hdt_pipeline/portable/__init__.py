"""The portable BTF package: an asset's BTF as textures any renderer's shader reads.

``hdt package ASSET --target osl --out DIR`` (:func:`write_portable`) writes a
folder that a production renderer (through ``hdt_btf.osl``) or a browser viewer
can evaluate without the store or this toolkit. Renderer-independent: nothing
in it is Blender's or OSL's but the shader file itself.

Layout of ``DIR`` (``manifest.json``, schema ``schemas/portable.schema.json``)
------------------------------------------------------------------------------
Every texture is a tiled (64 x 64), mip-mapped, zip-compressed OpenEXR written
by OpenImageIO's ``make_texture`` and tagged (``oiio:ColorSpace``,
``colorInteropID``); row 0 is the top row. Readers sample the finest level at
texel centres, without filtering.

``atlas.exr`` (half, RGB, the store's working space)
    The held conditions' exemplar images, cell ``k`` at cell row ``k // columns``,
    column ``k % columns`` (``exemplar.height x exemplar.width`` texels each).
    Grey stores are replicated into RGB.
``source_map.exr`` (float, Raw)
    The synthesis source map, ``(row, col, 0)`` into the exemplar per tile texel.
``view_map.exr``, ``light_map.exr`` (float, Raw, 9 channels)
    The barycentric taps and affine weights of the view and light direction sets
    over the polar plane (:mod:`.lookup_maps`).
``cells.exr`` (float, Raw, width = light directions, height = view directions)
    Channel 0: the atlas cell of each (view, light) pair, -1 where not held;
    channel 1: the gain of the cell's condition, ``1 / max(cos theta_light, cos 85 deg)``
    (:func:`hdt_pipeline.lookup.gains.tap_gains`): the shader divides each tap's
    cosine out, blends, clamps at 0 and multiplies by the query light's exact cosine,
    as the lookup does (:mod:`hdt_pipeline.lookup.shading`).
``hdt_btf.osl``
    The shader; its parameters are :func:`.writer.shader_inputs`.
``asset.usda``
    A layer over the asset (as a sublayer) adding the shader ``btf`` to the
    material beside its preview surface (``outputs:osl:surface``).

Which conditions (:mod:`.atlas`): every view (the shader answers any camera)
times the light directions the scene's lights reach on the surface.

Evaluation (what ``hdt render --interp barycentric --angles pixel --samples 1``
does): at a shading point, the local frame from the normal and the asset tangent;
the view taps ``(i, w)`` and, per light, the light taps ``(j, u)`` from the maps;
the value ``max(sum_ij w_i u_j g(i, j) * bilinear(atlas[cell(i, j)] through the
source map at frac(st)), 0) * cos(theta_light)`` with ``g`` the cell's gain
(``cells.exr`` channel 1), times the light's irradiance; the lights add up.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "PortableParams": "params",
    "read_manifest": "manifest",
    "shader_source": "writer",
    "write_portable": "writer",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
