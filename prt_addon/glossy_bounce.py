"""Interreflected glossy transfer: the light the diffuse surfaces around a glossy vertex bounce onto it.

A glossy vertex's incident radiance from direction ``ω`` is the environment where the ray is open
and, where it hits a receiver's front face at ``x(ω)``, that surface's diffuse exitant radiance
``R(x) · L`` — ``R`` (V, K, 3) the diffuse interreflected transport of every receiver row (the
INTERREFLECTED bake's: albedo and every bounce included, :mod:`.transport`; bounce surfaces too),
interpolated by the hit's barycentrics. Its SH projection is then, per channel ``c``::

    M_c = M_direct + M_bounce,c,     (M_bounce,c)_ij = ∫ H(ω) Y_i(ω) R_jc(x(ω)) dω

— ``M_direct`` the shadowed matrix (:mod:`.glossy`, symmetric), ``H`` 1 where a receiver is hit.
``M_bounce`` is not symmetric and differs per channel (a red floor reflects red), so a bounced
glossy bake stores the full ``K × K × 3`` matrix per row (:func:`pack_rgb`: ``3K²`` floats, index
``(i·K + j)·3 + c``; degree 2: 243, degree 3: 768) against ``K(K+1)/2`` for a shadowed one.

Its diffuse layer gets the same light: ``E = T_direct + E_bounce`` (K, 3) with ``(E_bounce)_jc =
(1/π) ∫ H(ω) max(n·ω, 0) R_jc(x(ω)) dω`` — the *incident* diffuse transport (the glossy surface's
own albedo is not in it: the displays multiply by the material's, as for a shadowed glossy bake).

Estimator: the glossy pass's uniform set (:mod:`.glossy`); its closest hits give ``M_bounce`` and
``E_bounce`` from the very rays that give ``M_direct`` and ``T_direct``. Modelled: any number of
diffuse bounces between the receivers (glossy objects' diffuse bases among them) before the last
one onto the glossy vertex. Not modelled: glossy → anything paths (a glossy object's highlight
lighting the floor, or seen in another glossy object), and the dielectric layer's view-dependent
loss in the glossy object's diffuse reflection toward its surroundings (its base colour × (1 −
metallic) is its albedo there).
"""

from __future__ import annotations

import numpy as np

from . import glossy, rotation, sh
from .tracing import TraceSetup, receiver_hits

RAY_COST_PER_COLUMN = 0.0013  # a bounced glossy ray's time over a closest-hit ray is glossy.ray_cost + this ×
#                             the 3K + 3K² gathered columns (bench_glossy [4], closest hits 1.46× occlusion:
#                             0.0021 / 0.0013 / 0.0008 at degrees 2 / 3 / 4 — predicted within −13…+26%)


def ray_cost(degree: int) -> float:
    """Time of a bounced glossy pass's ray over a closest-hit ray: the matrix and the gathered light."""
    K = sh.sh_count(degree)
    return glossy.ray_cost(degree) + RAY_COST_PER_COLUMN * columns(K)


COMBINE_ROWS = 4096  # rows combined at once


def rgb_count(K: int) -> int:
    """Floats per row of a bounced glossy bake's matrices."""
    return 3 * K * K


def pack_rgb(M: np.ndarray) -> np.ndarray:
    """(V, K, K, 3) → (V, 3K²), index ``(i·K + j)·3 + c``."""
    return np.ascontiguousarray(M.reshape(M.shape[0], -1))


def unpack_rgb(packed: np.ndarray, K: int, dtype=np.float32) -> np.ndarray:
    """(V, 3K²) → (V, K, K, 3)."""
    return np.asarray(packed, dtype).reshape(-1, K, K, 3)


def apply(M: np.ndarray, light: np.ndarray) -> np.ndarray:
    """``M_c · L_c`` per channel for matrices (V, K, K, 3) and one light (K, 3) → (V, K, 3): one
    (V·K, 3K) × (3K, 3) product with the light spread over the channels' columns (3× faster than
    an einsum here: bench_glossy [4])."""
    V, K = M.shape[:2]
    spread = np.zeros((K, 3, 3), np.result_type(M.dtype, np.float32))
    for c in range(3):
        spread[:, c, c] = light[:, c]
    return (np.ascontiguousarray(M).reshape(V * K, 3 * K) @ spread.reshape(3 * K, 3)).reshape(V, K, 3)


