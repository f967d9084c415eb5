"""Blender glue: read scene data into arrays, call the core, write results. Thin."""

from . import bake, clear, cli, display, interop, light, lightmap_uv, overlay, project, properties, texel_export
from .attributes import read_transport  # noqa: F401  (public: decode a bake back to arrays)
from .texel_target import read_texel_transport  # noqa: F401  (public: decode a texel bake)

_modules = (properties, light, project, bake, clear, display, interop, texel_export, lightmap_uv, overlay, cli)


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
