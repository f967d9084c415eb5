"""The bake planner: compute, per object and per vertex, only what the scene can show.

Proofs, not guesses — everything skipped is exactly what a full bake would give:

* **Unoccludable vertices.** A ray leaves vertex ``p`` (normal ``n``) from ``p + ε n`` into the
  upper hemisphere, so its height ``(x − p)·n`` only grows from ``ε``. Geometry whose height
  above the tangent plane is below ``ε/2`` everywhere can never be hit. For the vertex's own
  object the highest point is the support function ``h(n) = max_i x_i·n`` (exact, a chunked
  matrix product); other objects are bounded by their box corners. A vertex below all of
  them is *proven unoccluded*: its shadowed transport is the analytic unshadowed one, 0 rays.
  A convex object alone is proven everywhere.
* **Occluders.** An object that lies below the tangent plane of every receiver vertex it
  could shadow is left out of the ray-tracing scene.
* **Interreflection** needs albedo > 0 and occlusion to bounce from; otherwise 0 bounces.
  With occlusion, the bake bounces until a bounce adds less than a tolerance tied to the
  target error (``target/4``, or the caller's tolerance if smaller) and reports how many it took.
* **Degree.** The shading of an unoccluded vertex has band energies ``A_l² Σ_m |L_lm|²``
  (Funk–Hecke); shadows add energy to every band, so for shadowed bakes the fall-off envelope
  ``max(A_l, A_{l−1})`` is used. The smallest degree whose discarded relative energy (RMS
  over all normals) is below the target is chosen: a constant world needs L = 0.
* **Samples** from the target error and the pilot noise (:mod:`.estimate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import raytrace, sh, transport
from .settings import DEFAULTS

SELF_PROOF_MAX_VERTICES = 60_000  # beyond this the support-function proof is skipped (traced)


@dataclass
class Receiver:
    name: str
    verts: np.ndarray  # (V, 3) world space
    tris: np.ndarray  # (T, 3)
    normals: np.ndarray | None = None
    albedo: np.ndarray | None = None  # (V, 3) for interreflection


@dataclass
class Occluder:
    name: str
    triangles: np.ndarray  # (M, 3, 3) world space


@dataclass
class ObjectPlan:
    name: str
    vertices: int
    proven: int  # vertices proven unoccluded (0 rays)
    occluders: list  # names of other objects that can shadow it
    reasons: list = field(default_factory=list)


@dataclass
class Plan:
    mode: str
    degree: int
    samples: int
    tolerance: float
    objects: list
    traced: np.ndarray  # global vertex indices that need rays
    occluders: list  # names of occluder-only objects kept in the ray scene
    dropped_occluders: list
    bounce_possible: bool
    notes: list = field(default_factory=list)

    @property
    def rays(self) -> int:
        return 0 if self.mode == "UNSHADOWED" else int(self.traced.size) * self.samples

    def explain(self) -> str:
        lines = [f"Plan: {self.mode.lower()}, degree {self.degree}, {self.samples} samples, "
                 f"{self.rays:,} rays"]
        lines += [f"{o.name}: " + "; ".join(o.reasons) for o in self.objects]
        if self.dropped_occluders:
            lines.append(f"left out as occluders (cannot shadow any receiver): {', '.join(self.dropped_occluders)}")
        lines += self.notes
        return "\n".join(lines)


def _morton(cell: np.ndarray) -> np.ndarray:
    """Interleave the bits of three 10-bit cell coordinates (N, 3) → Z-order keys (N,)."""
    key = np.zeros(cell.shape[0], np.int64)
    for bit in range(10):
        for axis in range(3):
            key |= ((cell[:, axis] >> bit) & 1) << (3 * bit + axis)
    return key


def _below_own_geometry(verts, used, normals, points, eps, group: int = 32, chunk: int = 2048):
    """Bool per point: is all of the object's geometry below ``eps`` over its tangent plane?

    Exact, but avoids the V×V products: the object's vertices are cut into spatially coherent
    groups of ``group`` with axis-aligned boxes (centre ``c``, half-extent ``h``). A point is
    first tested against one vertex of every group (most occluded points fail here), then
    only groups whose bound ``c·n + Σ|n_i| h_i`` can reach ``eps`` are checked vertex by vertex.
    """
    x = verts[used]
    U = x.shape[0]
    lo, hi = x.min(axis=0), x.max(axis=0)
    cell = np.minimum(((x - lo) / np.maximum(hi - lo, 1e-300) * 1024).astype(np.int64), 1023)
    order = np.argsort(_morton(cell), kind="stable")  # Z-order: consecutive points are close
    n_groups = -(-U // group)
    pad = np.resize(order, n_groups * group)  # wrap-around padding repeats real vertices
    members = x[pad].reshape(n_groups, group, 3)
    gmin, gmax = members.min(axis=1), members.max(axis=1)
    centers, half = 0.5 * (gmin + gmax), 0.5 * (gmax - gmin)
    reps = members[:, 0]
    # relative to the group centre, float32 is exact to ~1e-7 of the group size (≪ eps)
    local = (members - centers[:, None]).astype(np.float32)
    ok = np.ones(points.shape[0], bool)
    for a in range(0, points.shape[0], chunk):
        n, p, e = normals[a:a + chunk], points[a:a + chunk], eps[a:a + chunk]
        base = np.einsum("ij,ij->i", p, n)
        rep_h = n @ reps.T - base[:, None]  # (C, groups): one real vertex per group
        alive = ~(rep_h >= e[:, None]).any(axis=1)
        bound = n @ centers.T + np.abs(n) @ half.T - base[:, None]
        rows, cols = np.nonzero((bound >= e[:, None]) & alive[:, None])
        if rows.size:
            nr = n[rows]
            exact = (np.einsum("pgj,pj->pg", local[cols], nr.astype(np.float32)).max(axis=1)
                     + np.einsum("pj,pj->p", centers[cols] - p[rows], nr))
            bad = np.unique(rows[exact >= e[rows]])
            alive[bad] = False
        ok[a:a + chunk] = alive
    return ok


def _box_corners(points):
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])


def _box_heights(corners, points, normals):
    """max over the 8 corners of (c − p_v)·n_v for every vertex (V,)."""
    return (normals @ corners.T).max(axis=1) - np.einsum("ij,ij->i", points, normals)


def choose_degree(light, target: float, shadowed: bool, max_degree: int = 8) -> tuple[int, list]:
    """Smallest degree whose truncated shading energy is ≤ target² of the total; also the curve."""
    light = np.asarray(light, np.float64)
    L_light = sh.degree_of_count(light.shape[0])
    A = np.abs(sh.diffuse_transfer_zonal(L_light))
    if shadowed:
        A = np.maximum(A, np.r_[A[0], A[:-1]])
    band = sh.band_of(L_light)
    energy = np.array([A[l] ** 2 * np.sum(light[band == l] ** 2) for l in range(L_light + 1)])
    total = energy.sum()
    if total <= 0:
        return 0, [0.0] * (L_light + 1)
    tail = [math.sqrt(max(energy[l + 1:].sum(), 0.0) / total) for l in range(L_light + 1)]
    for L in range(min(max_degree, L_light) + 1):
        if tail[L] <= target:
            return L, tail
    return min(max_degree, L_light), tail


@dataclass
class _Prepared:
    r: Receiver
    verts: np.ndarray
    tris: np.ndarray
    n: np.ndarray
    valid: np.ndarray
    eps: np.ndarray
    used: np.ndarray
    offset: int


def _prepare(r: Receiver, offset: int, inputs=None) -> _Prepared:
    verts = np.asarray(r.verts, np.float64)
    tris = np.asarray(r.tris, np.int64).reshape(-1, 3)
    if inputs is not None:  # the bake's derived inputs: this receiver's rows of them
        rows = slice(offset, offset + verts.shape[0])
        n, valid, scale = inputs.normals[rows], inputs.valid[rows], inputs.scale[rows]
    else:
        n, valid = transport.vertex_normals(verts, tris, r.normals)
        scale = raytrace.edge_scale(verts, tris)
    # half the smallest origin offset the tracer ever uses: geometry lower than that
    # cannot be hit by a ray leaving the vertex (so the proofs stay exact if it changes)
    eps = 0.5 * raytrace.OFFSET_FRACTION * scale
    used = np.unique(tris) if tris.size else np.zeros(0, np.int64)
    return _Prepared(r, verts, tris, n, valid, eps, used, offset)


def _plan_object(p: _Prepared, boxes, occ_boxes, mode, bounce_tolerance, bounces=0):
    """One receiver's proofs → ``(ObjectPlan, local indices still traced, occluders needed)``."""
    reasons, needed = [], set()
    idx = np.flatnonzero(p.valid)
    proven = np.ones(idx.size, bool)
    if p.used.size > SELF_PROOF_MAX_VERTICES:
        proven[:] = False
        reasons.append(f"{p.used.size:,} vertices: too many to prove unoccluded, every vertex traced")
    else:
        proven &= _below_own_geometry(p.verts, p.used, p.n[idx], p.verts[idx], p.eps[idx])
    convex = bool(proven.all()) and idx.size > 0
    shadowers = []
    for name, corners in list(boxes.items()) + list(occ_boxes.items()):
        if name == p.r.name:
            continue
        can = _box_heights(corners, p.verts[idx], p.n[idx]) >= p.eps[idx]
        if can.any():
            shadowers.append(name)
            proven &= ~can
            if name in occ_boxes:
                needed.add(name)
    n_proven = int(proven.sum())
    if convex and not shadowers:
        reasons.append("convex, no occluders → unshadowed transport is exact, 0 rays")
    elif n_proven == idx.size:
        reasons.append(f"no vertex can be occluded ({', '.join(shadowers) or 'nothing'} lies below every "
                       "tangent plane) → exact, 0 rays")
    else:
        what = "self-occluding" if not convex else "no self-occlusion"
        reasons.append(f"{what}; {n_proven:,} of {idx.size:,} vertices proven unoccluded (0 rays), "
                       f"{idx.size - n_proven:,} traced" + (f"; shadowed by {', '.join(shadowers)}"
                                                            if shadowers else ""))
    if mode == "INTERREFLECTED":
        rho = 0.0 if p.r.albedo is None else float(np.max(p.r.albedo)) if np.size(p.r.albedo) else 0.0
        if rho <= 0:
            reasons.append("albedo 0 → no bounces")
        elif n_proven == idx.size:
            reasons.append("nothing to bounce from → 0 bounces")
        else:
            until = f"bounces until a bounce adds < {100 * bounce_tolerance:.2g}%"
            reasons.append(f"albedo up to {rho:.2g} → " + (f"exactly {bounces} bounce(s)" if bounces else until))
    return ObjectPlan(p.r.name, p.verts.shape[0], n_proven, shadowers, reasons), idx[~proven], needed


