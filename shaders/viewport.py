"""Viewport PRT drawing: GPU batches of baked meshes, each drawn by its kind's :mod:`.viewport_programs`.

Takes everything as values — the light, the exposure, and for each object a :class:`DrawItem`
(its identity, a content key, its world matrix and a function building its arrays) — and
knows nothing of operators or bake metadata. Batches are cached per object identity
(``as_pointer`` of the original object, never its name: a linked "A" and a local "A" are two
objects) and rebuilt when the item's key changes. Each object is drawn on its own: one that
fails is reported in :func:`problems` and never hides the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..prt_addon import sh
from . import viewport_programs
from .viewport_programs import ATTRIBUTES

_batches: dict = {}  # object identity → (key, batch)
_problems: dict = {}  # object name → why it is not drawn (in full)


@dataclass
class DrawItem:
    """One object to draw. ``build()`` → ``(positions (N, 3), groups (n, N, 4), albedo (N, 3),
    indices (M, 3) or None)`` in object space, float32; ``degree``/``rgb`` the drawn layout.
    A texel bake has a ``texture()`` (its atlas as a GPUTexture) and ``resolution``, and its
    ``build()`` gives the UVs of the bake (N, 2) in place of the groups."""

    identity: int
    name: str
    key: tuple
    matrix_world: object
    degree: int
    rgb: bool
    build: Callable
    note: str = ""  # shown in the panel although the object is drawn (e.g. a lower degree)
    texture: Callable | None = None
    resolution: int = 0
    glossy: GlossyLook | None = None  # a glossy bake: ``build()`` gives the incident stream (see GlossyLook)
    program: viewport_programs.Program = ATTRIBUTES  # how it is drawn (TEXELS, GLOSSY: the kinds set it)

    @property
    def layout(self) -> tuple:
        return self.program, self.degree, self.rgb


@dataclass
class GlossyLook:
    """What a glossy item draws with besides its arrays: per material slot its
    :class:`prt_addon.layers.Terms` (lobe axes and band weights, glossy weight and diffuse layer
    by n·v). Its ``build()`` gives ``(positions, incident groups (RGB stream of M·L), diffuse
    radiance (N, 3), indices or None, normals (N, 3), slot of each drawn triangle (T,))``, object
    space; each slot's triangles are drawn with its own terms."""

    terms: list

    def slot(self, i: int):
        return self.terms[min(max(i, 0), len(self.terms) - 1)]  # a slot added after the bake: the last one's


def clear_cache() -> None:
    _batches.clear()
    _problems.clear()


def forget(identity: int) -> None:
    _batches.pop(identity, None)


def problems() -> dict:
    """Objects the display skips or shows reduced, with the reason (shown in the panel)."""
    return dict(_problems)


def set_problem(name: str, why: str | None) -> None:
    if why:
        _problems[name] = why
    else:
        _problems.pop(name, None)


def _batch(item: DrawItem):
    cached = _batches.get(item.identity)
    if cached is not None and cached[0] == item.key:
        return cached[1]
    arrays = item.build()
    if arrays[0].shape[0] == 0:
        raise ValueError("its evaluated mesh is empty (a modifier or deletion removed every face)")
    batch = item.program.batch(item, sh.sh_count(item.degree), arrays)
    _batches[item.identity] = (item.key, batch)
    return batch


def _draw_layout(items, light, exposure: float, view_projection, eye) -> int:
    """All ``items`` of one layout: one shader bind and what they share (the light), then per
    object only its batch and matrix. One that fails is reported and never hides the others."""
    from mathutils import Matrix

    program, degree, rgb = items[0].layout
    K = sh.sh_count(degree)
    shader = program.shader(K, rgb)
    keep = [program.bind(shader, light, exposure, K)]  # kept alive until the draws below are done
    vp = Matrix(view_projection)
    drawn = 0
    for item in items:
        try:
            program.draw(shader, item, _batch(item), vp, eye, exposure, keep)
        except Exception as exc:  # noqa: BLE001 — one broken object never hides the others
            _batches.pop(item.identity, None)
            set_problem(item.name, f"not drawn: {exc}")
            continue
        set_problem(item.name, item.note or None)
        drawn += 1
    return drawn


def layouts(items) -> dict:
    """``items`` grouped by drawn layout ``(program, degree, rgb)``, in first-seen order."""
    groups: dict = {}
    for item in items:
        groups.setdefault(item.layout, []).append(item)
    return groups


def draw_items(items, light, exposure: float, view_projection, eye=(0.0, 0.0, 1.0, 0.0)) -> int:
    """Draw ``items`` under ``light`` (K, 3, any degree: cut or zero-padded per layout); returns
    how many were drawn. ``view_projection``: the 4×4 projection·view matrix; ``eye``: the
    viewer for glossy items, world space — ``(x, y, z, 1)`` a camera position, ``(x, y, z, 0)``
    the direction toward an orthographic viewer."""
    import gpu

    drawn = 0
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(True)  # our own triangles must hide each other
    try:
        for group in layouts(items).values():
            drawn += _draw_layout(group, light, exposure, view_projection, eye)
    finally:
        gpu.state.depth_mask_set(False)
        gpu.state.depth_test_set("NONE")
    return drawn


def unregister() -> None:
    clear_cache()
    for program in viewport_programs.PROGRAMS:
        program.clear()
