"""CPU reference of the PRT shading; the GLSL and the node group compute the same thing.

``shade(T, light)``: mono transport (V, K) → ``albedo · Σ_k L_k T_k``; RGB transport
(V, K, 3) → ``Σ_k L_k T_k`` per channel (albedo is already inside). ``light`` is (K, 3)
linear RGB radiance coefficients (:mod:`.envmap`). Output (V, 3) float64, times ``exposure``.

``shade_glossy(M, light, normals, view_dirs, roughness)``: the glossy radiance toward the eye,
``Σ_lm λ_l (M L)_lm Y_lm(r)`` with ``r = 2(n·v)n − v`` (:mod:`.glossy`, :mod:`.lobes`).
"""

from __future__ import annotations

import numpy as np

from . import lobes, sh


def shade(T, light, albedo=None, exposure: float = 1.0, dtype=np.float64) -> np.ndarray:
    """See the module doc; ``dtype``: the arithmetic's (float32 where a display writes it)."""
    T = np.asarray(T, dtype=dtype)
    light = np.asarray(light, dtype=dtype)
    K = T.shape[1]
    if light.shape[0] < K:
        raise ValueError(f"light has {light.shape[0]} coefficients, transport needs {K}")
    light = light[:K]
    if T.ndim == 2:
        out = T @ light
        if albedo is not None:
            out = out * np.broadcast_to(np.asarray(albedo, np.float64), out.shape)
    elif T.ndim == 3:
        out = np.einsum("vkc,kc->vc", T, light)
    else:
        raise ValueError(f"transport must be (V, K) or (V, K, 3), got {T.shape}")
    return out * exposure


def reflect(normals, view_dirs) -> np.ndarray:
    """Reflected view directions ``r = 2(n·v)n − v`` (V, 3); ``v`` points from the surface to the eye."""
    n = np.asarray(normals, np.float64)
    v = sh.normalize_dirs(view_dirs)
    return 2.0 * np.einsum("vi,vi->v", n, v)[:, None] * n - v


def shade_glossy(M, light, normals, view_dirs, roughness, exposure: float = 1.0) -> np.ndarray:
    """Glossy radiance (V, 3) float64 toward the eye. ``M`` (V, K, K) transfer matrices (rows:
    transferred-radiance coefficients, columns: light coefficients, world frame); ``light``
    (≥K, 3); ``normals``, ``view_dirs`` (V, 3); ``roughness`` one value or (V,) (GGX, clamped to
    what degree L carries: :func:`prt_addon.lobes.clamp`)."""
    M = np.asarray(M, np.float64)
    K = M.shape[1]
    light = np.asarray(light, np.float64)
    if light.shape[0] < K:
        raise ValueError(f"light has {light.shape[0]} coefficients, the transfer needs {K}")
    return glossy_radiance(np.einsum("vij,jc->vic", M, light[:K]), normals, view_dirs, roughness) * exposure


def glossy_radiance(incident, normals, view_dirs, roughness) -> np.ndarray:
    """The glossy radiance (V, 3) of incident-radiance coefficients ``M·L`` (V, K, 3): the lobe's
    factors at the reflected view direction, ``Σ_k λ_l(k) (M·L)_k Y_k(r) / E(n·v)`` with the
    lobe's share above the horizon ``E`` (:func:`prt_addon.lobes.horizon`) — what the viewport
    shader and the node group compute per pixel from the interpolated ``M·L``."""
    incident = np.asarray(incident, np.float64)
    V, K = incident.shape[:2]
    L = sh.degree_of_count(K)
    n = np.asarray(normals, np.float64)
    v = sh.normalize_dirs(view_dirs)
    Y = sh.eval_sh(reflect(n, v), L)
    facing = np.einsum("vi,vi->v", n, v)
    rough = np.broadcast_to(np.asarray(roughness, np.float64), (V,))
    out = np.empty((V, 3))
    for value in np.unique(rough):
        rows = rough == value
        used = lobes.clamp(value, L)[0]
        out[rows] = (np.einsum("vk,vkc->vc", Y[rows] * lobes.band_factors(value, L), incident[rows])
                     / lobes.horizon(used, facing[rows])[:, None])
    return out
