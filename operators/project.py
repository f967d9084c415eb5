"""Operators that project the World or a cubemap folder into the environment list."""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import StringProperty

from ..prt_addon import envmap, sh
from .properties import store_environment
from .scene.world_light import WorldError, world_light
from .show.light_state import apply_light


class PRT_OT_project_world(bpy.types.Operator):
    """Project the scene's World onto spherical harmonics and add it to the environment list"""

    bl_idname = "prt.project_world"
    bl_label = "Project World"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if context.scene.world is None:
            cls.poll_message_set("The scene has no World")
            return False
        return True

    def execute(self, context):
        scene = context.scene
        settings = scene.prt
        try:
            light = world_light(scene, settings.degree)
        except (WorldError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        coeffs = sh.apply_window(light.coeffs, settings.window)
        env = store_environment(scene, scene.world.name, coeffs, f"World ({light.detail})")
        if light.mapping_rotation is not None:
            env["mapping_rotation"] = np.asarray(light.mapping_rotation).ravel().tolist()
        apply_light(scene)
        for w in light.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"Projected World '{scene.world.name}' at degree {settings.degree} "
                              f"from {light.source}")
        return {"FINISHED"}


class PRT_OT_project_cubemap(bpy.types.Operator):
    """Project a cubemap folder (posx, negx, posy, negy, posz, negz) into the environment list"""

    bl_idname = "prt.project_cubemap"
    bl_label = "Project Cubemap Folder"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH",
                              description="Folder with the six faces posx, negx, posy, negy, posz, negz")

    def invoke(self, context, event):
        if not self.directory:
            self.directory = context.scene.prt.cubemap_folder
        if not self.directory:
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        return self.execute(context)

    def execute(self, context):
        settings = context.scene.prt
        folder = bpy.path.abspath(self.directory or settings.cubemap_folder)
        try:
            faces, warnings = envmap.load_cubemap_folder(folder)
            coeffs = envmap.project_cubemap(faces, settings.degree)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        name = bpy.path.basename(folder.rstrip("/\\")) or "Cubemap"
        store_environment(context.scene, name, sh.apply_window(coeffs, settings.window),
                          f"Cubemap {folder}")
        apply_light(context.scene)
        for w in warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"Projected cubemap '{name}' at degree {settings.degree}")
        return {"FINISHED"}


classes = (PRT_OT_project_world, PRT_OT_project_cubemap)

register, unregister = bpy.utils.register_classes_factory(classes)
