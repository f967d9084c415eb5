"""CPU reference of the PRT shading; the GLSL and the node group compute the same thing.

``shade(T, light)``: mono transport (V, K) → ``albedo · Σ_k L_k T_k``; RGB transport
(V, K, 3) → ``Σ_k L_k T_k`` per channel (albedo is already inside). ``light`` is (K, 3)
linear RGB radiance coefficients (:mod:`.envmap`). Output (V, 3) float64, times ``exposure``.

``shade_glossy(M, light, normals, view_dirs, roughness)``: the white GGX lobe's radiance toward
the eye from the incident radiance ``M·L`` (:mod:`.glossy`, :mod:`.view_lobes`);
``glossy_radiance(incident, normals, view_dirs, finishes, slots, diffuse)``: what the displays
show — per material slot's :class:`.layers.Finish`, ``D(n·v) · diffuse + W(n·v) · lobe``.
"""

from __future__ import annotations

import numpy as np

from . import layers, sh, view_lobes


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


def shade_glossy(M, light, normals, view_dirs, roughness, exposure: float = 1.0) -> np.ndarray:
    """The white lobe's radiance (V, 3) float64 toward the eye. ``M`` (V, K, K) transfer matrices
    (rows: transferred-radiance coefficients, columns: light coefficients, world frame); ``light``
    (≥K, 3); ``normals``, ``view_dirs`` (V, 3); ``roughness`` one value or (V,) (GGX)."""
    M = np.asarray(M, np.float64)
    K = M.shape[1]
    light = np.asarray(light, np.float64)
    if light.shape[0] < K:
        raise ValueError(f"light has {light.shape[0]} coefficients, the transfer needs {K}")
    return lobe_radiance(np.einsum("vij,jc->vic", M, light[:K]), normals, view_dirs, roughness) * exposure


def lobe_radiance(incident, normals, view_dirs, roughness) -> np.ndarray:
    """The white GGX lobe's radiance (V, 3) of incident-radiance coefficients ``M·L`` (V, K, 3)
    through :func:`prt_addon.view_lobes.fit` of each vertex's ``roughness`` (one value or (V,))."""
    incident = np.asarray(incident, np.float64)
    V, K = incident.shape[:2]
    L = sh.degree_of_count(K)
    rough = np.broadcast_to(np.asarray(roughness, np.float64), (V,))
    out = np.empty((V, 3))
    for value in np.unique(rough):
        rows = rough == value
        out[rows] = view_lobes.radiance(incident[rows], np.asarray(normals)[rows],
                                        np.asarray(view_dirs)[rows], view_lobes.fit(value, L))
    return out


def glossy_parts(incident, normals, view_dirs, finishes, slots=None) -> tuple:
    """``(D(x) (V,), W(x) · lobe radiance (V, 3))``: the diffuse layer and the glossy part of each
    vertex (or pixel) of material slot ``slots`` (V,) (None: all slot 0) with
    :class:`prt_addon.layers.Finish` ``finishes[slot]``, ``x = n·v``."""
    incident = np.asarray(incident, np.float64)
    V = incident.shape[0]
    n = np.asarray(normals, np.float64)
    v = sh.normalize_dirs(view_dirs)
    x = np.einsum("vi,vi->v", n, v)
    slots = np.zeros(V, int) if slots is None else np.asarray(slots, int)
    layer, glossy = np.ones(V), np.zeros((V, 3))
    for slot in np.unique(slots):
        rows = slots == slot
        finish = finishes[slot]
        W, D = layers.polynomials(finish)
        glossy[rows] = layers.evaluate(W, x[rows]) * lobe_radiance(incident[rows], n[rows], v[rows], finish.roughness)
        layer[rows] = layers.evaluate(D, x[rows])
    return layer, glossy


def glossy_radiance(incident, normals, view_dirs, finishes, slots=None, diffuse=None) -> np.ndarray:
    """What a glossy display shows (V, 3): ``D(x) · diffuse + W(x) · lobe radiance``
    (:func:`glossy_parts`), ``diffuse`` (V, 3) the stored diffuse part (diffuse weight · albedo ·
    T·L; None: 0) — what the viewport shader and the node group compute per pixel."""
    layer, glossy = glossy_parts(incident, normals, view_dirs, finishes, slots)
    if diffuse is None:
        return glossy
    return glossy + layer[:, None] * np.asarray(diffuse, np.float64)
