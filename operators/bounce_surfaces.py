"""Light from every surface: the other objects of an interreflected bake pass light on too.

:func:`gather` turns each visible shadow-casting mesh object that is not baked into a
*bounce-only* part: its evaluated geometry and material albedo join the bake as extra nodes —
traced, bounced, never written — unless the planner's bound
(:func:`prt_addon.planning.bounce_bound`) shows it cannot send the receivers a share of light
above the bake's tolerance; then it stays a blocker and the plan says so. Instances (and
non-mesh objects) only block light so far.

:func:`refine_parts` adds bounce nodes where a surface is coarser than the receivers' own
detail (:mod:`prt_addon.refine`), within a node budget, so a 4-vertex floor passes on the
contact shadow under the object standing on it.
"""

from __future__ import annotations

import numpy as np

from ..prt_addon import planning, refine
from . import albedo as albedo_mod
from .scene_data import MeshArrays, evaluated_mesh, shading_nodes

BUDGET_FACTOR = 2  # bounce nodes added by refinement: at most this × the receivers' nodes …
MIN_BUDGET = 20_000  # … or this many, whichever is more


def _surface(obj, depsgraph, notes) -> tuple | None:
    try:
        sources = albedo_mod.sources_for(obj)
        arrays = evaluated_mesh(obj, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources))
    except RuntimeError:
        return None  # no geometry (an empty text, a curve with no extrusion)
    if not arrays.tris.size:
        return None
    split = shading_nodes(arrays)
    if split is not None:
        arrays = split.node_arrays(arrays)
    return arrays, albedo_mod.vertex_albedo(obj, arrays, sources, notes)


def gather(context, depsgraph, receiver_parts, sources, tolerance: float, notes: list):
    """→ ``(bounce parts [(name, MeshArrays, albedo)], the sources that stay blockers only)``."""
    points = np.concatenate([p.verts for p in receiver_parts])
    surfaces, blockers = [], []
    for source in sources:
        obj = source.objects[0]
        if len(source.objects) != 1 or source.name != obj.name or obj.type != "MESH":
            blockers.append(source)  # an instance, or not a mesh: it blocks light only
            continue
        found = _surface(obj, depsgraph, notes)
        if found is None:
            blockers.append(source)
            continue
        arrays, rho = found
        bound = planning.bounce_bound(points, arrays.verts, float(rho.max()) if rho.size else 0.0)
        if bound < tolerance:
            notes.append(f"{obj.name}: too small, far or dark to bounce light onto the baked objects "
                         f"(≤ {100 * bound:.2g}% of the sky's), blocker only")
            blockers.append(source)
            continue
        notes.append(f"{obj.name}: bounces light onto the baked objects (≤ {100 * bound:.2g}% of the sky's), "
                     "not baked itself")
        surfaces.append((obj.name, arrays, rho))
    return surfaces, blockers


def refine_parts(parts, albedos, stored, names, notes: list):
    """Every part with bounce nodes where it is coarser than the receivers' detail; the first
    rows of each part stay its own nodes."""
    receivers = parts[:len(stored)]
    target = refine.target_edge(np.concatenate([refine.edge_lengths(p.verts, p.tris).ravel() for p in receivers]))
    budget = max(MIN_BUDGET, BUDGET_FACTOR * sum(stored))
    counts = [refine.subdivisions(p.verts, p.tris, target, budget) for p in parts]
    total = sum(int(((n + 1) * (n + 2) // 2 - 3).sum()) for n in counts)
    if total > budget:  # share the budget in proportion
        counts = [refine.subdivisions(p.verts, p.tris, target, budget * 0.9 * _share(n, total))
                  for p, n in zip(parts, counts)]
    out_parts, out_albedo = [], []
    for i, (part, n) in enumerate(zip(parts, counts)):
        rho = albedos[i] if albedos else None
        if n.max() > 1:
            v, t, nrm, rho = refine.refine(part.verts, part.tris, part.normals, rho, n)
            added = v.shape[0] - part.verts.shape[0]
            notes.append(f"{names[i]}: {added:,} bounce nodes added (its triangles refined to edges ≤ "
                         f"{target:.3g}, the baked objects' detail)")
            part = MeshArrays(part.obj, v, t, nrm, np.zeros(len(t), np.int64))
        out_parts.append(part)
        if rho is not None:
            out_albedo.append(rho)
    return out_parts, out_albedo


def _share(n, total) -> float:
    return int(((n + 1) * (n + 2) // 2 - 3).sum()) / max(total, 1)
