"""When the renders' light is written: at once where something shows it, else once the light settles.

What Eevee and Cycles read beyond the node groups' own light — a bake's radiance attribute, a
glossy object's ``M·L``, a texel bake's radiance image (:func:`..kinds.on_light_change`) — costs
one write per shown object on every light change. Nothing shows it while every 3D view of an
interactive session draws in Solid or Wireframe shading (the viewport draws PRT with its own
shader), so there a light change only marks the scene and a timer writes it
:data:`SETTLE` seconds after the last change: turning the light with a gizmo over a hundred
objects costs what it costs over one (``bench/bench_relight.py --interactive``). It is written at
once when a 3D view shows the scene in Material Preview or Rendered shading, in a background
session (scripts, farms, tests: what they read must be current), before every render
(:func:`flush`, from ``render_pre``: an animation renders every frame right) and when a file is
opened (its saved streams may be from before the last change).
"""

from __future__ import annotations

import bpy

SETTLE = 0.25  # seconds after the last light change before a deferred write
DEFER_IN_BACKGROUND = False  # the relight bench's stand-in for an interactive session
_dirty: dict = {}  # scene name → the light its render streams are behind (the latest change's)


def _shown_in_renders(scene) -> bool:
    """Does a 3D view of a window show ``scene`` in Material Preview or Rendered shading?"""
    wm = getattr(bpy.context, "window_manager", None)
    for window in getattr(wm, "windows", ()):
        if window.scene != scene:
            continue
        for area in window.screen.areas:
            if area.type == "VIEW_3D" and area.spaces.active.shading.type in {"MATERIAL", "RENDERED"}:
                return True
    return False


def writes_now(scene) -> bool:
    rendering = hasattr(bpy.app, "is_job_running") and bpy.app.is_job_running("RENDER")  # frame changes of a render
    return (bpy.app.background and not DEFER_IN_BACKGROUND) or rendering or _shown_in_renders(scene)


def request(scene, light) -> None:
    """A light change of ``scene``: write its render streams now or once the light settles."""
    from .. import kinds

    if writes_now(scene):
        _dirty.pop(scene.name, None)
        kinds.on_light_change(scene, light)
        return
    _dirty[scene.name] = light
    if bpy.app.timers.is_registered(_settled):
        bpy.app.timers.unregister(_settled)
    bpy.app.timers.register(_settled, first_interval=SETTLE)


def flush(scene) -> int:
    """Write ``scene``'s render streams if a light change left them behind (under that change's
    light); returns the objects written."""
    from .. import kinds

    light = _dirty.pop(scene.name, None)
    return 0 if light is None else kinds.on_light_change(scene, light)


def pending() -> bool:
    return bool(_dirty)


def _settled():
    for name in list(_dirty):
        scene = bpy.data.scenes.get(name)
        if scene is None:
            _dirty.pop(name, None)
        else:
            flush(scene)
    return None  # one shot: the next light change registers it again


def forget() -> None:
    """A file was opened or the add-on unregistered: nothing of the old file is behind."""
    _dirty.clear()
    if bpy.app.timers.is_registered(_settled):
        bpy.app.timers.unregister(_settled)
