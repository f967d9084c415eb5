"""GLSL sources (``glsl``), the viewport draw handler (``viewport``), the node-group builder
(``nodes``) and the rotation gizmo (``gizmo``)."""

import bpy

register, unregister = bpy.utils.register_submodule_factory(__name__, ("viewport", "gizmo"))
