"""GAMES202 files and cubemap folders: export a bake for the assignment's WebGL viewer, import
its light and cubemaps. Conventions: :mod:`prt_addon.games202`."""

from __future__ import annotations

import os
import tempfile

import bpy
import numpy as np
from bpy.props import StringProperty

from ..prt_addon import envmap, games202, sh
from .attributes import is_baked, read_transport
from .compat import ensure_node_tree
from .light import apply_light, current_light
from .properties import store_environment
from .scene_data import evaluated_mesh


class PRT_OT_export_games202(bpy.types.Operator):
    """Write light.txt, transport.txt and mesh.obj of the active baked object for the GAMES202 viewer"""

    bl_idname = "prt.export_games202"
    bl_label = "Export GAMES202 Files"

    directory: StringProperty(name="Folder", subtype="DIR_PATH")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or not is_baked(obj):
            cls.poll_message_set("Make a baked mesh the active object")
            return False
        return True

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        obj = context.active_object
        folder = bpy.path.abspath(self.directory)
        if not folder or not os.path.isdir(folder):
            self.report({"ERROR"}, f"export folder {folder!r} does not exist")
            return {"CANCELLED"}
        T, meta = read_transport(obj)
        light = current_light(context.scene, sh.sh_count(int(meta["degree"])))
        if light is None:
            self.report({"ERROR"}, "no environment projected yet: project the World first")
            return {"CANCELLED"}
        if T.ndim == 3:
            self.report({"WARNING"}, "GAMES202 transport is mono: exporting the mean of the RGB transport")
        arrays = evaluated_mesh(obj, context.evaluated_depsgraph_get())
        mono = games202.mono_transport(T)
        if meta.get("domain") == "CORNER":  # stored per face corner already (hard edges)
            pos, per_corner = arrays.verts[arrays.tris.reshape(-1)], mono[arrays.tri_loops.reshape(-1)]
        else:
            pos, per_corner = games202.corners(arrays.verts, arrays.tris, mono)
        games202.write_light(os.path.join(folder, "light.txt"), light)
        games202.write_transport(os.path.join(folder, "transport.txt"), per_corner)
        games202.write_obj(os.path.join(folder, "mesh.obj"), pos)
        self.report({"INFO"}, f"Wrote light.txt, transport.txt ({len(per_corner)} corners) and mesh.obj to {folder}")
        return {"FINISHED"}


class PRT_OT_import_games202_light(bpy.types.Operator):
    """Add a GAMES202 light.txt to the environment list"""

    bl_idname = "prt.import_games202_light"
    bl_label = "Import GAMES202 Light"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.txt", options={"HIDDEN"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        try:
            light = games202.read_light(path)
        except (games202.FormatError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        name = os.path.basename(os.path.dirname(path)) or "GAMES202 light"
        store_environment(context.scene, name, light, f"GAMES202 {path}")
        apply_light(context.scene)
        self.report({"INFO"}, f"Imported '{name}' (degree {sh.degree_of_count(len(light))})")
        return {"FINISHED"}


class PRT_OT_import_cubemap_world(bpy.types.Operator):
    """Make a World from a cubemap folder (posx … negz): resampled to an equirect image packed in the \
file, so Eevee and Cycles see the same light; also projects it"""

    bl_idname = "prt.import_cubemap_world"
    bl_label = "Cubemap Folder as World"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        folder = bpy.path.abspath(self.directory)
        try:
            faces, warnings = envmap.load_cubemap_folder(folder)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        N = faces["posx"].shape[0]
        equi = envmap.cubemap_to_equirect(faces, max(2 * N, 64)).astype(np.float32)
        name = os.path.basename(folder.rstrip("/\\")) or "Cubemap"
        fd, path = tempfile.mkstemp(suffix=".exr", prefix="prt_cubemap_")
        os.close(fd)
        try:
            envmap.save_image(path, equi)
            image = bpy.data.images.load(path)
            image.name = f"{name} (equirect)"
            image.pack()
        finally:
            os.remove(path)
        world = bpy.data.worlds.new(f"{name} cubemap")
        nt = ensure_node_tree(world)
        env = nt.nodes.new("ShaderNodeTexEnvironment")
        env.image = image
        nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
        context.scene.world = world
        degree = context.scene.prt.degree
        store_environment(context.scene, world.name, envmap.project_cubemap(faces, degree), f"Cubemap {folder}")
        apply_light(context.scene)
        for w in warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"World '{world.name}' from {folder} ({N}×{N} faces)")
        return {"FINISHED"}


classes = (PRT_OT_export_games202, PRT_OT_import_games202_light, PRT_OT_import_cubemap_world)

register, unregister = bpy.utils.register_classes_factory(classes)
