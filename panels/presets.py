"""Bake presets through Blender's own preset machinery (the preset button in the Bake panel's header).

The built-in presets are files shipped in the extension, ``presets/prt_bake/bake/<Name>.py``,
generated from :data:`prt_addon.settings.PRESETS` (``settings.preset_text``; a test keeps
them equal, ``scripts/write_presets.py`` rewrites them) and found through
``bpy.utils.register_preset_path``; Blender treats them as read-only.
*Add Bake Preset* saves the scene's quality and occlusion settings as a user preset (in the
user's ``scripts/presets``), which Blender lists beside them and can remove. The object
handling fixes (Make Single User, Apply Modifiers, Bake Active Only) are never part of a
preset: they change the user's objects and stay a deliberate choice per bake.
"""

from __future__ import annotations

import os

import bpy
from bl_operators.presets import AddPresetBase
from bl_ui.utils import PresetPanel

from ..prt_addon.settings import PRESET_DEFINE, PRESET_SETTINGS

SUBDIR = "prt_bake/bake"
EXTENSION_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class PRT_PT_bake_presets(PresetPanel, bpy.types.Panel):
    bl_label = "Bake Presets"
    preset_subdir = SUBDIR
    preset_operator = "script.execute_preset"
    preset_add_operator = "prt.bake_preset_add"


class PRT_OT_bake_preset_add(AddPresetBase, bpy.types.Operator):
    """Save the scene's bake quality and occlusion settings as a preset (or remove a preset)"""

    bl_idname = "prt.bake_preset_add"
    bl_label = "Add Bake Preset"
    preset_menu = "PRT_PT_bake_presets"
    preset_subdir = SUBDIR
    preset_defines = [PRESET_DEFINE]
    preset_values = [f"bake.{name}" for name in PRESET_SETTINGS]

    # Blender's own hidden switches, described (every property here has a tooltip)
    remove_name: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"},
                                        description="Remove the preset of this name instead of adding one")
    remove_active: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"},
                                          description="Remove the active preset instead of adding one")


classes = (PRT_PT_bake_presets, PRT_OT_bake_preset_add)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.utils.register_preset_path(EXTENSION_ROOT)


def unregister():
    bpy.utils.unregister_preset_path(EXTENSION_ROOT)
    _unregister_classes()
