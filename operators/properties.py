"""Scene settings and the list of projected environments (``scene.prt``)."""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..prt_addon import settings as bake_settings
from ..prt_addon import sh

WINDOWS = [
    ("none", "None", "No windowing: the plain truncated projection"),
    ("hann", "Hann", "Hann window: smooth fall-off, little ringing"),
    ("lanczos", "Lanczos", "Lanczos filter: sharper than Hann, a little ringing"),
    ("nonneg", "Non-negative", "Keeps the reconstruction of any positive light ≥ 0 (blurriest)"),
]


def bpy_property(setting: bake_settings.Setting, **overrides):
    """The bpy property of one bake setting (:mod:`prt_addon.settings`), as the table defines it."""
    kw = dict(name=setting.label, description=setting.description, default=setting.default)
    kw.update(overrides)
    if setting.kind == "enum":
        return EnumProperty(items=list(setting.items), **kw)
    if setting.kind is bool:
        return BoolProperty(**kw)
    if setting.kind is str:
        return StringProperty(**kw)
    prop = IntProperty if setting.kind is int else FloatProperty
    return prop(min=setting.min, max=setting.max, **kw)


def add_settings(cls, names=None):
    """Give ``cls`` (an operator or property group) the bake settings ``names`` (default: all).
    An operator's are not remembered between calls (``SKIP_SAVE``): one it is not given comes
    from the scene's settings (:func:`settings_from_scene`), as the panel shows them."""
    chosen = [bake_settings.BY_NAME[n] for n in names] if names else bake_settings.BAKE_SETTINGS
    extra = {"options": {"SKIP_SAVE"}} if issubclass(cls, bpy.types.Operator) else {}
    cls.__annotations__ = {**cls.__dict__.get("__annotations__", {}),
                           **{s.name: bpy_property(s, **extra) for s in chosen}}
    return cls


def settings_from_scene(op, scene) -> None:
    """Every bake setting ``op`` was not given (by the caller, a script, F3, a menu) takes the
    scene's value: ``bpy.ops.prt.bake()`` bakes what the panel shows."""
    for s in bake_settings.BAKE_SETTINGS:
        if not op.properties.is_property_set(s.name):
            setattr(op, s.name, getattr(scene.prt.bake, s.name))


def settings_of(holder) -> dict:
    """The bake settings held by an operator or ``scene.prt.bake`` as a plain dict."""
    return {s.name: getattr(holder, s.name) for s in bake_settings.BAKE_SETTINGS}


@add_settings
class PRT_PG_bake_settings(bpy.types.PropertyGroup):
    """The scene's bake settings, shown in the panel and passed whole to ``prt.bake``/``prt.predict``."""


class PRT_PG_environment(bpy.types.PropertyGroup):
    """One projected environment; coefficients live in the ID property ``coeffs``."""

    source: StringProperty(name="Source", description="Where the light was read from")
    degree: IntProperty(name="Detail", min=0, description="Lighting detail it was projected at (degree)")

    def set_coeffs(self, coeffs: np.ndarray) -> None:
        c = np.asarray(coeffs, dtype=np.float64)
        self.degree = sh.degree_of_count(c.shape[0])
        self["coeffs"] = c.reshape(-1).tolist()

    def get_coeffs(self) -> np.ndarray:
        flat = np.asarray(self.get("coeffs", []), dtype=np.float64)
        return flat.reshape(sh.sh_count(self.degree), 3)


def _light_changed(self, context):
    from .show.light_state import apply_light

    apply_light(self.id_data)  # the scene that owns this setting, not the active one


def _display_changed(self, context):
    from .show.redraw import tag_redraw
    from .show.viewport_draw import sync_handler

    sync_handler()
    tag_redraw()


