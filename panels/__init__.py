"""The "PRT" tab of the 3D viewport sidebar: Environment, Bake, Display."""

import bpy

from ..operators.attributes import META_KEY


class _PRTPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PRT"


class PRT_UL_environments(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.label(text=item.name, icon="WORLD")
        row.label(text=f"L={item.degree}")


class PRT_PT_environment(_PRTPanel, bpy.types.Panel):
    bl_label = "Environment"
    bl_idname = "PRT_PT_environment"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.prt
        col = layout.column()
        row = col.row(align=True)
        row.prop(settings, "degree")
        row.prop(settings, "window", text="")
        col.operator("prt.project_world", icon="WORLD")
        row = col.row(align=True)
        row.prop(settings, "cubemap_folder", text="")
        row.operator("prt.project_cubemap", text="", icon="FILE_FOLDER")
        col.template_list("PRT_UL_environments", "", settings, "environments", settings,
                          "active_environment", rows=3)


class PRT_PT_bake(_PRTPanel, bpy.types.Panel):
    bl_label = "Bake"
    bl_idname = "PRT_PT_bake"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        settings = context.scene.prt
        col = layout.column()
        col.prop(settings, "bake_mode")
        col.prop(settings, "degree")
        col.prop(settings, "bake_samples")
        row = col.row()
        row.active = settings.bake_mode == "INTERREFLECTED"
        row.prop(settings, "bake_bounces")
        col.prop(settings, "bake_occluders")
        col.prop(settings, "target_error")
        kwargs = dict(mode=settings.bake_mode, degree=settings.degree, samples=settings.bake_samples,
                      bounces=settings.bake_bounces, occluders=settings.bake_occluders)
        op = col.operator("prt.predict", icon="TIME")
        for key, value in kwargs.items():
            setattr(op, key, value)
        op.target_error = settings.target_error
        if settings.prediction:
            col.label(text=settings.prediction, icon="INFO")
        op = col.operator("prt.bake", icon="RENDER_STILL")
        for key, value in kwargs.items():
            setattr(op, key, value)
        col.operator("prt.clear_bake", icon="TRASH")
        if obj is not None and obj.type == "MESH":
            col.prop(obj.prt, "use_albedo_override")
            sub = col.row()
            sub.active = obj.prt.use_albedo_override
            sub.prop(obj.prt, "albedo_override", text="")
            meta = obj.data.get(META_KEY)
            if meta is not None:
                box = col.box()
                box.label(text=f"{meta['mode'].title()}, L={meta['degree']}, {meta['samples']} samples")
                box.label(text=f"{meta['rays']:,} rays, {meta['seconds']:.2f} s, {meta['bounces']} bounce(s)")
                err = meta.get("error_estimate", -1.0)
                if err >= 0:
                    box.label(text=f"measured noise ≈ {100 * err:.2g}% RMS")


class PRT_PT_display(_PRTPanel, bpy.types.Panel):
    bl_label = "Display"
    bl_idname = "PRT_PT_display"

    def draw(self, context):
        from ..shaders import viewport

        layout = self.layout
        settings = context.scene.prt
        col = layout.column()
        col.prop(settings, "display", toggle=True, icon="SHADING_RENDERED")
        col.prop(settings, "exposure")
        col.prop(settings, "env_rotation")
        row = col.row(align=True)
        row.prop(settings, "show_gizmo")
        row.prop(settings, "sync_world")
        row = col.row(align=True)
        row.operator("prt.assign_shading", icon="NODE_MATERIAL")
        row.operator("prt.remove_shading", text="", icon="LOOP_BACK")
        for name, why in viewport.problems().items():
            col.label(text=f"{name}: {why}", icon="ERROR")


class PRT_PT_export(_PRTPanel, bpy.types.Panel):
    bl_label = "Export"
    bl_idname = "PRT_PT_export"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = self.layout.column()
        col.operator("prt.export_games202", icon="EXPORT")
        col.operator("prt.import_games202_light", icon="IMPORT")
        col.operator("prt.import_cubemap_world", icon="WORLD_DATA")
        op = col.operator("export_scene.gltf", text="glTF with PRT Attributes", icon="EXPORT")
        op.export_attributes = True


classes = (PRT_UL_environments, PRT_PT_environment, PRT_PT_bake, PRT_PT_display, PRT_PT_export)

register, unregister = bpy.utils.register_classes_factory(classes)
