"""Exact rotation of real SH coefficients, any degree, float64.

Convention: rotating a function ``f`` by ``R`` gives ``f'(ω) = f(Rᵀ ω)``; its
coefficients are ``c' = D(R) c`` with the block-diagonal ``D`` (one ``(2l+1)²`` block per
band, same basis and ordering as :mod:`.sh`). ``D(R1 R2) = D(R1) D(R2)``.

Method: each band block ``D_l[j, i] = ∫ Y_lj(ω) Y_li(Rᵀ ω) dω`` is an integral of a
spherical polynomial of degree ≤ 2L, so a product quadrature (Gauss–Legendre in cos θ ×
uniform φ) with ``(L+1)(2L+1)`` nodes evaluates it *exactly* (up to round-off). Only
well-conditioned operations are involved — no matrix inversion, no Euler angles — so it
is stable for every rotation, gimbal lock included, and orthogonal to ~1e-15.

A World Mapping node of type POINT with matrix ``R`` shows ``L(R d)``, i.e. the light
rotated by ``Rᵀ``: its coefficients are ``D(Rᵀ) c``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import sh

__all__ = [
    "block_diagonal",
    "orthonormalize",
    "rotate_batch",
    "rotate_coeffs",
    "rotation_matrices",
    "rotation_blocks",
    "sh_rotation",
]


@lru_cache(maxsize=32)
def _quadrature(L: int):
    n_z, n_phi = L + 1, 2 * L + 1
    z, wz = np.polynomial.legendre.leggauss(n_z)
    phi = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1.0 - Z * Z)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), Z], axis=-1).reshape(-1, 3)
    w = np.repeat(wz, n_phi) * (2.0 * np.pi / n_phi)
    Y = sh.eval_sh(dirs, L)
    Y.setflags(write=False)
    return dirs, Y * w[:, None]


def orthonormalize(R, tol: float = 1e-6) -> np.ndarray:
    """Return the nearest proper rotation to ``R`` (polar decomposition).

    Raises ``ValueError`` if ``R`` is not finite, is improper (det < 0: a reflection),
    or is further than ``tol`` from orthogonal — a scaled or sheared matrix is a bug,
    not a rotation to be silently "fixed".
    """
    M = np.asarray(R, dtype=np.float64)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise ValueError("rotation must be a finite 3×3 matrix")
    U, S, Vt = np.linalg.svd(M)
    if np.linalg.det(M) <= 0:
        raise ValueError("rotation matrix is improper (a reflection, det < 0)")
    if np.abs(S - 1.0).max() > tol:
        raise ValueError(f"matrix is not a rotation (singular values {np.round(S, 6)})")
    return U @ Vt


def _blocks_from_eval(Y_rot: np.ndarray, Yw: np.ndarray, L: int) -> list:
    """Band blocks ``Yw_lᵀ · Y_rot_l`` (…, 2l+1, 2l+1) for stacked evaluations."""
    blocks = []
    for l in range(L + 1):
        a, b = l * l, (l + 1) ** 2
        blocks.append(np.einsum("qj,...qi->...ji", Yw[:, a:b], Y_rot[..., a:b]))
    return blocks


def rotation_blocks(R, L: int) -> list:
    """Per-band matrices ``[D_0, D_1, …, D_L]`` of the rotation ``R`` (see module doc)."""
    R = orthonormalize(R)
    dirs, Yw = _quadrature(L)
    return _blocks_from_eval(sh.eval_sh(dirs @ R, L), Yw, L)  # rows of dirs@R are Rᵀω


def block_diagonal(blocks: list) -> np.ndarray:
    K = sum(b.shape[-1] for b in blocks)
    D = np.zeros((K, K))
    for l, b in enumerate(blocks):
        D[l * l:(l + 1) ** 2, l * l:(l + 1) ** 2] = b
    return D


def sh_rotation(R, L: int) -> np.ndarray:
    """The full ``(K, K)`` block-diagonal rotation matrix ``D(R)`` for degree ``L``."""
    return block_diagonal(rotation_blocks(R, L))


def rotate_coeffs(coeffs, R) -> np.ndarray:
    """Coefficients ``(K, …)`` of the function rotated by ``R``: ``D(R) @ coeffs``."""
    c = np.asarray(coeffs, dtype=np.float64)
    L = sh.degree_of_count(c.shape[0])
    out = np.empty_like(c)
    for l, b in enumerate(rotation_blocks(R, L)):
        out[l * l:(l + 1) ** 2] = np.tensordot(b, c[l * l:(l + 1) ** 2], axes=1)
    return out


def rotate_batch(coeffs, Rs) -> np.ndarray:
    """Rotate many coefficient vectors, each by its own rotation.

    ``coeffs`` (V, K) and ``Rs`` (V, 3, 3) proper rotations (not re-checked: callers build
    them orthonormal) → (V, K) with row v equal to ``D(Rs[v]) @ coeffs[v]``. Computed as a
    re-projection through the exact quadrature: evaluate each rotated function at the
    nodes, project back — ``O(V·Q·K)`` with ``Q = (L+1)(2L+1)`` nodes.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    V, K = c.shape
    L = sh.degree_of_count(K)
    dirs, Yw = _quadrature(L)
    # Node ω_q seen from frame v: Rᵥᵀ ω_q, i.e. (ω_q)ᵀ Rᵥ as a row.
    local = np.einsum("qa,vab->vqb", dirs, np.asarray(Rs, dtype=np.float64))
    Y = sh.eval_sh(local.reshape(-1, 3), L).reshape(V, dirs.shape[0], K)
    values = np.einsum("vqk,vk->vq", Y, c)  # f_v(Rᵥᵀ ω_q)
    return values @ Yw  # Σ_q w_q f(Rᵀω_q) Y_j(ω_q)


def rotation_matrices(Rs, L: int) -> np.ndarray:
    """The full ``D(Rᵥ)`` (V, K, K) of many rotations ``Rs`` (V, 3, 3), by the same exact
    quadrature as :func:`rotate_batch`: ``D[j, k] = Σ_q w_q Y_j(ω_q) Y_k(Rᵀ ω_q)``."""
    dirs, Yw = _quadrature(L)
    Rs = np.asarray(Rs, dtype=np.float64)
    local = np.einsum("qa,vab->vqb", dirs, Rs)
    Y = sh.eval_sh(local.reshape(-1, 3), L).reshape(Rs.shape[0], dirs.shape[0], -1)
    return np.einsum("qj,vqk->vjk", Yw, Y)
