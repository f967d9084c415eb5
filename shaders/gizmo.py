"""A dial in the 3D viewport that turns the environment about the world Z axis.

Bound to ``scene.prt.env_rotation[2]``, so dragging it runs the property's update: the
rotated light reaches the viewport shader, the node groups and (if asked) the World.
"""

import bpy
from mathutils import Matrix


class PRT_GGT_environment_rotation(bpy.types.GizmoGroup):
    bl_idname = "PRT_GGT_environment_rotation"
    bl_label = "PRT Environment Rotation"
    bl_space_type = "VIEW_3D"
    bl_region_type = "WINDOW"
    bl_options = {"3D", "PERSISTENT", "SHOW_MODAL_ALL"}

    @classmethod
    def poll(cls, context):
        scene = context.scene
        return scene is not None and hasattr(scene, "prt") and scene.prt.display and scene.prt.show_gizmo

    def setup(self, context):
        dial = self.gizmos.new("GIZMO_GT_dial_3d")
        dial.target_set_prop("offset", context.scene.prt, "env_rotation", index=2)
        dial.draw_options = {"ANGLE_VALUE"}
        dial.line_width = 3
        dial.color = 1.0, 0.7, 0.2
        dial.alpha = 0.6
        dial.color_highlight = 1.0, 0.9, 0.4
        dial.alpha_highlight = 1.0
        dial.scale_basis = 1.5
        self.dial = dial

    def draw_prepare(self, context):
        self.dial.matrix_basis = Matrix.Translation(context.scene.cursor.location)


classes = (PRT_GGT_environment_rotation,)

register, unregister = bpy.utils.register_classes_factory(classes)
