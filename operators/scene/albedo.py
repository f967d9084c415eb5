"""Per-vertex diffuse albedo from the objects' materials (for interreflection).

Read from each material slot's surface shader: Principled BSDF ``Base Color`` or Diffuse
BSDF ``Color`` — a constant, a colour attribute (Color Attribute / Attribute node) or an
Image Texture sampled at the corner's UV (bilinear, repeat). Corner values are averaged
per vertex over the incident triangle corners, weighted by the corner angle (so a material
seam follows the faces, not how they were triangulated). PRT material copies are read as
the user's original material. A per-object override (``object.prt``) wins.
Values are linear RGB; anything not understood falls back to the socket's default colour
and is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..store.originals import original_of
from .geometry import MeshArrays
from .world_light import image_pixels

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)
_SHADERS = {"ShaderNodeBsdfPrincipled": "Base Color", "ShaderNodeBsdfDiffuse": "Color"}


@dataclass
class AlbedoSource:
    kind: str  # "constant", "attribute", "image"
    color: tuple = DEFAULT_ALBEDO
    attribute: str = ""
    image: object = None
    note: str = ""


def surface_shader(tree):
    """The shader node feeding a material node tree's active output, or None."""
    if tree is None:
        return None
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    out = next((n for n in outs if n.is_active_output), outs[0] if outs else None)
    if out is None or not out.inputs["Surface"].is_linked:
        return None
    return out.inputs["Surface"].links[0].from_node


def surface_color_socket(tree):
    """The base-colour input of the shader feeding a material node tree's active output, or None."""
    shader = surface_shader(tree)
    name = _SHADERS.get(shader.bl_idname) if shader is not None else None
    return shader.inputs[name] if name else None


def material_tree(material):
    """The node tree a material renders with, or None (no material, or 4.x with nodes off)."""
    if material is None or material.node_tree is None:
        return None
    if bpy.app.version < (5, 0, 0) and not material.use_nodes:  # 4.x: nodes switched off
        return None
    return material.node_tree


def _surface_color_socket(material):
    tree = material_tree(material)
    return surface_color_socket(tree) if tree is not None else None


def material_source(material) -> AlbedoSource:
    """How to read the albedo of one material (see module doc)."""
    if material is None:
        return AlbedoSource("constant", DEFAULT_ALBEDO, note="no material: default grey")
    socket = _surface_color_socket(material)
    if socket is None:
        color = tuple(material.diffuse_color)[:3]
        return AlbedoSource("constant", color, note=f"'{material.name}': no Principled/Diffuse "
                            "BSDF, using the viewport colour")
    default = tuple(socket.default_value)[:3]
    if not socket.is_linked:
        return AlbedoSource("constant", default)
    node = socket.links[0].from_node
    if node.bl_idname == "ShaderNodeVertexColor":
        return AlbedoSource("attribute", default, attribute=node.layer_name)
    if node.bl_idname == "ShaderNodeAttribute" and node.attribute_type == "GEOMETRY":
        return AlbedoSource("attribute", default, attribute=node.attribute_name)
    if node.bl_idname == "ShaderNodeTexImage" and node.image is not None:
        return AlbedoSource("image", default, image=node.image)
    return AlbedoSource("constant", default, note=f"'{material.name}': base colour from "
                        f"{node.bl_idname} is not read; using its default colour")


def sources_for(obj) -> list:
    """The albedo source of each material slot — always the user's material, never a PRT copy."""
    slots = [original_of(s.material) for s in obj.material_slots] or [None]
    return [material_source(m) for m in slots]


def needed_attributes(sources) -> set:
    return {s.attribute for s in sources if s.kind == "attribute" and s.attribute}


