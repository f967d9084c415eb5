# SPDX-License-Identifier: GPL-3.0-or-later
"""PRT Bake: precomputed radiance transfer baked into mesh attributes, relit live.

This file only registers the extension; the numeric core is ``prt_addon`` (no bpy),
the Blender glue is ``operators``, ``panels`` and ``shaders``.
"""

import bpy

register, unregister = bpy.utils.register_submodule_factory(__package__, ("operators", "shaders", "panels"))
