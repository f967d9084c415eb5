"""Node groups of texel bakes for Eevee and Cycles.

Two groups per baked object's material:

* the **layout group** ``PRT Shading L{degree} {Mono|RGB} Texels`` — the same body as the vertex
  group (:func:`shaders.nodes._fill`: ``Σ_k L_k T_k``, light from the scene, exposure, albedo),
  its float stream read from the inputs ``T{i}`` (vector: floats 4i…4i+2) and ``T{i} Alpha``
  (float 4i+3) instead of attributes;
* the object's **source group** ``PRT Texels <object>`` — a UV Map node (the bake's UV map),
  and per tile ``i`` a Vector Math *Multiply Add* (``uv · scale + offset``,
  :meth:`prt_addon.texels.Atlas.uv_transform`) into an Image Texture of the object's atlas
  (Linear, Extend, Non-Color), its Color and Alpha to the outputs ``T{i}``, ``T{i} Alpha``.

Every tile reads the same image with the same sampler settings, so a material costs one
texture sampler whatever the degree.
"""

from __future__ import annotations

import bpy

from ..prt_addon import packing, sh, texels
from . import nodes

SOURCE_PREFIX = "PRT Texels"
TEXEL_GROUP_VERSION = 1


def layout_group_name(degree: int, rgb: bool) -> str:
    return f"{nodes.group_name(degree, rgb)} Texels"


def source_group_name(obj) -> str:
    return f"{SOURCE_PREFIX} {obj.name}"


def _tile_sockets(iface, n_tiles: int, in_out: str) -> None:
    for i in range(n_tiles):
        iface.new_socket(f"T{i}", in_out=in_out, socket_type="NodeSocketVector")
        iface.new_socket(f"T{i} Alpha", in_out=in_out, socket_type="NodeSocketFloat")


def _layout_tree(name: str, version: int, n_tiles: int):
    """``(group, True)``: the group ``name`` emptied, with the Albedo and tile inputs and the Color
    output, to fill; ``(group, False)`` when it is already of ``version``."""
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get("prt_group_version") == version:
        return existing, False
    tree = existing if existing is not None else bpy.data.node_groups.new(name, "ShaderNodeTree")
    tree.interface.clear()
    nodes._interface(tree)
    _tile_sockets(tree.interface, n_tiles, "INPUT")
    tree.nodes.clear()
    return tree, True


def build_layout_group(degree: int, rgb: bool):
    """Create (or return) the layout group of texel bakes of this degree and colour."""
    tree, fill = _layout_tree(layout_group_name(degree, rgb), TEXEL_GROUP_VERSION,
                              packing.attribute_count(sh.sh_count(degree), rgb))
    if not fill:
        return tree

    def stream(tree, n):
        g_in = next(node for node in tree.nodes if node.bl_idname == "NodeGroupInput")
        out = []
        for i in range(n):
            out += nodes._separate(tree, g_in.outputs[f"T{i}"], g_in.outputs[f"T{i} Alpha"], -200 * i)
        return out

    nodes._fill(tree, degree, rgb, stream)
    tree["prt_degree"], tree["prt_rgb"], tree["prt_texels"] = degree, rgb, True
    tree["prt_group_version"] = TEXEL_GROUP_VERSION
    return tree


