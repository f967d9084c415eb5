# SPDX-License-Identifier: GPL-3.0-or-later
"""PRT Bake: precomputed radiance transfer baked into mesh attributes, relit live.

This file only registers the extension; the numeric core is ``prt_addon`` (no bpy),
the Blender glue is ``operators``, ``panels`` and ``shaders``.
"""

from . import operators, panels, shaders

_modules = (operators, shaders, panels)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
