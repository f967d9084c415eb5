"""Blender glue: read scene data into arrays, call the core, write results. Thin."""

from . import project, properties

_modules = (properties, project)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
