"""Blender glue: read scene data into arrays, call the core, write results. Thin."""

import bpy

from .attributes import read_transport  # noqa: F401  (public: decode a bake back to arrays)

register, unregister = bpy.utils.register_submodule_factory(
    __name__, ("properties", "light", "project", "bake", "clear", "display", "interop"))
