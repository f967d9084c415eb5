"""Operators that project the World or a cubemap folder into the environment list."""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import StringProperty

from ..prt_addon import envmap, sh
from .properties import store_environment
from .scene.world_light import WorldError, world_light
from .show.light_state import active_environment, apply_light, from_scene_world
from .store.texel_images import is_baked_any

WHITE_SKY = "White sky"  # the environment a bake is shown in when the scene has no World


def project_world(scene, degree: int):
    """Project the scene's World at ``degree`` into the environment list (active) and show it →
    the projected light (:class:`.world_light.WorldLight`); raises ``WorldError``/``ValueError``."""
    light = world_light(scene, degree)
    env = store_environment(scene, scene.world.name, sh.apply_window(light.coeffs, scene.prt.window),
                            f"World ({light.detail})")
    if light.mapping_rotation is not None:
        env["mapping_rotation"] = np.asarray(light.mapping_rotation).ravel().tolist()
    scene.prt.degree = max(scene.prt.degree, degree)
    apply_light(scene)
    return light


def _display_on(scene) -> str:
    if scene.prt.display:
        return ""
    scene.prt.display = True
    return "PRT Display turned on"


def light_for_bake(scene, degree: int) -> str:
    """Close the first bake's loop: with no environment, or one projected from the World at a
    lower degree than the bake, project the World at the bake's degree (no World: a white sky);
    turn PRT Display on. Returns what was done (" — …", or "")."""
    env, done = active_environment(scene), []
    if env is None or (env.degree < degree and from_scene_world(scene, env)):
        if scene.world is None:
            store_environment(scene, WHITE_SKY, envmap.project_constant([1.0, 1.0, 1.0], degree),
                              "a uniform white sky (the scene has no World)")
            apply_light(scene)
            done.append("the scene has no World: shown under a white sky (add a World, then Project World)")
        else:
            try:
                project_world(scene, degree)
                done.append(f"World '{scene.world.name}' projected at degree {degree} to light it")
            except (WorldError, ValueError) as exc:
                done.append(f"the World could not be projected ({exc})")
    done.append(_display_on(scene))
    done = [d for d in done if d]
    return " — " + "; ".join(done) if done else ""


def _shown_after_projection(scene) -> str:
    """A projection with bakes in the file shows them: PRT Display on (" — …", or "")."""
    shown = _display_on(scene) if any(is_baked_any(o) for o in bpy.data.objects) else ""
    return f" — {shown}" if shown else ""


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
        try:
            light = project_world(scene, scene.prt.degree)
        except (WorldError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for w in light.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"Projected World '{scene.world.name}' at degree {scene.prt.degree} "
                              f"from {light.source}" + _shown_after_projection(scene))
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
        self.report({"INFO"}, f"Projected cubemap '{name}' at degree {settings.degree}"
                              + _shown_after_projection(context.scene))
        return {"FINISHED"}


classes = (PRT_OT_project_world, PRT_OT_project_cubemap)

register, unregister = bpy.utils.register_classes_factory(classes)
