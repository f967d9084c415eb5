"""Every bake setting, defined once: name, label, default, range, description.

The operators (``prt.bake``, ``prt.predict``), the scene's bake settings shown in the panel,
the add-on preferences and the batch script's command line are all generated from
:data:`BAKE_SETTINGS`, and :func:`check` validates a set of values against it, so no two of
them can disagree. :data:`DEFAULTS` is the core's one set of default values.
"""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass

MODE_ITEMS = (
    ("UNSHADOWED", "Unshadowed", "Cosine transfer only: analytic, no rays"),
    ("SHADOWED", "Shadowed", "Self- and inter-object shadows from the environment"),
    ("INTERREFLECTED", "Interreflected", "Shadows plus light bounced between surfaces, tinted by their color"),
    ("GLOSSY", "Glossy", "Shadows plus shiny reflections of the environment that follow the camera (a "
     "transfer matrix per vertex; rough materials: sharp highlights need a high degree)"),
)
OCCLUDER_ITEMS = (
    ("VISIBLE", "Visible Objects", "Every visible object that casts shadows blocks light (instances too)"),
    ("SELECTED", "Selected Objects", "Only the selected objects block light"),
    ("NONE", "Receivers Only", "Only the baked objects block light"),
)
TARGET_ITEMS = (
    ("VERTICES", "Vertices", "Store the transport on the mesh's vertices (color attributes): as fine as the mesh"),
    ("TEXELS", "Texels", "Store the transport in a float image through a UV map (a lightmap): as fine as the "
     "resolution, modifiers included, contact shadows on coarse meshes"),
    ("AUTO", "Auto", "Texels for objects whose faces are too large for the shadows the others cast on them "
     "(a 4-vertex floor under a character), vertices for the rest; the plan says why"),
)
_MAY_STORE_TEXELS = ("target", ("TEXELS", "AUTO"))  # Texels, or Auto (which may pick texels)
_BOUNCING = ("mode", ("INTERREFLECTED", "GLOSSY"))  # glossy bakes bounce too (Reflect Bounced Light)
MAX_BAKE_DEGREE = 8  # 81 coefficients (243 floats RGB): the largest layout worth storing per vertex


@dataclass(frozen=True)
class Setting:
    """One bake setting. ``kind`` is ``int``, ``float``, ``bool``, ``str`` or ``"enum"``."""

    name: str
    label: str
    kind: object
    default: object
    description: str
    min: float | None = None
    max: float | None = None
    items: tuple = ()
    auto: str = ""  # the CLI also takes 'auto' for this setting: it sets the bool setting named here
    auto_means: object = None  # ... or, when no bool is named, this value
    only_with: tuple = ()  # (setting, values): the setting matters only when that one is among the values

    def applies(self, values: dict) -> bool:
        """Does this setting change the bake under ``values`` (the others' values; missing: defaults)?"""
        if not self.only_with:
            return True
        other, allowed = self.only_with
        return values.get(other, BY_NAME[other].default) in allowed

    @property
    def flag(self) -> str:
        """The batch script's option: ``--target-error`` for ``target_error``."""
        return "--" + self.name.replace("_", "-")

    def check(self, value) -> str | None:
        """Why ``value`` is not acceptable, or None."""
        if self.kind == "enum":
            ids = [i for i, _, _ in self.items]
            return None if value in ids else f"{self.name} must be one of {', '.join(ids)}, got {value!r}"
        if self.kind is bool:
            return None if isinstance(value, bool) else f"{self.name} must be true or false, got {value!r}"
        if self.kind is str:
            return None if isinstance(value, str) else f"{self.name} must be text, got {value!r}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                self.kind is int and not float(value).is_integer()):
            return f"{self.name} must be {'a whole number' if self.kind is int else 'a number'}, got {value!r}"
        if not (self.min <= value <= self.max):
            show = (lambda v: f"{v:g}") if self.kind is float else (lambda v: str(int(v)))
            return f"{self.name} must be between {show(self.min)} and {show(self.max)}, got {show(value)}"
        return None


