"""GLSL sources (``glsl``), viewport drawing (``viewport``), renderer budgets (``budgets``), the
node-group builder (``nodes``) and the rotation gizmo (``gizmo``). Nothing here imports
``operators``: light, albedo and bake layouts come in as values."""

from . import gizmo, viewport

_modules = (gizmo,)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
    viewport.unregister()
