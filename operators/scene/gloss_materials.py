"""The glossy part of an object's material, for glossy bakes: GGX roughness and weights.

Read per material slot (a multi-material mesh has a lobe per material) from the slot's surface
shader — a Principled BSDF or a Glossy BSDF, the user's original material, never a PRT copy —
and the sockets' own values:

* Principled: roughness ``Roughness``; a conductor of F0 ``Base Color`` weighted ``metallic``
  and a dielectric coat of ``F0 = ((IOR − 1)/(IOR + 1))² · 2 · Specular IOR Level`` (Blender's
  dielectric specular at normal incidence) over the diffuse base, weighted ``1 − metallic``
  (:func:`prt_addon.layers.principled`: Fresnel, multiscatter energy and layering by view).
* Glossy BSDF: roughness ``Roughness``, glossy weight ``Color`` (no Fresnel), no diffuse part.

``specular`` is the glossy weight at normal incidence (what the plan and logs state).
Anything else (no material, another shader, linked roughness) falls back to :data:`DEFAULT`
and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...prt_addon import layers
from ..store.originals import original_of
from .albedo import material_tree, surface_shader


@dataclass
class Gloss:
    """A slot's :class:`prt_addon.layers.Finish` and what reading it noted; the rest derives from the finish."""

    finish: layers.Finish = field(default_factory=lambda: layers.principled(0.5, 0.0, (0.8, 0.8, 0.8), 0.04))
    notes: list = field(default_factory=list)

    @property
    def roughness(self) -> float:
        return self.finish.roughness

    @property
    def specular(self) -> tuple:
        return self.finish.normal_weight

    @property
    def diffuse_weight(self) -> float:
        return self.finish.dielectric_weight


DEFAULT = Gloss()


def _value(node, name, fallback, notes, material):
    socket = node.inputs.get(name)
    if socket is None:
        return fallback
    if socket.is_linked:
        notes.append(f"'{material.name}': {name} is driven by a node; using its own value")
    value = socket.default_value
    return tuple(value)[:3] if hasattr(value, "__len__") else float(value)


def _principled(node, material, notes) -> Gloss:
    rough = _value(node, "Roughness", 0.5, notes, material)
    metallic = min(max(_value(node, "Metallic", 0.0, notes, material), 0.0), 1.0)
    base = _value(node, "Base Color", (0.8, 0.8, 0.8), notes, material)
    ior = max(_value(node, "IOR", 1.5, notes, material), 1.0)
    level = _value(node, "Specular IOR Level", 0.5, notes, material)
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level
    return Gloss(layers.principled(rough, metallic, base, f0), notes)


def _slot_gloss(material, notes) -> Gloss | None:
    shader = surface_shader(material_tree(material))
    if shader is None:
        return None
    if shader.bl_idname == "ShaderNodeBsdfPrincipled":
        return _principled(shader, material, notes)
    if shader.bl_idname in ("ShaderNodeBsdfAnisotropic", "ShaderNodeBsdfGlossy"):
        color = _value(shader, "Color", (1.0, 1.0, 1.0), notes, material)
        rough = _value(shader, "Roughness", 0.5, notes, material)
        return Gloss(layers.glossy_bsdf(rough, color), notes)
    return None


def glosses_of(obj) -> list:
    """The glossy lobe and weights of each of ``obj``'s material slots (one for an object without
    slots), see the module doc; a slot without a usable shader gets :data:`DEFAULT`, said once."""
    notes: list = []
    found = [_slot_gloss(original_of(slot.material), notes) for slot in obj.material_slots] or [None]
    if any(g is None for g in found):
        notes.append(f"'{obj.name}': a material without a Principled or Glossy BSDF; its glossy part: "
                     f"roughness {DEFAULT.roughness}, weight {DEFAULT.specular[0]}")
    out = [g if g is not None else Gloss() for g in found]
    out[0].notes = notes  # the notes travel once, with the first slot
    return out
