"""PRT Bake numeric core: arrays in, arrays out. Never imports bpy.

Modules: :mod:`.sh` (basis), :mod:`.envmap` (environment → SH). Directions are Blender
world space (Z up) everywhere.
"""