def columns(K: int) -> int:
    """Columns a bounced pass adds to the glossy work's ``[T | M packed]``: ``E_bounce`` then
    ``M_bounce`` (3K + 3K²)."""
    return 3 * K + 3 * K * K


def work(setup: TraceSetup, radiance: np.ndarray):
    """The bounced glossy trace strategy: ``vid → (vid, [T | M packed | E_bounce | M_bounce]
    (C, K + P + 3K + 3K²), blocked, None, rays)``; ``radiance`` (V, K, 3) the rows' ``R``."""
    S = setup.samples
    tables = glossy.Tables.build(S, setup.degree)
    K = tables.Y.shape[1]
    # per sample: the projection's weight Y_i · 2π/S (rows 0…K−1), the cosine's 2/S (row K)
    weights = np.hstack([tables.Y * (2.0 * np.pi / S), tables.local[:, 2:3] * (2.0 / S)]).T.astype(np.float32)
    R = np.ascontiguousarray(np.asarray(radiance, np.float32).reshape(radiance.shape[0], 3 * K))
    inp = setup.inputs

    def trace(vid):
        frames, dirs = tables.rays(setup, vid)
        prim, u, v, _, touching = inp.intersect(setup.ray_rows(vid, None), dirs)
        blocked = (prim >= 0) | touching
        vis = (~blocked).reshape(vid.size, S).astype(np.float64)
        rays, p, bary = receiver_hits(inp, prim, u, v, dirs)
        seen = np.zeros((dirs.shape[0], 3 * K), np.float32)  # R at each ray's hit (0: open or no receiver)
        seen[rays] = np.einsum("hk,hkj->hj", bary.astype(np.float32), R[inp.tris[p]])
        # (C, K+1, 3K); einsum, not matmul: BLAS threads fight the ray workers (bench_glossy [4]: the
        # pass 1.4× slower at degree 3, 1.2× at 4 with matmul; 0.9× at degree 2)
        gathered = np.einsum("ws,csj->cwj", weights, seen.reshape(vid.size, S, 3 * K)).astype(np.float64)
        D = rotation.rotation_matrices(frames, setup.degree)  # the rows' local SH frame → world
        M_b = np.einsum("cij,cjk->cik", D, gathered[:, :K])
        block = np.hstack([tables.direct(vis, frames), gathered[:, K], M_b.reshape(vid.size, -1)])
        return vid, block, int(np.count_nonzero(blocked)), None, dirs.shape[0]

    return trace


def combine(block: np.ndarray, K: int) -> tuple:
    """``(E (V, K, 3), M (V, 3K²) packed RGB, T_direct (V, K), M_direct (V, P) packed)`` float32
    of the work's columns: with and without the bounced light."""
    P = glossy.pair_count(K)
    T, M_d = block[:, :K], block[:, K:K + P]
    E = T[:, :, None] + block[:, K + P:K + P + 3 * K].reshape(-1, K, 3)
    M = np.empty((block.shape[0], rgb_count(K)), np.float32)
    for a in range(0, block.shape[0], COMBINE_ROWS):  # no (V, K, K, 3) float64 temporaries
        rows = slice(a, a + COMBINE_ROWS)
        M[rows] = (glossy.unpack_symmetric(M_d[rows], K, np.float64)[..., None]
                   + block[rows, K + P + 3 * K:].reshape(-1, K, K, 3)).reshape(-1, rgb_count(K))
    return E.astype(np.float32), M, T.astype(np.float32), M_d.astype(np.float32)


def bounce_share(E, M, T_direct, M_direct) -> float:
    """What the bounced light adds to rows under a white sky, relative to what they get in all:
    the larger of the diffuse part's and the reflections' (relative RMS of the first coefficient's
    column, every channel). 0 where nothing bounces onto them."""
    K = E.shape[1]
    M = unpack_rgb(M, K, np.float64)[:, :, 0]  # (R, K, 3): M · (white sky) up to the factor 2√π
    seen = glossy.unpack_symmetric(np.asarray(M_direct), K, np.float64)[:, :, 0]
    shares = []
    for total, direct in ((np.asarray(E, np.float64)[:, 0], np.asarray(T_direct, np.float64)[:, :1]),
                          (M, seen[..., None])):
        scale = float(np.sqrt(np.mean(total ** 2)))
        shares.append(float(np.sqrt(np.mean((total - direct) ** 2))) / scale if scale > 0 else 0.0)
    return max(shares)

