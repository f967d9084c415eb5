"""The "PRT" tab of the 3D viewport sidebar: Environment, Bake, Display."""

import bpy

from ..operators.bake import running_bake
from ..operators.kinds import shown_meta
from ..operators.properties import settings_of
from ..operators.scene.geometry import mesh_users, shared_mesh_message, topology_modifiers
from ..operators.show.render_materials import in_use, shown_problem
from ..operators.store.freshness import stale_reasons
from ..operators.store.texel_images import read_meta as read_texel_meta
from ..operators.store.vertex_attributes import read_meta
from ..prt_addon.bake_meta import BakeMetaError
from ..prt_addon.settings import BY_NAME
from ..shaders import viewport
from . import presets


class _PRTPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PRT"


class PRT_UL_environments(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.label(text=item.name, icon="WORLD")
        row.label(text=f"detail {item.degree}")


class PRT_PT_environment(_PRTPanel, bpy.types.Panel):
    bl_label = "Environment"
    bl_idname = "PRT_PT_environment"

    def draw(self, context):
        settings = context.scene.prt
        col = _split(self.layout)
        col.prop(settings, "degree")
        col.prop(settings, "window")
        col.operator("prt.project_world", icon="WORLD")
        col.prop(settings, "cubemap_folder")
        col.operator("prt.project_cubemap", text="Project Cubemap Folder", icon="FILE_FOLDER")
        col.template_list("PRT_UL_environments", "", settings, "environments", settings,
                          "active_environment", rows=3)


MAIN_SETTINGS = ("mode", "target", "degree", "samples")  # the Bake panel itself: what and where first
SUB_PANELS = {  # sub-panel → the settings it shows (with MAIN_SETTINGS: every setting of the table, tested)
    "Quality": ("auto_degree", "auto_samples", "target_error", "glossy_bounces", "bounces", "tolerance", "seed",
                "plan", "spatial_reuse", "glossy_clusters", "glossy_basis"),
    "Occlusion": ("occluders", "active_only"),
    "Storage": ("resolution", "uv_map"),
    "Fixes": ("single_user", "apply_modifiers"),
}


def _split(layout):
    """Blender's property layout: labels left, values right, keyframe diamonds."""
    col = layout.column()
    col.use_property_split = True
    col.use_property_decorate = True
    return col


def _forward(op, bake) -> None:
    """Give an operator button every bake setting of the scene (the one table)."""
    for name, value in settings_of(bake).items():
        setattr(op, name, value)


def _missing_uv(layout, selected, bake) -> None:
    """A texel bake of a mesh without a UV map: say so, with Add Lightmap UV right there."""
    if not BY_NAME["uv_map"].applies(settings_of(bake)):  # Store In: Texels (or Auto)
        return
    bare = [o for o in selected if not o.data.uv_layers and o.data.polygons]
    if bare:
        box = layout.box()
        box.label(text=f"'{bare[0].name}' has no UV map" + (f" (+{len(bare) - 1} more)" if len(bare) > 1 else ""),
                  icon="UV")
        box.operator("prt.add_lightmap_uv", icon="UV")


def _selection_problems(layout, context, bake) -> None:
    """What would refuse the bake of the selection, each with its one-click way forward."""
    users = mesh_users(bpy.data.objects)
    selected = [o for o in context.selected_objects if o.type == "MESH"]
    _missing_uv(layout, selected, bake)
    shared = [o for o in selected if shared_mesh_message(o, users, selected)]
    modified = [o for o in selected if topology_modifiers(o)]
    for objs, flag, text, icon in ((shared, "single_user", "shares its mesh", "LINKED"),
                                   (modified, "apply_modifiers", "has topology modifiers", "MODIFIER")):
        if not objs or getattr(bake, flag):
            continue
        box = layout.box()
        box.label(text=f"'{objs[0].name}' {text}" + (f" (+{len(objs) - 1} more)" if len(objs) > 1 else ""),
                  icon=icon)
        op = box.operator("prt.bake", text=f"Bake with {bake.bl_rna.properties[flag].name}", icon="RENDER_STILL")
        _forward(op, bake)
        setattr(op, flag, True)


def _bake_info(layout, context, obj) -> None:
    try:
        metas = [m for m in (read_meta(obj.data), read_texel_meta(obj.data)) if m is not None]
    except BakeMetaError as exc:
        layout.label(text=str(exc), icon="ERROR")
        return
    problem = shown_problem(obj)
    if metas and problem:
        layout.label(text=problem, icon="ERROR")
    for meta in metas:
        box = layout.box()
        spread = " (spent at shadow edges)" if meta.sampler == "adaptive" else ""
        box.label(text=f"{meta.mode.title()}, lighting detail {meta.degree}, {meta.samples} samples{spread}, "
                       f"stored {meta.stored_where()}")
        box.label(text=f"{meta.rays:,} rays, {meta.seconds:.2f} s, {meta.bounces} bounce(s)")
        if meta.error_estimate >= 0:
            box.label(text=f"measured noise ≈ {100 * meta.error_estimate:.2g}% of the brightness")
        for reason in stale(obj, meta, context):
            box.label(text=f"Bake is out of date: {reason}", icon="ERROR")


def stale(obj, meta, context) -> list:
    objects = {o.name_full: o for o in bpy.data.objects}
    return stale_reasons(obj, meta.depends, context.evaluated_depsgraph_get(), objects)


class PRT_PT_bake(_PRTPanel, bpy.types.Panel):
    bl_label = "Bake"
    bl_idname = "PRT_PT_bake"

    def draw_header_preset(self, context):
        presets.PRT_PT_bake_presets.draw_panel_header(self.layout)  # Blender's preset button

    def draw(self, context):
        bake = context.scene.prt.bake
        col = _split(self.layout)
        for name in MAIN_SETTINGS:
            col.prop(bake, name)
        if not context.scene.prt.environments:  # the bake projects the World itself; or now, here
            if context.scene.world is not None:
                col.operator("prt.project_world", text="No environment yet: Project World", icon="WORLD")
            else:
                col.label(text="No World: bakes show under a white sky", icon="INFO")
        _forward(col.operator("prt.predict", icon="TIME"), bake)
        if context.scene.prt.prediction:
            col.label(text=context.scene.prt.prediction, icon="INFO")
        _selection_problems(col, context, bake)
        running = running_bake()
        if running:  # a modal bake: its progress and a way out, in place of the Bake button
            col.progress(factor=running["fraction"], type="BAR",
                         text=f"Baking: {running['phase']} {100 * running['fraction']:.0f}%")
            col.operator("prt.cancel_bake", icon="CANCEL")
        else:
            _forward(col.operator("prt.bake", icon="RENDER_STILL"), bake)


class _BakeSubPanel(_PRTPanel):
    bl_parent_id = "PRT_PT_bake"
    bl_options = {"DEFAULT_CLOSED"}
    names: tuple = ()

    def draw(self, context):
        col = _split(self.layout)
        bake = context.scene.prt.bake
        values = settings_of(bake)
        for name in self.names:
            row = col.row()
            row.active = BY_NAME[name].applies(values)
            obj = context.active_object
            if name == "uv_map" and obj is not None and obj.type == "MESH":
                row.prop_search(bake, name, obj.data, "uv_layers", text=bake.bl_rna.properties[name].name)
            else:
                row.prop(bake, name)


class PRT_PT_bake_quality(_BakeSubPanel, bpy.types.Panel):
    bl_label = "Quality"
    bl_idname = "PRT_PT_bake_quality"
    names = SUB_PANELS["Quality"]


class PRT_PT_bake_occlusion(_BakeSubPanel, bpy.types.Panel):
    bl_label = "Occlusion"
    bl_idname = "PRT_PT_bake_occlusion"
    names = SUB_PANELS["Occlusion"]


class PRT_PT_bake_storage(_BakeSubPanel, bpy.types.Panel):
    bl_label = "Texels"
    bl_idname = "PRT_PT_bake_storage"
    names = SUB_PANELS["Storage"]

    def draw(self, context):
        _BakeSubPanel.draw(self, context)
        if BY_NAME["uv_map"].applies(settings_of(context.scene.prt.bake)):
            self.layout.operator("prt.add_lightmap_uv", icon="UV")


class PRT_PT_bake_fixes(_BakeSubPanel, bpy.types.Panel):
    bl_label = "Fixes"
    bl_idname = "PRT_PT_bake_fixes"
    names = SUB_PANELS["Fixes"]


class PRT_PT_bake_object(_PRTPanel, bpy.types.Panel):
    bl_label = "Active Object"
    bl_idname = "PRT_PT_bake_object"
    bl_parent_id = "PRT_PT_bake"

    def draw(self, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            self.layout.label(text="No active mesh")
            return
        col = _split(self.layout)
        col.prop(obj.prt, "use_albedo_override")
        sub = col.row()
        sub.active = obj.prt.use_albedo_override
        sub.prop(obj.prt, "albedo_override")
        _bake_info(col, context, obj)
        col.separator()
        col.operator("prt.clear_bake", icon="TRASH")  # away from Bake PRT: it removes bakes


class PRT_PT_bake_log(_PRTPanel, bpy.types.Panel):
    bl_label = "Last Bake"
    bl_idname = "PRT_PT_bake_log"
    bl_parent_id = "PRT_PT_bake"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        try:
            meta = shown_meta(context.active_object)
        except BakeMetaError:
            meta = None
        if meta is None:
            self.layout.label(text="The active object has no bake")
            return
        col = self.layout.column(align=True)
        for line in (meta.plan or "no plan stored").splitlines():
            col.label(text=line)
        self.layout.operator("prt.copy_bake_log", icon="TEXT")


class PRT_PT_display(_PRTPanel, bpy.types.Panel):
    bl_label = "Display"
    bl_idname = "PRT_PT_display"

    def draw(self, context):
        settings = context.scene.prt
        col = _split(self.layout)
        col.prop(settings, "display", toggle=True, icon="SHADING_RENDERED")
        col.prop(settings, "exposure")
        col.prop(settings, "env_rotation")
        col.prop(settings, "show_gizmo")
        col.prop(settings, "sync_world")
        col.operator("prt.assign_shading", icon="NODE_MATERIAL")
        col.operator("prt.remove_shading", icon="LOOP_BACK")
        if settings.sync_world and settings.get("sync_problem"):
            col.label(text=settings["sync_problem"], icon="ERROR")
        used = in_use()
        if used["objects"] or used["worlds"]:
            col.operator("prt.restore_all", icon="LOOP_BACK")
        for name, why in viewport.problems().items():
            col.label(text=f"{name}: {why}", icon="ERROR")


class PRT_PT_export(_PRTPanel, bpy.types.Panel):
    bl_label = "Export"
    bl_idname = "PRT_PT_export"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = self.layout.column()
        col.operator("prt.export_games202", icon="EXPORT")
        col.operator("prt.export_texels", icon="EXPORT")
        col.operator("prt.import_games202_light", icon="IMPORT")
        col.operator("prt.import_games202_transport", icon="IMPORT")
        col.operator("prt.import_cubemap_world", icon="WORLD_DATA")
        op = col.operator("export_scene.gltf", text="glTF with PRT Attributes", icon="EXPORT")
        op.export_attributes = True


class PRT_MT_object(bpy.types.Menu):
    """PRT Bake's operators in the 3D viewport's Object menu (and so in F3 search)"""

    bl_label = "PRT Bake"
    bl_idname = "PRT_MT_object"

    def draw(self, context):
        layout = self.layout
        layout.operator("prt.bake", icon="RENDER_STILL")  # the scene's settings (settings_from_scene)
        layout.operator("prt.predict", icon="TIME")
        layout.operator("prt.project_world", icon="WORLD")
        layout.separator()
        layout.operator("prt.clear_bake", icon="TRASH")
        layout.separator()
        layout.operator("prt.assign_shading", icon="NODE_MATERIAL")
        layout.operator("prt.remove_shading", icon="LOOP_BACK")
        layout.operator("prt.restore_all")


def _object_menu(self, context):
    self.layout.menu(PRT_MT_object.bl_idname)


classes = (PRT_UL_environments, PRT_PT_environment, PRT_PT_bake, PRT_PT_bake_quality, PRT_PT_bake_occlusion,
           PRT_PT_bake_storage, PRT_PT_bake_fixes, PRT_PT_bake_object, PRT_PT_bake_log, PRT_PT_display,
           PRT_PT_export, PRT_MT_object)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    presets.register()
    _register_classes()
    bpy.types.VIEW3D_MT_object.append(_object_menu)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(_object_menu)
    _unregister_classes()
    presets.unregister()
