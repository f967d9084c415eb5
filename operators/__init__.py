"""Blender glue: read scene data into arrays, call the core, write results. Thin."""

from . import bake, clear, cli, interop, lightmap_uv, project, properties, render_shading, texel_export
from .kinds import read_transport  # noqa: F401  (public: decode a bake back to arrays)
from .show import light_state, viewport_draw
from .store.texel_images import read_texel_transport  # noqa: F401  (public: decode a texel bake)

_modules = (properties, light_state, project, bake, clear, render_shading, interop, texel_export, lightmap_uv,
            viewport_draw, cli)


def register():
    import bpy

    from .reporting import report_errors

    for module in _modules:
        for cls in getattr(module, "classes", ()):
            if issubclass(cls, bpy.types.Operator):
                report_errors(cls)
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
