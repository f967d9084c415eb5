"""Blender glue: read scene data into arrays, call the core, write results. Thin."""

from . import bake, clear, display, interop, light, overlay, project, properties
from .attributes import read_transport  # noqa: F401  (public: decode a bake back to arrays)

_modules = (properties, light, project, bake, clear, display, interop, overlay)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
