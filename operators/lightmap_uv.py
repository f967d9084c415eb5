"""``prt.add_lightmap_uv``: give the selected meshes a UV map for texel bakes (Lightmap Pack into a
new UV map; the user's UV maps, and which one is active or rendered, stay as they were)."""

import bpy

from . import guard

LIGHTMAP_UV = "PRT Lightmap"
MARGIN = 0.2  # Lightmap Pack's margin (a division of the UV square): room for the texel gutters


def add_lightmap_uv(obj) -> bool:
    """Add and pack ``obj``'s ``PRT Lightmap`` UV map (repacked if it exists); False for linked data."""
    me = obj.data
    if me.library is not None:
        return False
    guard.keep(me)
    layer = me.uv_layers.get(LIGHTMAP_UV) or me.uv_layers.new(name=LIGHTMAP_UV, do_init=False)
    previous = me.uv_layers.active_index
    me.uv_layers.active = layer
    try:
        # Lightmap Pack packs every *selected* object's active UV map: only this one, on its new map
        with bpy.context.temp_override(selected_objects=[obj], selected_editable_objects=[obj], active_object=obj,
                                       object=obj):
            bpy.ops.uv.lightmap_pack(PREF_CONTEXT="ALL_FACES", PREF_PACK_IN_ONE=True, PREF_NEW_UVLAYER=False,
                                     PREF_MARGIN_DIV=MARGIN)
    finally:
        me.uv_layers.active_index = previous
    return True


class PRT_OT_add_lightmap_uv(bpy.types.Operator):
    """Give the selected meshes a UV map without overlaps for texel bakes ("PRT Lightmap", by \
Lightmap Pack) and bake through it; existing UV maps are not changed"""

    bl_idname = "prt.add_lightmap_uv"
    bl_label = "Add Lightmap UV"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT" or not any(o.type == "MESH" for o in context.selected_objects):
            cls.poll_message_set("Select mesh objects in Object Mode")
            return False
        return True

    def execute(self, context):
        local, seen = [], set()  # one object per mesh (a linked duplicate shares the map)
        for o in context.selected_objects:
            if o.type == "MESH" and o.data.library is None and o.data.polygons and o.data.name_full not in seen:
                seen.add(o.data.name_full)
                local.append(o)
        if not local:
            self.report({"ERROR"}, "no selected mesh is local and has faces (linked data and loose vertices "
                                   "cannot get a UV map)")
            return {"CANCELLED"}
        done = guard.change(lambda: [o.name for o in local if add_lightmap_uv(o)])
        context.scene.prt.bake.uv_map = LIGHTMAP_UV
        self.report({"INFO"}, f"UV map '{LIGHTMAP_UV}' packed on {len(done)} mesh(es); texel bakes use it")
        return {"FINISHED"}


classes = (PRT_OT_add_lightmap_uv,)

register, unregister = bpy.utils.register_classes_factory(classes)
