"""Glossy PRT: a transfer matrix per vertex (Sloan, Kautz and Snyder 2002), shadowed.

For a vertex with normal ``n`` and visibility ``V(ω)`` — 0 where a ray is blocked *and* below the
vertex's own horizon (``n·ω ≤ 0``: light from behind a surface never reaches its front) — the
transfer matrix maps the environment's SH coefficients ``L`` (K × 3) to those of the shadowed
incident radiance ``V · L``::

    M_ij = ∫ V(ω) Y_i(ω) Y_j(ω) dω        (K × K, world frame, symmetric, 0 ≤ M ≤ I)

so ``(M L)`` is the SH projection of ``V(ω) L(ω)``. The glossy radiance toward the eye is that
incident radiance integrated against the GGX lobe of that view (:mod:`.view_lobes`: two zonal
lobes between the normal and the reflected view direction; :func:`prt_addon.shading.shade_glossy`)
times the finish's weight by view (:mod:`.layers`).
A vertex that sees its whole hemisphere has ``M = H(n)``, the exact hemisphere matrix
(:func:`unoccluded`); a point that saw the whole sphere would have ``M = I``.

Storage: M is symmetric, so a vertex stores its upper triangle, row-major (``np.triu_indices``):
``P = K(K+1)/2`` floats (degree 2: 45, degree 3: 136, degree 4: 325) — about K/2 times the
diffuse vector's K. The same packing stream (:mod:`.packing`) carries it.

Estimator: one uniform spherical-Fibonacci set of S directions over the local hemisphere (weights
``2π/S``: the matrix's integrand has no cosine to importance-sample; a cosine set's ``1/cos θ``
weights would make it unbounded near the horizon), turned per vertex as the diffuse bake's set
(:mod:`.sampling`). The same rays give the diffuse shadowed transport ``T = (2/S) Σ V cos θ Y``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import rotation, sampling, sh
from .tracing import TraceSetup, trace_rays

RAY_COST_PER_PAIR = 0.005  # a glossy ray's time over a shadowed one is 1 + this × P (bench_glossy [1]:
#                            1.18×, 1.66×, 2.64× at P = 45, 136, 325 — degrees 2, 3, 4)


def ray_cost(degree: int) -> float:
    """Time of a glossy bake's ray over a shadowed bake's: the matrix accumulation grows with P."""
    return 1.0 + RAY_COST_PER_PAIR * pair_count(sh.sh_count(degree))


def pair_count(K: int) -> int:
    return K * (K + 1) // 2


@lru_cache(maxsize=16)
def _triangle(K: int):
    return np.triu_indices(K)


def pack_symmetric(M: np.ndarray) -> np.ndarray:
    """(V, K, K) symmetric → (V, P) upper triangle, row-major."""
    i, j = _triangle(M.shape[1])
    return np.ascontiguousarray(M[:, i, j])


def unpack_symmetric(packed: np.ndarray, K: int, dtype=np.float32) -> np.ndarray:
    """(V, P) → (V, K, K)."""
    i, j = _triangle(K)
    out = np.empty((packed.shape[0], K, K), dtype)
    out[:, i, j] = packed
    out[:, j, i] = packed
    return out


def uniform_fibonacci(S: int) -> np.ndarray:
    """S local directions (S, 3) spread uniformly over the upper hemisphere (weights 2π/S)."""
    i = np.arange(S, dtype=np.float64)
    z = 1.0 - (i + 0.5) / S
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = i * sampling.GOLDEN_ANGLE
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@lru_cache(maxsize=16)
def hemisphere_matrix(L: int) -> np.ndarray:
    """``H_ij = ∫_{z>0} Y_i Y_j dω`` (K, K) exactly: Gauss–Legendre in z on [0, 1] (L+1 nodes
    integrate the degree-2L polynomial in z) × 2L+1 uniform angles (exact for the trig part)."""
    z, wz = np.polynomial.legendre.leggauss(L + 1)
    z, wz = 0.5 * (z + 1.0), 0.5 * wz
    n_phi = 2 * L + 1
    phi = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1.0 - Z * Z)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), Z], axis=-1).reshape(-1, 3)
    Y = sh.eval_sh(dirs, L)
    w = np.repeat(wz, n_phi) * (2.0 * np.pi / n_phi)
    H = (Y * w[:, None]).T @ Y
    H.setflags(write=False)
    return H


def to_world(M_local: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """``D(F) M D(F)ᵀ`` per vertex: local (V, K, K) matrices in their frames (V, 3, 3) → world."""
    D = rotation.rotation_matrices(frames, sh.degree_of_count(M_local.shape[1]))
    DM = np.einsum("vij,vjk->vik", D, M_local)  # two einsums (V·K³ each), no BLAS: see work()
    return np.einsum("vik,vlk->vil", DM, D)


UNOCCLUDED_ROWS = 8192  # rows turned at once (each row alone: the same values; (V, K, K) temporaries bounded)


def unoccluded(normals: np.ndarray, L: int) -> np.ndarray:
    """Packed world transfer (V, P) float64 of vertices that see their whole hemisphere."""
    normals = np.asarray(normals, np.float64)
    H = hemisphere_matrix(L)
    out = np.empty((normals.shape[0], pair_count(H.shape[0])))
    for a in range(0, normals.shape[0], UNOCCLUDED_ROWS):
        n = normals[a:a + UNOCCLUDED_ROWS]
        out[a:a + n.shape[0]] = pack_symmetric(to_world(np.broadcast_to(H, (n.shape[0],) + H.shape),
                                                        sampling.orthonormal_frames(n)))
    return out


@dataclass(frozen=True)
class Tables:
    """What every vertex of a glossy pass shares: the local set (S, 3) and its weighted integrands —
    ``YY`` (S, P) the matrix's, ``Ycos`` (S, K) the diffuse transport's — and ``Y`` (S, K)."""

    local: np.ndarray
    Y: np.ndarray
    YY: np.ndarray
    Ycos: np.ndarray

    @staticmethod
    def build(S: int, L: int) -> Tables:
        local = uniform_fibonacci(S)
        Y = sh.eval_sh(local, L)
        i, j = _triangle(Y.shape[1])
        return Tables(local, Y, Y[:, i] * Y[:, j] * (2.0 * np.pi / S), Y * (local[:, 2:3] * 2.0 / S))

    def rays(self, setup: TraceSetup, vid):
        """``(frames (C, 3, 3), world directions (C·S, 3) float32)`` of the vertices ``vid``."""
        frames = sampling.random_frames(setup.normals[vid], setup.seed, indices=vid)
        local32 = self.local.astype(np.float32)
        return frames, (local32 @ frames.transpose(0, 2, 1).astype(np.float32)).reshape(-1, 3)

    def direct(self, vis: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``[T | M packed]`` (C, K + P) world of the visibility ``vis`` (C, S) float64."""
        # einsum, not `@`: BLAS threads would fight the ray workers (see transport.qmc_work)
        T = rotation.rotate_batch(np.einsum("cs,sk->ck", vis, self.Ycos), frames)
        M = to_world(unpack_symmetric(np.einsum("cs,sp->cp", vis, self.YY), self.Y.shape[1], np.float64), frames)
        return np.hstack([T, pack_symmetric(M)])


