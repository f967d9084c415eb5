"""What each renderer can show of a bake: the attribute budgets of Eevee and the viewport shader.

A bake whose layout needs more attributes than a renderer takes is shown there at the highest
degree that fits (the packing is coefficient-major, so a lower degree is a prefix of the
stream). The viewport and the node groups both fall back this way and say so.
"""

from __future__ import annotations

from ..prt_addon import packing, sh

EEVEE_ATTRIBUTE_LIMIT = 14  # Attribute nodes per Eevee material (15+ renders magenta)
VIEWPORT_VERTEX_INPUTS = 16  # the gpu module's vertex inputs; one is the position, one the albedo
VIEWPORT_ATTRIBUTE_LIMIT = VIEWPORT_VERTEX_INPUTS - 2


GLOSSY_MAX_DISPLAY_DEGREE = 3  # a glossy display reads the incident radiance M·L (K × 3 floats) per vertex:
#   degree 3 = 12 attributes + 1 for the diffuse part (Eevee ≤ 14); viewport: 12 + position, normal, diffuse ≤ 16


def glossy_display_degree(degree: int) -> int:
    """The degree the viewport and the renders show of a glossy bake (its lobe clamped to it)."""
    return min(degree, GLOSSY_MAX_DISPLAY_DEGREE)


def _fitting(degree: int, rgb: bool, limit: int) -> int:
    while degree > 0 and packing.attribute_count(sh.sh_count(degree), rgb) > limit:
        degree -= 1
    return degree


def render_degree(degree: int, rgb: bool) -> int:
    """The highest degree ≤ ``degree`` the Eevee/Cycles node group shows."""
    return _fitting(degree, rgb, EEVEE_ATTRIBUTE_LIMIT)


def viewport_degree(degree: int, rgb: bool) -> int:
    """The highest degree ≤ ``degree`` the viewport shader shows."""
    return _fitting(degree, rgb, VIEWPORT_ATTRIBUTE_LIMIT)


def display_note(degree: int, rgb: bool) -> str | None:
    """What the viewport and renders will show of a bake at ``degree``, when it is less."""
    view, render = viewport_degree(degree, rgb), render_degree(degree, rgb)
    if view == degree and render == degree:
        return None
    n = packing.attribute_count(sh.sh_count(degree), rgb)
    return (f"degree {degree} {'RGB' if rgb else 'mono'} needs {n} attributes: the viewport shows degree "
            f"{view} and Eevee/Cycles renders degree {render} (attribute limits "
            f"{VIEWPORT_ATTRIBUTE_LIMIT} and {EEVEE_ATTRIBUTE_LIMIT}); the bake keeps every band")