BAKE_SETTINGS = (
    Setting("mode", "Mode", "enum", "SHADOWED", "What light the bake captures: the cosine falloff only, with "
            "shadows, with light bounced between surfaces (in color), or with shiny reflections", items=MODE_ITEMS),
    Setting("degree", "Lighting Detail", int, 2, "Lighting detail: 1–2 soft light, 4–8 sharp sun shadows (the "
            "spherical-harmonic degree L: (L+1)² numbers per vertex, three times that in color)", 0,
            MAX_BAKE_DEGREE, auto="auto_degree"),
    Setting("samples", "Samples", int, 256, "Rays per vertex at most: more rays, less noise. From 512 on, "
            "each vertex spends them where its shadows have edges (open sky and solid walls need few)",
            1, 1 << 20, auto="auto_samples"),
    Setting("bounces", "Bounces", int, 0, "Interreflection bounces; 0 = until a bounce adds less than "
            "the tolerance", 0, 64, auto_means=0, only_with=_BOUNCING),
    Setting("tolerance", "Tolerance", float, 1e-3, "Stop bouncing when a bounce adds less than this "
            "fraction of the energy", 1e-6, 0.5, only_with=_BOUNCING),
    Setting("glossy_bounces", "Reflect Bounced Light", bool, True, "Glossy: reflections and the diffuse part "
            "show the light the surroundings bounce, in their color (a red floor in a shiny ball), not only "
            "the environment's; the plan skips it where nothing around reflects light",
            only_with=("mode", ("GLOSSY",))),
    Setting("glossy_clusters", "Glossy Clusters", int, 0, "Glossy: keep the transfer matrices whole (0), or "
            "compress them into this many clusters of a few basis matrices each (clustered PCA): far smaller "
            "and faster to relight at high detail, at the error the bake log states", 0, 4096,
            only_with=("mode", ("GLOSSY",))),
    Setting("glossy_basis", "Basis Matrices", int, 8, "Glossy Clusters: basis matrices per cluster (more: "
            "closer to the whole matrices, larger)", 1, 64, only_with=("mode", ("GLOSSY",))),
    Setting("seed", "Seed", int, 0, "Another seed gives another, equally good pattern of noise",
            0, (1 << 31) - 1),
    Setting("occluders", "Occluders", "enum", "VISIBLE", "Which other objects cast shadows on the baked "
            "ones (and, interreflected, bounce light onto them)",
            items=OCCLUDER_ITEMS),
    Setting("target", "Store In", "enum", "VERTICES", "Where the bake is stored: per vertex, or per texel of "
            "a float image over a UV map", items=TARGET_ITEMS),
    Setting("resolution", "Resolution", int, 256, "Texels per side of each object's transport image "
            "(Store In: Texels)", 8, 8192, only_with=_MAY_STORE_TEXELS),
    Setting("uv_map", "UV Map", str, "", "The UV map the texels follow (Store In: Texels); empty: the map "
            "used for rendering", only_with=_MAY_STORE_TEXELS),
    Setting("plan", "Plan", bool, True, "Skip work that cannot change the result: parts nothing can "
            "shadow get their exact light without rays, objects that cannot shadow are left out"),
    Setting("spatial_reuse", "Reuse Between Vertices", bool, True, "On fine meshes (4,096 vertices and more, "
            "512 samples and more), trace a subset of the vertices and predict the rest from their neighbours "
            "where the light varies slowly (each prediction checked; contacts and borders always traced): "
            "fewer rays for the same noise", only_with=("mode", ("SHADOWED", "INTERREFLECTED"))),
    Setting("auto_degree", "Auto Lighting Detail", bool, False, "Pick the smallest lighting detail (degree) "
            "the environment needs for the target error"),
    Setting("auto_samples", "Auto Samples", bool, False, "Pick the samples the target error needs "
            "(from a quick trial bake)"),
    Setting("target_error", "Target Error", float, 0.01, "Noise you accept, as a fraction of the "
            "brightness (0.01 = 1%): the automatic choices aim for it and Predict Cost says which samples "
            "reach it", 1e-4, 0.5),
    # what the bake may change in the user's data to make a selection bakeable (off: it refuses)
    Setting("active_only", "Bake Active Only", bool, False, "Bake the active object only: the other selected "
            "objects only cast shadows (and bounce light), as Cycles' Selected to Active"),
    Setting("single_user", "Make Single User", bool, False, "Give each selected object that shares its "
            "mesh with another object (a linked duplicate) its own copy of the mesh, then bake"),
    Setting("apply_modifiers", "Apply Modifiers", bool, False, "Apply the modifiers that change the "
            "vertex count (Subdivision Surface, …) into the mesh, then bake the result"),
)
# what the core bake takes
CORE_SETTINGS = ("mode", "degree", "samples", "seed", "bounces", "tolerance", "spatial_reuse")
BY_NAME = {s.name: s for s in BAKE_SETTINGS}