def work(setup: TraceSetup):
    """The glossy trace strategy: ``vid → (vid, [T | M packed] (C, K + P), blocked, None, rays)``."""
    tables = Tables.build(setup.samples, setup.degree)

    def trace(vid):
        frames, dirs = tables.rays(setup, vid)
        blocked, _ = trace_rays(setup, vid, None, dirs, 0.0)
        vis = (~blocked).reshape(vid.size, setup.samples).astype(np.float64)
        return vid, tables.direct(vis, frames), int(np.count_nonzero(blocked)), None, dirs.shape[0]

    return trace


def transferred(packed: np.ndarray, light: np.ndarray, block: int = 16384) -> np.ndarray:
    """``M · L`` per vertex straight from the packed triangle (V, P) and a light (≥K, 3) → (V, K, 3)
    float32: one (V, P) × (P, 3K) product with the light spread over the pairs, so no (V, K, K)
    copy is made (the displays keep unpacked matrices and use :func:`apply`, 8× fewer flops)."""
    P = packed.shape[1]
    K = int(round((np.sqrt(8 * P + 1) - 1) / 2))
    L = np.asarray(light, np.float32)[:K]
    i, j = _triangle(K)
    spread = np.zeros((P, K, 3), np.float32)  # entry (i, j) adds M_ij L_j to row i and M_ij L_i to row j
    spread[np.arange(P), i] += L[j]
    off = i != j
    spread[np.flatnonzero(off), j[off]] += L[i[off]]
    spread = spread.reshape(P, 3 * K)
    out = np.empty((packed.shape[0], K, 3), np.float32)
    for a in range(0, packed.shape[0], block):
        out[a:a + block] = (packed[a:a + block] @ spread).reshape(-1, K, 3)
    return out


def apply(M: np.ndarray, light: np.ndarray) -> np.ndarray:
    """``M · L`` for matrices (V, K, K) and one light (K, 3) → (V, K, 3): as one (V·K, K) × (K, 3)
    product (a single BLAS call: 50× faster than a stack of small products at 10k vertices)."""
    V, K, _ = M.shape
    return (M.reshape(V * K, K) @ light).reshape(V, K, 3)
