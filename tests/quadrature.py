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


def fine_hemisphere(n_z=600, n_phi=1200):
    """Midpoint rule in (cos θ, φ) over the upper hemisphere: ``(dirs (N, 3), the weight 2π/N)``."""
    z = (np.arange(n_z) + 0.5) / n_z
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - Z * Z)
    return np.stack([s * np.cos(P), s * np.sin(P), Z], -1).reshape(-1, 3), 2 * np.pi / (n_z * n_phi)


def jittered_hemisphere(n_side: int, rng) -> np.ndarray:
    """``n_side²`` local directions (N, 3) over the upper hemisphere, one jittered per cell of a
    regular grid in (cos θ, φ): equal solid angle each (2π/N)."""
    a, b = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
    z = (a.ravel() + rng.random(a.size)) / n_side
    phi = 2 * np.pi * (b.ravel() + rng.random(a.size)) / n_side
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


SUN = np.array([0.45, -0.3, 0.84]) / np.linalg.norm([0.45, -0.3, 0.84])


def sky(dirs):
    """A smooth analytic environment (no SH): a blue sky fading to a dim warm ground, a broad sun."""
    d = np.asarray(dirs, np.float64)
    sun = 4.0 * np.exp(3.0 * (d @ SUN - 1.0))
    up = 0.5 * (1.0 + np.tanh(3.0 * d[:, 2:3]))
    base = up * [0.35, 0.45, 0.6] + (1.0 - up) * [0.15, 0.1, 0.05]
    return base + sun[:, None] * np.array([1.0, 0.9, 0.7])


def project_sky(fn, L, degree=80):
    """The SH coefficients (K, 3) of an environment function by :func:`exact_sphere_quadrature`."""
    from prt_addon import envmap

    dirs, w = exact_sphere_quadrature(degree)
    return envmap.project_directions(dirs, fn(dirs), w, L)
