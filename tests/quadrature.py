"""Sphere quadrature that is exact for polynomials of a given degree (test helper)."""

import numpy as np


def exact_sphere_quadrature(degree: int):
    """Gauss–Legendre in cos θ × uniform φ: exact for spherical polynomials of ``degree``.

    Returns ``(dirs (N,3), weights (N,))`` with ``Σ weights = 4π``.
    """
    n_z = degree // 2 + 1
    n_phi = degree + 1
    z, wz = np.polynomial.legendre.leggauss(n_z)
    phi = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1.0 - Z * Z)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), Z], axis=-1).reshape(-1, 3)
    weights = np.repeat(wz, n_phi) * (2.0 * np.pi / n_phi)
    return dirs, weights


def random_dirs(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)