def make_plan(receivers, occluders=(), *, mode=DEFAULTS.mode, degree=DEFAULTS.degree, samples=DEFAULTS.samples,
              target_error=DEFAULTS.target_error,
              light=None, auto_degree=False, auto_samples=False, pilot=None, tolerance=None,
              inputs=None, bounces=0) -> Plan:
    """Analyse the scene and decide what to compute (see module doc).

    ``light``: coefficients (K, 3) at a high degree (for ``auto_degree``); ``pilot``: an
    optional callable ``(degree, traced) -> estimate.Prediction`` for ``auto_samples``;
    ``inputs``: the bake's :class:`~.bake_input.BakeInput` of all receivers in order (their
    normals and edge scales are read from it, not recomputed); ``bounces``: a fixed bounce
    count (0: until converged), as the bake will run it.
    """
    mode = mode.upper()
    notes = []
    bounce_tolerance = target_error / 4 if tolerance is None else min(tolerance, target_error / 4)
    if auto_degree and light is not None:
        degree, tail = choose_degree(light, target_error, mode != "UNSHADOWED")
        notes.append(f"degree {degree}: the lighting's energy beyond it is {100 * tail[degree]:.2g}% of the shading "
                     f"(target {100 * target_error:.2g}%)")
    prepared, offset = [], 0
    for r in receivers:
        prepared.append(_prepare(r, offset, inputs))
        offset += prepared[-1].verts.shape[0]
    boxes = {p.r.name: _box_corners(p.verts[p.used]) for p in prepared if p.used.size}
    occ_boxes = {o.name: _box_corners(np.asarray(o.triangles).reshape(-1, 3)) for o in occluders if len(o.triangles)}
    traced, plans, needed_occluders = [], [], set()
    any_occlusion = False
    for p in prepared:
        if mode == "UNSHADOWED":
            plans.append(ObjectPlan(p.r.name, p.verts.shape[0], 0, [], ["unshadowed: analytic, 0 rays"]))
            continue
        obj_plan, unproven, needed = _plan_object(p, boxes, occ_boxes, mode, bounce_tolerance, bounces)
        plans.append(obj_plan)
        traced.append(unproven + p.offset)
        needed_occluders |= needed
        any_occlusion |= unproven.size > 0
    traced = np.concatenate(traced) if traced else np.zeros(0, np.int64)
    dropped = [o.name for o in occluders if o.name not in needed_occluders]
    bounce_possible = mode == "INTERREFLECTED" and any_occlusion and any(
        r.albedo is not None and np.size(r.albedo) and np.max(r.albedo) > 0 for r in receivers)
    plan = Plan(mode, degree, samples, bounce_tolerance, plans, traced,
                [o.name for o in occluders if o.name in needed_occluders], dropped, bounce_possible, notes)
    if auto_samples and pilot is not None and traced.size and mode != "UNSHADOWED":
        pred = pilot(degree, traced)
        if pred.rel_error > 0:
            plan.samples = int(2 ** math.ceil(math.log2(max(16, pred.samples_for(target_error, samples)))))
            notes.append(f"{plan.samples} samples: pilot noise {100 * pred.rel_error:.2g}% at {samples}, "
                         f"error ∝ S^-{pred.slope:.2f} → {100 * target_error:.2g}% target")
    return plan


def bounce_bound(receiver_points: np.ndarray, surface_points: np.ndarray, rho_max: float) -> float:
    """An upper bound on the share of a unit sky's light a surface can bounce onto the receivers:
    ``ρ_max · sin²θ``, θ the half-angle of the surface's bounding sphere seen from the nearest point
    of the receivers' bounding box (the cosine-weighted share of a cone is at most sin²θ; the
    surface's outgoing radiance is at most ρ_max times the sky's)."""
    lo, hi = receiver_points.min(axis=0), receiver_points.max(axis=0)
    s_lo, s_hi = surface_points.min(axis=0), surface_points.max(axis=0)
    centre, radius = 0.5 * (s_lo + s_hi), 0.5 * float(np.linalg.norm(s_hi - s_lo))
    distance = float(np.linalg.norm(centre - np.clip(centre, lo, hi)))
    if distance <= radius:
        return float(rho_max)
    return float(rho_max) * (radius / distance) ** 2
