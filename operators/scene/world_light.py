"""Read a scene's World into SH coefficients (bpy side of :mod:`prt_addon.envmap`).

The World is read **as diffuse rays see it** — what lights a surface: every Light Path
node is first replaced (in a temporary copy; the user's World is never touched) by the
values a diffuse bounce reaching the World has (Is Camera Ray 0, Is Diffuse Ray 1, Ray
Depth 1, …), and Mix Shaders whose factor is then exactly 0 or 1 are folded away, so the
common *Is Camera Ray* trick (a black or blurred background to the camera, an HDRI to
lighting) projects the lighting HDRI.

Recognised exactly: World Output ← Background (unlinked Strength) ← either an unlinked
Color, or an Environment Texture (equirect image, colour space honoured) optionally fed by
a POINT/TEXTURE/VECTOR Mapping node (rotation only) and a Texture Coordinate *Generated*
output. Anything else (sky textures, colour mixes, procedural worlds) is rendered once to an
equirect image with a Cycles panoramic camera and projected, so every World works.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Euler

from ...prt_addon import envmap


class WorldError(ValueError):
    """The World cannot be read; the message says why and what to do."""


@dataclass
class WorldLight:
    """What :func:`world_light` found: the coefficients and how they were obtained."""

    coeffs: np.ndarray  # (K, 3) float64
    source: str  # "constant", "image", "render"
    detail: str = ""
    warnings: list = field(default_factory=list)
    mapping_rotation: np.ndarray | None = None  # R of the World's Mapping (lookup at R d)


@dataclass
class _EnvParts:
    strength: float
    color: tuple | None = None
    image: object = None
    rotation: np.ndarray | None = None


def _active_output(tree):
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
    active = [n for n in outs if n.is_active_output]
    return (active or outs or [None])[0]


def _linked_node(socket):
    if not socket.is_linked:
        return None, None
    link = socket.links[0]
    if not link.is_valid or link.is_muted:
        return None, None
    return link.from_node, link.from_socket


def _mapping_rotation(node) -> np.ndarray | None:
    """The matrix R with lookup at ``R @ d`` for a pure-rotation Mapping node, else None.

    VECTOR is POINT without the translation (a direction is not moved), so it reads alike."""
    if node.vector_type not in {"POINT", "TEXTURE", "VECTOR"}:
        return None
    inputs = {s.name: s for s in node.inputs}
    for name in ("Location", "Rotation", "Scale"):
        if name in inputs and inputs[name].is_linked:
            return None
    if node.vector_type != "VECTOR" and any(abs(v) > 1e-9 for v in inputs["Location"].default_value):
        return None
    if any(abs(v - 1.0) > 1e-9 for v in inputs["Scale"].default_value):
        return None
    R = np.array(Euler(inputs["Rotation"].default_value, "XYZ").to_matrix(), dtype=np.float64)
    return R.T if node.vector_type == "TEXTURE" else R


def _parse(world) -> _EnvParts | None:
    """Recognise the simple World layouts; ``None`` means "render it instead"."""
    tree = world.node_tree
    legacy_off = bpy.app.version < (5, 0, 0) and not world.use_nodes  # 4.x: colour only
    if tree is None or legacy_off:
        return _EnvParts(strength=1.0, color=tuple(world.color))
    out = _active_output(tree)
    if out is None:
        raise WorldError(f"World '{world.name}' has no World Output node")
    bg, _ = _linked_node(out.inputs["Surface"])
    if bg is None:
        raise WorldError(f"World '{world.name}': nothing is connected to World Output › Surface")
    if bg.bl_idname != "ShaderNodeBackground":
        return None
    if bg.inputs["Strength"].is_linked:
        return None
    strength = float(bg.inputs["Strength"].default_value)
    tex, _ = _linked_node(bg.inputs["Color"])
    if tex is None:
        return _EnvParts(strength=strength, color=tuple(bg.inputs["Color"].default_value)[:3])
    if tex.bl_idname != "ShaderNodeTexEnvironment" or tex.projection != "EQUIRECTANGULAR":
        return None
    if tex.image is None:
        raise WorldError(f"World '{world.name}': Environment Texture '{tex.name}' has no image")
    rotation = None
    vec, vec_socket = _linked_node(tex.inputs["Vector"])
    if vec is not None:
        if vec.bl_idname != "ShaderNodeMapping":
            if not (vec.bl_idname == "ShaderNodeTexCoord" and vec_socket.name == "Generated"):
                return None
        else:
            rotation = _mapping_rotation(vec)
            if rotation is None:
                return None
            src, src_socket = _linked_node(vec.inputs["Vector"])
            # an unlinked Mapping input is the vector (0, 0, 0), not the view direction
            if src is None or not (src.bl_idname == "ShaderNodeTexCoord" and src_socket.name == "Generated"):
                return None
    return _EnvParts(strength=strength, image=tex.image, rotation=rotation)


def image_pixels(image) -> np.ndarray:
    """A bpy image as linear RGB ``(H, W, 3)`` float32, row 0 at the top.

    Float images are scene-linear already; byte images in an sRGB colour space are
    decoded; 'Non-Color' / linear spaces are taken as they are.
    """
    try:
        w, h = image.size
        has_data = image.has_data or (image.pixels and len(image.pixels) > 0)
    except RuntimeError:
        has_data = False
    if not has_data or w == 0 or h == 0:
        path = bpy.path.abspath(image.filepath) if image.filepath else "(no file)"
        raise WorldError(f"image '{image.name}' cannot be loaded: {path}")
    buf = np.empty(w * h * image.channels, dtype=np.float32)
    image.pixels.foreach_get(buf)
    px = buf.reshape(h, w, image.channels)[::-1]
    px = px[:, :, :3] if image.channels >= 3 else np.repeat(px[:, :, :1], 3, axis=2)
    space = image.colorspace_settings.name
    if not image.is_float and space in {"sRGB", "sRGB EOTF"}:
        px = envmap.srgb_to_linear(px)
    return np.ascontiguousarray(px)


# What a diffuse bounce that reaches the World reports through a Light Path node.
DIFFUSE_RAY = {
    "Is Camera Ray": 0.0, "Is Shadow Ray": 0.0, "Is Diffuse Ray": 1.0, "Is Glossy Ray": 0.0,
    "Is Singular Ray": 0.0, "Is Reflection Ray": 1.0, "Is Transmission Ray": 0.0,
    "Is Volume Scatter Ray": 0.0, "Ray Length": 1e30, "Ray Depth": 1.0, "Diffuse Depth": 1.0,
    "Glossy Depth": 0.0, "Transparent Depth": 0.0, "Transmission Depth": 0.0,
}


def _replace_light_paths(tree) -> int:
    """Replace every Light Path output in ``tree`` by a Value node of :data:`DIFFUSE_RAY`."""
    count = 0
    for node in [n for n in tree.nodes if n.bl_idname == "ShaderNodeLightPath"]:
        for out in node.outputs:
            for link in list(out.links):
                value = tree.nodes.new("ShaderNodeValue")
                value.outputs[0].default_value = DIFFUSE_RAY.get(out.name, 0.0)
                tree.links.new(value.outputs[0], link.to_socket)
        tree.nodes.remove(node)
        count += 1
    return count


def _constant_fac(mix):
    socket = mix.inputs["Fac"]
    if not socket.is_linked:
        return socket.default_value
    src = socket.links[0].from_node
    return src.outputs[0].default_value if src.bl_idname == "ShaderNodeValue" else None


def _fold_mix_shaders(tree) -> None:
    """Bypass Mix Shaders whose factor is exactly 0 or 1 (and whose chosen input is linked)."""
    changed = True
    while changed:
        changed = False
        for mix in [n for n in tree.nodes if n.bl_idname == "ShaderNodeMixShader"]:
            fac = _constant_fac(mix)
            if fac not in (0.0, 1.0):
                continue
            chosen = mix.inputs[1 if fac == 0.0 else 2]
            if not chosen.is_linked:
                continue
            source = chosen.links[0].from_socket
            for link in list(mix.outputs[0].links):
                tree.links.new(source, link.to_socket)
            tree.nodes.remove(mix)
            changed = True


def diffuse_view(world):
    """``world`` as diffuse rays see it: the World itself if it has no Light Path node, else a
    temporary copy with Light Path replaced and Mix Shaders folded (the caller removes it)."""
    tree = world.node_tree
    if tree is None or not any(n.bl_idname == "ShaderNodeLightPath" for n in tree.nodes):
        return world
    view = world.copy()
    view.name = f"PRT diffuse view of {world.name}"
    _replace_light_paths(view.node_tree)
    _fold_mix_shaders(view.node_tree)
    return view


def world_light(scene, L: int, render_size: int = 256, render_samples: int = 64) -> WorldLight:
    """Project ``scene.world``, as diffuse rays see it, onto SH of degree ``L`` (Blender world frame)."""
    world = scene.world
    if world is None:
        raise WorldError("the scene has no World: add one in Properties › World")
    view = diffuse_view(world)
    try:
        light = _project(scene, view, L, render_size, render_samples)
    finally:
        if view is not world:
            bpy.data.worlds.remove(view)
    if view is not world:
        light.detail += ", Light Path read as a diffuse ray"
    if np.max(np.abs(light.coeffs[0])) < 1e-9:
        light.warnings.append(f"World '{world.name}' is black as diffuse rays see it: the PRT shading will be "
                              "black (check its Strength, or a Light Path mix that gives lighting nothing)")
    return light


def _project(scene, world, L, render_size, render_samples) -> WorldLight:
    parts = _parse(world)
    if parts is None:
        px = render_world_equirect(scene, render_size, render_samples, world=world)
        return WorldLight(envmap.project_equirect(px, L), "render",
                          f"rendered {2 * render_size}×{render_size} with Cycles")
    if parts.color is not None:
        rgb = np.asarray(parts.color[:3], np.float64) * parts.strength
        return WorldLight(envmap.project_constant(rgb, L), "constant", f"colour {tuple(rgb)}")
    warnings: list = []
    px = envmap.sanitize(image_pixels(parts.image), warnings)
    coeffs = envmap.project_equirect(px, L, rotation=parts.rotation) * parts.strength
    return WorldLight(coeffs, "image", f"image '{parts.image.name}'", warnings, parts.rotation)


def render_world_equirect(scene, size: int = 256, samples: int = 64, world=None) -> np.ndarray:
    """Render ``world`` (default ``scene.world``) alone to a ``(size, 2·size, 3)`` equirect with Cycles.

    A temporary scene holds a panoramic camera aligned so pixel (u, v) is the world
    direction of Blender's equirect convention; it is removed afterwards, so the
    user's data is untouched.
    """
    tmp = bpy.data.scenes.new("PRT_world_capture")
    cam_data = bpy.data.cameras.new("PRT_world_capture")
    cam = bpy.data.objects.new("PRT_world_capture", cam_data)
    fd, path = tempfile.mkstemp(suffix=".exr", prefix="prt_world_")
    os.close(fd)
    try:
        tmp.world = world or scene.world
        tmp.collection.objects.link(cam)
        tmp.camera = cam
        cam_data.type = "PANO"
        cam_data.panorama_type = "EQUIRECTANGULAR"
        # Camera looks along its −Z; this orientation puts world +X at u = 0.5, +Z up.
        cam.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)
        r = tmp.render
        r.engine = "CYCLES"
        r.resolution_x, r.resolution_y, r.resolution_percentage = 2 * size, size, 100
        r.film_transparent = False
        r.image_settings.file_format = "OPEN_EXR"
        r.image_settings.color_depth = "32"
        r.filepath = path
        tmp.cycles.samples = samples
        tmp.cycles.use_denoising = False
        tmp.cycles.device = "CPU"
        tmp.view_settings.view_transform = "Standard"
        tmp.view_settings.look = "None"
        bpy.ops.render.render(write_still=True, scene=tmp.name)
        return envmap.load_image(path).pixels
    finally:
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        bpy.data.scenes.remove(tmp)
        try:
            os.remove(path)
        except OSError:
            pass