BakeSettings = make_dataclass(
    "BakeSettings", [(s.name, s.kind if s.kind != "enum" else str, s.default) for s in BAKE_SETTINGS],
    frozen=True)
BakeSettings.__doc__ = "A complete, checked set of bake settings (the defaults: ``BakeSettings()``)."
DEFAULTS = BakeSettings()


def gathers_bounces(cfg: BakeSettings) -> bool:
    """Does a bake of these settings gather the light surfaces bounce (albedo, bounce surfaces)?
    Interreflected bakes, and glossy ones with Reflect Bounced Light (the plan may still find
    nothing to bounce: :attr:`.planning.Plan.bounce_possible`)."""
    return cfg.mode == "INTERREFLECTED" or (cfg.mode == "GLOSSY" and cfg.glossy_bounces)


def check(values: dict) -> BakeSettings:
    """Defaults overridden by ``values``, each checked; raises ``ValueError`` listing every problem."""
    unknown = sorted(set(values) - set(BY_NAME))
    problems = [f"unknown setting {name!r}" for name in unknown]
    problems += [p for name, value in values.items() if name in BY_NAME
                 for p in [BY_NAME[name].check(value)] if p]
    if problems:
        raise ValueError("; ".join(problems))
    return BakeSettings(**{name: values.get(name, s.default) for name, s in BY_NAME.items()})


PRESETS = {  # name → (description, the settings it sets; the others keep their values)
    "Preview": ("Fast look: shadows at low noise cost", dict(mode="SHADOWED", degree=2, samples=64, plan=True)),
    "Production": ("Clean shadows: 1% noise", dict(mode="SHADOWED", degree=3, samples=1024, plan=True,
                                                   target_error=0.01)),
    "Interreflected": ("Shadows and bounced light in color", dict(mode="INTERREFLECTED", degree=2, samples=512,
                                                                  bounces=0, plan=True)),
}
for _name, (_, _values) in PRESETS.items():  # every preset is a valid set of settings
    check(_values)

# Blender preset files (``presets/prt_bake/bake/<Name>.py`` in the extension, and users' own):
# the object handling fixes are never part of a preset — they change the user's objects — nor is
# the UV map, which names one object's data.
NOT_IN_PRESETS = ("active_only", "single_user", "apply_modifiers", "uv_map")  # uv_map: per object
PRESET_SETTINGS = tuple(s.name for s in BAKE_SETTINGS if s.name not in NOT_IN_PRESETS)
PRESET_DEFINE = "bake = bpy.context.scene.prt.bake"


def preset_text(values: dict) -> str:
    """The Blender preset file that sets ``values`` (setting name → value) on a scene's bake
    settings (what Blender's own *Add Preset* writes, for the shipped presets)."""
    unknown = set(values) - set(PRESET_SETTINGS)
    if unknown:
        raise ValueError(f"not preset settings: {sorted(unknown)}")
    return "\n".join(["import bpy", "", PRESET_DEFINE] + [f"bake.{k} = {v!r}" for k, v in values.items()]) + "\n"
