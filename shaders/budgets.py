"""What each renderer can show of a bake: the attribute budgets of Eevee and the viewport shader.

A diffuse bake whose layout needs more attributes than a renderer takes is still shown whole:
the viewport reads it from a stream texture, Eevee and Cycles read its radiance, written on light
changes. A glossy bake is drawn in the viewport at any degree (``M·L`` from a stream texture);
the renders read ``M·L`` per vertex from attributes and stay within their budget
(:data:`GLOSSY_MAX_RENDER_DEGREE`).
"""

from __future__ import annotations

from ..prt_addon import packing, sh

EEVEE_ATTRIBUTE_LIMIT = 14  # Attribute nodes per Eevee material (15+ renders magenta)
VIEWPORT_VERTEX_INPUTS = 16  # the gpu module's vertex inputs; one is the position, one the albedo
VIEWPORT_ATTRIBUTE_LIMIT = VIEWPORT_VERTEX_INPUTS - 2


GLOSSY_MAX_RENDER_DEGREE = 3  # a glossy render reads the incident radiance M·L (K × 3 floats) per vertex:
#   degree 3 = 12 attributes + 1 for the diffuse part (Eevee ≤ 14)


def glossy_render_degree(degree: int) -> int:
    """The degree Eevee and Cycles show of a glossy bake (the viewport shows every degree)."""
    return min(degree, GLOSSY_MAX_RENDER_DEGREE)


def _fitting(degree: int, rgb: bool, limit: int) -> int:
    while degree > 0 and packing.attribute_count(sh.sh_count(degree), rgb) > limit:
        degree -= 1
    return degree


# the highest degree whose layout group Eevee compiles quickly on a software GL (bench_render_degree.py,
# llvmpipe, first render of a 64² frame): mono 3 in 3.2 s and RGB 2 in 3.1 s, where RGB 3 took 96 s
# and mono 4 and 6 did not finish in 120 s; the radiance group compiles in 2.3–3.0 s at any degree
LAYOUT_GROUP_MAX_DEGREE = {False: 3, True: 2}


def layout_group_degree(degree: int, rgb: bool) -> int:
    """The highest degree ≤ ``degree`` a layout group shades, quick to compile and within the
    attributes; beyond it a diffuse bake renders through its radiance."""
    return min(render_degree(degree, rgb), LAYOUT_GROUP_MAX_DEGREE[rgb])


def render_degree(degree: int, rgb: bool) -> int:
    """The highest degree ≤ ``degree`` a layout node group holds (Eevee's attribute budget); a
    diffuse bake beyond it renders through its radiance (:mod:`operators.kinds.radiance_streams`)."""
    return _fitting(degree, rgb, EEVEE_ATTRIBUTE_LIMIT)


def fits_viewport_inputs(degree: int, rgb: bool) -> bool:
    """Does the layout fit the viewport shader's vertex inputs (else it is drawn through a stream
    texture, :data:`shaders.viewport_programs.STREAM`)?"""
    return packing.attribute_count(sh.sh_count(degree), rgb) <= VIEWPORT_ATTRIBUTE_LIMIT
