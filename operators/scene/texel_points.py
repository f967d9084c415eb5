"""The bake points of a texel bake, read from the scene: the UV map it follows, the points of the
evaluated surface at its texel centres (:mod:`prt_addon.texels`), their seams and texel sizes, and the
checks made before any work. The atlas they are stored in is :mod:`..store.texel_images`."""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass

import numpy as np

from ...prt_addon import seams, sh, texels
from ...prt_addon.settings import gathers_bounces
from ..store.texel_images import image_name, is_ours
from .geometry import MeshArrays, SceneDataError

OVERLAP_NOTE = 0.01  # report UV overlaps above this fraction of the covered texels
UV_SLACK = 1e-4  # UVs this far past the 0–1 square are its edge (float32 unwrapping), not outside it


@dataclass
class TexelTarget:
    """One receiver baked per texel: its points follow its vertices in the receiver's rows."""

    uv_map: str
    points: texels.TexelPoints
    first: int  # row of the first point within the receiver's part (= its vertex count)
    scale: np.ndarray  # (P,) a texel's side in world units at each point
    seam: tuple = ()  # (uv_one, uv_two): points of the UV seams seen from each side (prt_addon.seams)

    @property
    def rows(self) -> slice:
        return slice(self.first, self.first + self.points.P)


def uv_map_name(obj, wanted: str) -> str:
    """The UV map a texel bake of ``obj`` follows: ``wanted``, or the one used for rendering."""
    layers = obj.data.uv_layers
    if wanted:
        if wanted not in layers:
            names = ", ".join(f"'{u.name}'" for u in layers) or "none"
            raise SceneDataError(f"'{obj.name}' has no UV map '{wanted}' (it has {names}): pick one in "
                                 "Bake › Texels, leave UV Map empty for the render UV map, or Add Lightmap UV")
        return wanted
    render = next((u for u in layers if u.active_render), None) or layers.active
    if render is None:
        raise SceneDataError(f"'{obj.name}' has no UV map, which a texel bake needs: Add Lightmap UV (PRT › "
                             "Bake) makes one, or store the bake in Vertices")
    return render.name


def check_target(obj, cfg, degree: int, extra: int = 0) -> None:
    """Refuse what would stop a texel bake of ``obj`` at ``degree`` before anything is done
    (``extra``: floats a texel holds besides its transport — a glossy bake's compressed matrices)."""
    import bpy

    uv_map_name(obj, cfg.uv_map)
    floats = texels.stream_floats(sh.sh_count(degree), gathers_bounces(cfg), extra)
    atlas = texels.Atlas(cfg.resolution, cfg.resolution, floats)
    problem = atlas.problem()
    if problem:
        raise SceneDataError(f"'{obj.name}': {problem}")
    image = bpy.data.images.get(image_name(obj))
    if image is not None and not is_ours(image):
        raise SceneDataError(f"an image named '{image.name}' exists that PRT Bake did not write: rename it to "
                             f"bake '{obj.name}' per texel (it is left untouched)")


@contextlib.contextmanager
def render_levels(obj, depsgraph):
    """Evaluate ``obj`` with its subdivision modifiers at their render levels (renders read the
    texels through the render level's UVs), then put its viewport levels back."""
    changed = [(m, m.levels) for m in obj.modifiers
               if m.type in {"SUBSURF", "MULTIRES"} and m.show_viewport and m.levels != m.render_levels]
    try:
        for m, _ in changed:
            m.levels = m.render_levels
        if changed:
            depsgraph.update()
        yield
    finally:
        for m, level in changed:
            m.levels = level
        if changed:
            depsgraph.update()


def texel_part(arrays: MeshArrays, uv_map: str, resolution: int) -> tuple:
    """``(arrays with the bake points appended as extra vertices, TexelTarget)``: the points are
    vertices of no triangle; the ray scene keeps the mesh's triangles."""
    if arrays.texel_uv is None:
        raise SceneDataError(f"'{arrays.obj.name}': UV map '{uv_map}' has no data on the evaluated mesh (a "
                             "modifier removed it): pick another UV map")
    lo, hi = float(arrays.texel_uv.min(initial=0.0)), float(arrays.texel_uv.max(initial=1.0))
    if lo < -UV_SLACK or hi > 1.0 + UV_SLACK:  # wrapped UVs or UDIM tiles: the atlas holds the 0–1 square only
        raise SceneDataError(f"'{arrays.obj.name}': UV map '{uv_map}' reaches outside the 0–1 square ({lo:.3g} … "
                             f"{hi:.3g}: wrapped UVs or UDIM tiles), where a texel bake would shade the wrong place: "
                             "Add Lightmap UV (PRT › Bake) makes one inside it")
    points = texels.rasterize(arrays.texel_uv, resolution, resolution)
    if points.P == 0:
        raise SceneDataError(f"'{arrays.obj.name}': UV map '{uv_map}' covers no texel of the 0–1 UV square (its "
                             "faces' UVs collapse to a point): Add Lightmap UV (PRT › Bake) makes one "
                             "that does")
    corner = None
    if arrays.corner_normals is not None and arrays.tri_loops is not None:
        corner = arrays.corner_normals[arrays.tri_loops]
    if corner is None:
        corner = arrays.normals[arrays.tris]
    pos, normals = texels.surface(points, arrays.verts, arrays.tris, corner)
    scale = texels.texel_size(points, arrays.verts, arrays.tris, arrays.texel_uv)
    seam = seams.find(arrays.tris, arrays.texel_uv, corner, resolution, resolution)
    target = TexelTarget(uv_map, points, arrays.verts.shape[0], scale, seam)
    part = dataclasses.replace(arrays, verts=np.concatenate([arrays.verts, pos]),
                               normals=np.concatenate([arrays.normals, normals]))
    return part, target


def notes_for(obj, target: TexelTarget) -> list:
    covered = int(target.points.covered.sum())
    if covered and target.points.overlapping > OVERLAP_NOTE * covered:
        share = 100.0 * target.points.overlapping / covered
        return [f"'{obj.name}': UV map '{target.uv_map}' overlaps itself ({share:.0f}% of the covered texels are "
                "shared by several faces, which then get one averaged value): Add Lightmap UV (PRT › Bake › "
                "Storage) makes a UV map without overlaps"]
    if not covered:
        return [f"'{obj.name}': UV map '{target.uv_map}' covers no texel inside the 0–1 UV square"]
    return []


def usable_points(inputs, rows: np.ndarray, seed: int) -> np.ndarray:
    """Per point of ``rows`` (global rows of the bake input): False where its probes see mostly
    back faces (it sits inside a wall or under an object sunk into the surface)."""
    fraction = texels.backfacing(inputs, rows, seed)
    return fraction <= texels.BACKFACE_LIMIT