def _sample_bilinear(pixels: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Sample (H, W, 3) (row 0 at the top) at UVs (N, 2) with repeat wrapping."""
    H, W = pixels.shape[:2]
    x = (uv[:, 0] % 1.0) * W - 0.5
    y = (1.0 - uv[:, 1] % 1.0) * H - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    def px(yy, xx):
        return pixels[yy % H, xx % W]
    return ((1 - fx) * (1 - fy) * px(y0, x0) + fx * (1 - fy) * px(y0, x0 + 1)
            + (1 - fx) * fy * px(y0 + 1, x0) + fx * fy * px(y0 + 1, x0 + 1))


def corner_angles(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Interior angle (T, 3) of each triangle corner, radians (0 for degenerate corners)."""
    p = verts[tris]
    angles = np.zeros(tris.shape)
    for i in range(3):
        a = p[:, (i + 1) % 3] - p[:, i]
        b = p[:, (i + 2) % 3] - p[:, i]
        angles[:, i] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return angles


def corner_albedo(obj, arrays: MeshArrays, sources, notes: list, slot_weights=None) -> np.ndarray:
    """Albedo (T, 3, 3) of every triangle corner, as the material shows it there (unclamped);
    ``slot_weights``: a factor per material slot (a glossy material's diffuse share), or None."""
    corner = _corner_colour(obj, arrays, sources, notes)
    if slot_weights is not None:
        slot = np.clip(arrays.tri_material, 0, len(slot_weights) - 1)
        corner = corner * np.asarray(slot_weights, np.float64)[slot][:, None, None]
    return corner


def _corner_colour(obj, arrays: MeshArrays, sources, notes: list) -> np.ndarray:
    settings = getattr(obj, "prt", None)
    T = arrays.tris.shape[0]
    if settings is not None and settings.use_albedo_override:
        return np.broadcast_to(np.asarray(settings.albedo_override, np.float64), (T, 3, 3)).copy()
    corner = np.zeros((T, 3, 3))
    slot = np.clip(arrays.tri_material, 0, len(sources) - 1)
    image_cache = {}
    for i, src in enumerate(sources):
        sel = slot == i
        if not sel.any():
            continue
        if src.note:
            notes.append(f"{obj.name}: {src.note}")
        values = np.broadcast_to(np.asarray(src.color, np.float64), (int(sel.sum()), 3, 3))
        if src.kind == "attribute":
            colors = (arrays.corner_colors or {}).get(src.attribute)
            if colors is None:
                notes.append(f"{obj.name}: colour attribute '{src.attribute}' not found; using "
                             "the socket colour")
            else:
                values = colors[sel]
        elif src.kind == "image":
            if arrays.corner_uv is None:
                notes.append(f"{obj.name}: image albedo needs a UV map; using the socket colour")
            else:
                key = src.image.name
                if key not in image_cache:
                    image_cache[key] = image_pixels(src.image).astype(np.float64)
                uv = arrays.corner_uv[sel].reshape(-1, 2)
                values = _sample_bilinear(image_cache[key], uv).reshape(-1, 3, 3)
        corner[sel] = values
    return corner


def vertex_albedo(obj, arrays: MeshArrays, sources, notes: list, slot_weights=None) -> np.ndarray:
    """Per-vertex albedo (V, 3) in [0, 1] for ``obj``'s evaluated mesh (``slot_weights``: see
    :func:`corner_albedo`)."""
    V = arrays.verts.shape[0]
    settings = getattr(obj, "prt", None)
    if settings is not None and settings.use_albedo_override:
        return np.tile(np.asarray(settings.albedo_override, np.float64), (V, 1))
    corner = corner_albedo(obj, arrays, sources, notes, slot_weights)
    # each corner weighted by its angle, so material seams follow the faces, not the triangulation
    weight = corner_angles(arrays.verts, arrays.tris).ravel() + 1e-12  # degenerate-only vertices still average
    total = np.zeros((V, 3))
    count = np.bincount(arrays.tris.ravel(), weight, minlength=V)
    for c in range(3):
        total[:, c] = np.bincount(arrays.tris.ravel(), corner[:, :, c].ravel() * weight, minlength=V)
    albedo = np.divide(total, count[:, None], out=np.tile(DEFAULT_ALBEDO, (V, 1)), where=count[:, None] > 0)
    if albedo.max() > 1.0 or albedo.min() < 0.0:
        notes.append(f"{obj.name}: albedo outside [0, 1] clamped")
    return np.clip(albedo, 0.0, 1.0)
