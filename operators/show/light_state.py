"""The current lighting: the active environment's coefficients turned by ``scene.prt.env_rotation``.

Rotation convention: ``env_rotation`` (Euler XYZ) = ``R`` turns the environment by ``R``, so
the light is ``L'(ω) = L(Rᵀ ω)`` with coefficients ``D(R) c`` (:mod:`prt_addon.rotation`).
The World's Mapping node (POINT) shows ``L_img(M d)``; to keep the visible background in
step, *Rotate World* (:mod:`.world_sync`) sets the Mapping rotation to ``M0 · Rᵀ`` where
``M0`` is the Mapping rotation the environment was projected with.

Everything that shows the light — the viewport shader and the "PRT Shading" node groups —
reads it from here; :func:`apply_light` pushes a change to both: the node groups read the
scene's light properties (:func:`shaders.nodes.update_light_values`, written once per change),
the viewport reads :func:`current_light` when it draws.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Euler

from ...prt_addon import rotation, sh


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
    return coeffs if K is None else sh.fit_coeffs(coeffs, K)


def from_scene_world(scene, env) -> bool:
    """Was ``env`` projected from the scene's World (so a bake may project it again, finer)?"""
    return scene.world is not None and env.name == scene.world.name and env.source.startswith("World")


def light_degree_warning(scene, bake_degree: int) -> str | None:
    """The environment holds fewer bands than the bake (one the bake cannot re-project itself)."""
    env = active_environment(scene)
    if env is not None and env.degree < bake_degree and not from_scene_world(scene, env):
        return (f"environment '{env.name}' has lighting detail {env.degree}, the bake {bake_degree}: the "
                "finer bands stay dark — project it again at the bake's detail (PRT › Environment)")
    return None


def apply_light(scene) -> int:
    """Push the current light to the node groups and redraw the viewports; returns how many
    light values were written (the same whatever the number of PRT-shaded objects; 0 when
    nothing changed)."""
    from ...shaders import nodes
    from . import render_streams
    from .redraw import tag_redraw
    from .world_sync import restore_world, sync_world_mapping

    light = current_light(scene)
    written = 0 if light is None else nodes.update_light_values(scene, light, scene.prt.exposure)
    if light is not None:
        render_streams.request(scene, light)  # what renders read beyond the groups: now or once settled
    if scene.prt.sync_world and light is not None:
        problem = sync_world_mapping(scene, active_environment(scene), rotation_matrix(scene))
        scene.prt["sync_problem"] = problem or ""
    elif not scene.prt.sync_world and scene.world is not None:
        restore_world(scene.world)  # Rotate World off: the World as it was
    tag_redraw()
    return written


@persistent
def _on_frame_change(scene, *_args):
    """Animated ``env_rotation`` (or active environment) re-lights every frame."""
    if hasattr(scene, "prt") and scene.prt.environments:
        apply_light(scene)


@persistent
def _on_render_pre(scene, *_args):
    """Before a render: glossy bakes beyond the renders' budget are shaded toward the camera, which
    may have moved since the last light change."""
    from ..kinds import glossy_streams
    from . import render_streams

    light = current_light(scene) if hasattr(scene, "prt") and scene.prt.environments else None
    if light is not None and not render_streams.flush(scene):  # a flush shades toward the camera too
        glossy_streams.update(scene, light, camera_only=True)


def refresh_stored_light() -> None:
    """Files saved by older versions: rebuild their PRT groups (the light moved to the scene)
    and write each scene's light properties; what renders read beyond the groups is written
    again (texel radiance images are not saved with the file; the rest may have been saved
    before a deferred write, :mod:`.render_streams`)."""
    from ...shaders import nodes
    from .. import kinds
    from . import render_streams

    render_streams.forget()
    nodes.upgrade_groups()
    for scene in bpy.data.scenes:
        light = current_light(scene) if hasattr(scene, "prt") else None
        if light is not None:
            nodes.update_light_values(scene, light, scene.prt.exposure)
            kinds.on_light_change(scene, light)


@persistent
def _on_load_post(*_args):
    refresh_stored_light()


_HANDLERS = ((bpy.app.handlers.frame_change_post, _on_frame_change), (bpy.app.handlers.load_post, _on_load_post),
             (bpy.app.handlers.render_pre, _on_render_pre))


def register():
    for handlers, fn in _HANDLERS:
        if fn not in handlers:
            handlers.append(fn)
    try:  # enabled in a running session
        refresh_stored_light()
    except AttributeError:
        pass  # at start-up bpy.data is not readable yet; load_post does it


def unregister():
    from . import render_streams

    render_streams.forget()
    for handlers, fn in _HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
