"""The "PRT" tab of the 3D viewport sidebar."""

import bpy


class PRT_PT_environment(bpy.types.Panel):
    bl_label = "Environment"
    bl_idname = "PRT_PT_environment"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PRT"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.prt
        col = layout.column()
        col.prop(settings, "degree")
        col.prop(settings, "window")
        col.operator("prt.project_world", icon="WORLD")
        row = col.row(align=True)
        row.prop(settings, "cubemap_folder", text="")
        row.operator("prt.project_cubemap", text="", icon="FILE_FOLDER")
        if settings.environments:
            col.label(text="Environments:")
            for i, env in enumerate(settings.environments):
                icon = "RADIOBUT_ON" if i == settings.active_environment else "RADIOBUT_OFF"
                col.label(text=f"{env.name}  (L={env.degree})", icon=icon)


classes = (PRT_PT_environment,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
