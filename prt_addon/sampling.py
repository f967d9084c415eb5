"""Direction sampling for the transport integrals.

The default estimator (``cosine_fibonacci``): S points of a spherical-Fibonacci spiral on
the unit disk, lifted to the hemisphere (Malley's method), so directions are distributed
with pdf ``p(ω) = cos θ / π`` about the local +Z (the normal). Then

    (1/π) ∫_Ω f(ω) max(cos θ, 0) dω  ≈  (1/S) Σ_s f(ω_s)          (every weight = 1/S)

The set is stratified (low discrepancy), identical for every vertex in the local frame and
decorrelated across vertices by rotating each vertex's frame by its own random angle about
the normal (:func:`random_frames`). Deterministic for a given seed.

Baselines for the accuracy study only (not used by bakes):
``uniform_iid``: i.i.d. uniform sphere, weights ``4π cos⁺θ / (π S)``;
``jittered_grid``: the GAMES202 assignment's √S×√S jittered grid over (θ, φ)-space of the
sphere, pdf-uniform in (cos θ, φ), weights ``4π cos⁺θ / (π S)``.
"""

from __future__ import annotations

import math

import numpy as np

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def cosine_fibonacci(S: int) -> np.ndarray:
    """S cosine-distributed local directions (S, 3) float64; weights are all 1/S."""
    if S < 1:
        raise ValueError("samples must be >= 1")
    i = np.arange(S, dtype=np.float64)
    r = np.sqrt((i + 0.5) / S)
    phi = i * GOLDEN_ANGLE
    z = np.sqrt(np.clip(1.0 - r * r, 0.0, None))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def uniform_iid(S: int, rng: np.random.Generator):
    """Baseline: i.i.d. uniform sphere directions and their cosine-estimator weights."""
    d = rng.normal(size=(S, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d, 4.0 * np.clip(d[:, 2], 0.0, None) / S


def jittered_grid(S: int, rng: np.random.Generator):
    """Baseline: GAMES202's √S×√S jittered grid on the sphere (uniform in cos θ and φ)."""
    n = max(1, int(round(math.sqrt(S))))
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    u = (a.ravel() + rng.random(n * n)) / n
    v = (b.ravel() + rng.random(n * n)) / n
    z = 1.0 - 2.0 * u
    s = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = 2.0 * np.pi * v
    d = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    return d, 4.0 * np.clip(z, 0.0, None) / (n * n)


def orthonormal_frames(normals: np.ndarray) -> np.ndarray:
    """Right-handed frames (V, 3, 3) with columns (t, b, n) — Duff et al.'s branchless basis."""
    n = np.asarray(normals, dtype=np.float64)
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    bt = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return np.stack([t, bt, n], axis=2)


def random_frames(normals: np.ndarray, seed: int, first_index: int = 0, indices=None) -> np.ndarray:
    """Frames (V, 3, 3) about ``normals``, each rotated by a random angle about its normal.

    The angle of vertex ``i`` depends only on ``(seed, i)`` — ``i`` from ``indices`` if given,
    else ``first_index + row`` — so chunked, subset and full bakes agree exactly.
    """
    F = orthonormal_frames(normals)
    if indices is None:
        idx = np.arange(first_index, first_index + F.shape[0], dtype=np.uint64)
    else:
        idx = np.asarray(indices).astype(np.uint64)
    angle = hash_uniform(idx, seed) * (2.0 * np.pi)
    c, s = np.cos(angle), np.sin(angle)
    t, b = F[:, :, 0].copy(), F[:, :, 1].copy()
    F[:, :, 0] = c[:, None] * t + s[:, None] * b
    F[:, :, 1] = -s[:, None] * t + c[:, None] * b
    return F


def hash_uniform(idx: np.ndarray, seed: int) -> np.ndarray:
    """A counter-based uniform [0, 1) per index (SplitMix64), independent of chunking."""
    with np.errstate(over="ignore"):
        x = idx + np.uint64((seed * 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    return (x >> np.uint64(11)).astype(np.float64) / float(1 << 53)