def build_source_group(obj, image, uv_map: str, meta, floats: int | None = None):
    """(Re)build ``obj``'s source group reading ``image`` through ``uv_map`` (``meta``: the bake's
    :class:`prt_addon.bake_meta.BakeMeta`): an atlas of the bake's stream, or of ``floats`` values a
    texel whose tiles are all read (a glossy texel bake's incident image)."""
    name = source_group_name(obj)
    tree = bpy.data.node_groups.get(name) or bpy.data.node_groups.new(name, "ShaderNodeTree")
    tree.interface.clear()
    atlas = texels.Atlas(meta.resolution, meta.resolution, texels.stream_floats(meta.K, meta.rgb)
                         if floats is None else floats)
    n_tiles = packing.attribute_count(meta.K, meta.rgb) if floats is None else atlas.tiles
    _tile_sockets(tree.interface, n_tiles, "OUTPUT")
    tree.nodes.clear()
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = uv_map
    uv.location = (-600, 0)
    out = tree.nodes.new("NodeGroupOutput")
    out.location = (400, 0)
    for i in range(n_tiles):
        scale, offset = atlas.uv_transform(i)
        place = tree.nodes.new("ShaderNodeVectorMath")
        place.operation = "MULTIPLY_ADD"
        place.location = (-350, -250 * i)
        tree.links.new(uv.outputs["UV"], place.inputs[0])
        place.inputs[1].default_value = (float(scale[0]), float(scale[1]), 0.0)
        place.inputs[2].default_value = (float(offset[0]), float(offset[1]), 0.0)
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image = image
        tex.interpolation = "Linear"
        tex.extension = "EXTEND"
        tex.name = tex.label = f"PRT Tile {i}"
        tex.location = (-100, -250 * i)
        tree.links.new(place.outputs["Vector"], tex.inputs["Vector"])
        tree.links.new(tex.outputs["Color"], out.inputs[f"T{i}"])
        tree.links.new(tex.outputs["Alpha"], out.inputs[f"T{i} Alpha"])
    tree["prt_texel_source"] = True
    return tree


RADIANCE_GROUP_VERSION = 1


def build_radiance_layout_group(rgb: bool):
    """The layout group of a texel bake beyond the texel layout groups (any degree): its input
    ``T0`` is the radiance the light handler writes per texel
    (:mod:`operators.kinds.texel_radiance`), times the exposure (and the albedo for mono)."""
    tree, fill = _layout_tree(f"{nodes.RADIANCE_PREFIX} {'RGB' if rgb else 'Mono'} Texels", RADIANCE_GROUP_VERSION, 1)
    if not fill:
        return tree
    g_in, g_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    g_in.location, g_out.location = (-600, 0), (600, 0)
    exposure = nodes._scene_value(tree.nodes, "PRT Exposure", nodes.EXPOSURE_PROPERTY, (-600, -250))
    out = nodes._vmath(tree.nodes, "SCALE", 0, 0)
    tree.links.new(g_in.outputs["T0"], out.inputs[0])
    tree.links.new(exposure.outputs["Fac"], out.inputs["Scale"])
    if not rgb:
        tinted = nodes._vmath(tree.nodes, "MULTIPLY", 300, 0)
        tree.links.new(out.outputs["Vector"], tinted.inputs[0])
        tree.links.new(g_in.outputs["Albedo"], tinted.inputs[1])
        out = tinted
    tree.links.new(out.outputs["Vector"], g_out.inputs["Color"])
    tree["prt_rgb"], tree["prt_texels"], tree["prt_group_version"] = rgb, True, RADIANCE_GROUP_VERSION
    return tree


def build_radiance_source_group(obj, image, uv_map: str):
    """(Re)build ``obj``'s source group reading its radiance ``image`` through ``uv_map``: one tile."""
    name = source_group_name(obj)
    tree = bpy.data.node_groups.get(name) or bpy.data.node_groups.new(name, "ShaderNodeTree")
    tree.interface.clear()
    _tile_sockets(tree.interface, 1, "OUTPUT")
    tree.nodes.clear()
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = uv_map
    uv.location = (-400, 0)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = image, "Linear", "EXTEND"
    tex.name = tex.label = "PRT Radiance"
    tex.location = (-100, 0)
    out = tree.nodes.new("NodeGroupOutput")
    out.location = (200, 0)
    tree.links.new(uv.outputs["UV"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], out.inputs["T0"])
    tree.links.new(tex.outputs["Alpha"], out.inputs["T0 Alpha"])
    tree["prt_texel_source"] = True
    return tree
