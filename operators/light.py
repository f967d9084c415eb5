"""The current lighting: the active environment's coefficients turned by ``scene.prt.env_rotation``.

Rotation convention: ``env_rotation`` (Euler XYZ) = ``R`` turns the environment by ``R``, so
the light is ``L'(ω) = L(Rᵀ ω)`` with coefficients ``D(R) c`` (:mod:`prt_addon.rotation`).
The World's Mapping node (POINT) shows ``L_img(M d)``; to keep the visible background in
step, the Mapping rotation becomes ``M0 · Rᵀ`` where ``M0`` is the Mapping rotation the
environment was projected with.

Everything that shows the light — the viewport shader and the "PRT Shading" node groups —
reads it from here; :func:`apply_light` pushes a change to both.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Euler, Matrix

from ..prt_addon import rotation


def active_environment(scene):
    settings = scene.prt
    envs = settings.environments
    if not envs:
        return None
    return envs[min(settings.active_environment, len(envs) - 1)]


def rotation_matrix(scene) -> np.ndarray:
    return np.array(Euler(scene.prt.env_rotation, "XYZ").to_matrix(), dtype=np.float64)


def current_light(scene, K: int | None = None):
    """The rotated light (K, 3) float64 of the active environment, zero-padded or truncated
    to ``K`` coefficients; ``None`` when no environment has been projected."""
    env = active_environment(scene)
    if env is None:
        return None
    coeffs = rotation.rotate_coeffs(env.get_coeffs(), rotation_matrix(scene))
    if K is None:
        return coeffs
    out = np.zeros((K, 3))
    n = min(K, coeffs.shape[0])
    out[:n] = coeffs[:n]
    return out


def light_degree_warning(scene, bake_degree: int) -> str | None:
    env = active_environment(scene)
    if env is not None and env.degree < bake_degree:
        return (f"environment '{env.name}' has degree {env.degree}, the bake {bake_degree}: the "
                "missing bands are zero — project the environment at the bake's degree")
    return None


def sync_world_mapping(scene) -> None:
    """Turn the World's Mapping node with the lighting (adds one if there is none)."""
    env = active_environment(scene)
    world = scene.world
    if env is None or world is None or world.node_tree is None:
        return
    tree = world.node_tree
    tex = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment"), None)
    if tex is None:
        return
    mapping = None
    if tex.inputs["Vector"].is_linked:
        node = tex.inputs["Vector"].links[0].from_node
        mapping = node if node.bl_idname == "ShaderNodeMapping" else None
        if mapping is None:
            return  # a custom vector set-up: leave it alone
    if mapping is None:
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.name = mapping.label = "PRT Mapping"
        coord = tree.nodes.new("ShaderNodeTexCoord")
        coord.name = "PRT Texture Coordinate"
        tree.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        mapping.location = tex.location.x - 200, tex.location.y
        coord.location = tex.location.x - 400, tex.location.y
    M0 = np.array(env.get("mapping_rotation", np.eye(3).ravel().tolist()), dtype=np.float64).reshape(3, 3)
    M = M0 @ rotation_matrix(scene).T
    mapping.vector_type = "POINT"
    mapping.inputs["Rotation"].default_value = Matrix(M.tolist()).to_euler("XYZ")


def apply_light(scene) -> None:
    """Push the current light to the node groups and redraw the viewports."""
    from ..shaders import nodes
    from .redraw import tag_redraw

    light = current_light(scene)
    if light is not None:
        nodes.update_light_values(light, scene.prt.exposure)
        if scene.prt.sync_world:
            sync_world_mapping(scene)
    tag_redraw()


@persistent
def _on_frame_change(scene, *_args):
    """Animated ``env_rotation`` (or active environment) re-lights every frame."""
    if hasattr(scene, "prt") and scene.prt.environments:
        apply_light(scene)


def register():
    if _on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(_on_frame_change)


def unregister():
    if _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)
