"""GLSL sources (``glsl``), the viewport draw handler (``viewport``), the node-group builder
(``nodes``) and the rotation gizmo (``gizmo``)."""

from . import gizmo, viewport

_modules = (viewport, gizmo)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