class PRT_PG_scene(bpy.types.PropertyGroup):
    degree: IntProperty(name="Environment Detail", default=2, min=0, max=12,
                        description="Lighting detail the environment is projected at: 2 soft, 4–8 sharp "
                                    "(the spherical-harmonic degree; project at least the bake's)")
    window: EnumProperty(name="Window", items=WINDOWS, default="none",
                         description="De-ringing window applied to the projected light")
    cubemap_folder: StringProperty(name="Cubemap Folder", subtype="DIR_PATH",
                                   description="Folder with posx/negx/posy/negy/posz/negz images")
    environments: CollectionProperty(type=PRT_PG_environment,
                                     description="Projected environments: click one to relight with it")
    active_environment: IntProperty(name="Active Environment", default=0, min=0, update=_light_changed,
                                    description="The environment that lights the PRT display")
    env_rotation: FloatVectorProperty(
        name="Environment Rotation", subtype="EULER", size=3, update=_light_changed,
        description="Turn the environment (its light turns exactly, no re-bake); keyframe it to animate")
    exposure: FloatProperty(name="Exposure", default=1.0, min=0.0, soft_max=16.0, update=_light_changed,
                            description="Multiplier on the PRT shading (viewport and node groups)")
    display: BoolProperty(name="PRT Display", default=False, update=_display_changed,
                          description="Draw baked objects with their PRT shading in the viewport")
    sync_world: BoolProperty(name="Rotate World", default=False, update=_light_changed,
                             description="Turn the World's Mapping node with the lighting so the "
                                         "background matches")
    prediction: StringProperty(name="Prediction", description="The last predicted bake cost")
    bake: PointerProperty(type=PRT_PG_bake_settings, description="The settings Bake PRT and Predict Cost use")
    light_serial: IntProperty(name="Light Serial", options={"HIDDEN"},
                              description="Counts light changes (writing it tags the scene once)")
    show_gizmo: BoolProperty(name="Rotation Gizmo", default=True,
                             description="Show a dial in the viewport that turns the environment")


class PRT_PG_object(bpy.types.PropertyGroup):
    use_albedo_override: BoolProperty(
        name="Override Albedo", description="Use this color instead of the material's base color")
    albedo_override: FloatVectorProperty(
        name="Albedo", subtype="COLOR", size=3, min=0.0, max=1.0, default=(0.8, 0.8, 0.8),
        description="Diffuse albedo for interreflection (linear)")


ADDON_PACKAGE = __package__.rsplit(".", 1)[0]  # the extension's root package (for preferences)


class PRT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    worker_threads: IntProperty(name="Worker Threads", default=0, min=0, max=256,
                                description="Ray-tracing threads; 0 = one per CPU core")
    default_samples: bpy_property(bake_settings.BY_NAME["samples"], name="Default Samples",
                                  description="Samples per vertex for new scenes")
    default_degree: bpy_property(bake_settings.BY_NAME["degree"], name="Default Degree",
                                 description="Lighting detail of bakes in new scenes")

    def draw(self, context):
        from .show.render_materials import in_use

        col = self.layout.column()
        col.prop(self, "worker_threads")
        col.prop(self, "default_samples")
        col.prop(self, "default_degree")
        used = in_use()
        if used["objects"] or used["worlds"]:
            box = col.box()
            box.label(text=f"PRT shading is in use on {len(used['objects'])} object(s), {len(used['worlds'])} "
                           "World(s). Before disabling the add-on:", icon="ERROR")
            box.operator("prt.restore_all", icon="LOOP_BACK")


def preferences():
    """The add-on preferences, or None when not registered as an add-on (tests of parts)."""
    addon = bpy.context.preferences.addons.get(ADDON_PACKAGE)
    return addon.preferences if addon is not None else None


def apply_defaults(scene) -> None:
    """Give a scene that never had PRT settings the preferences' defaults (once)."""
    prefs = preferences()
    if prefs is None or scene.prt.get("initialised"):
        return
    scene.prt.bake.degree = prefs.default_degree
    scene.prt.bake.samples = prefs.default_samples
    scene.prt["initialised"] = True


@persistent
def _on_load_post(*_args):
    for scene in bpy.data.scenes:
        apply_defaults(scene)


def store_environment(scene, name: str, coeffs, source: str) -> PRT_PG_environment:
    """Add or replace the environment called ``name`` and make it active."""
    envs = scene.prt.environments
    index = envs.find(name)
    item = envs[index] if index >= 0 else envs.add()
    item.name = name
    item.source = source
    item.set_coeffs(coeffs)
    scene.prt.active_environment = envs.find(name)
    return item


classes = (PRT_PG_environment, PRT_PG_bake_settings, PRT_PG_scene, PRT_PG_object, PRT_AP_preferences)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Scene.prt = PointerProperty(type=PRT_PG_scene)
    bpy.types.Object.prt = PointerProperty(type=PRT_PG_object)
    if _on_load_post not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(_on_load_post)
    try:  # enabled in a running session: the preferences' defaults reach the open scenes now
        for scene in bpy.data.scenes:
            apply_defaults(scene)
    except AttributeError:
        pass  # at start-up bpy.data is not readable yet; load_post applies them


def unregister():
    if _on_load_post in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load_post)
    del bpy.types.Object.prt
    del bpy.types.Scene.prt
    _unregister_classes()
