"""GGX lobes as the view sees them: zonal lobes on axes between the normal and the reflection.

Convention: ``n`` the shading normal, ``v`` the unit direction from the surface to the eye,
``x = n·v`` (clamped to [0, 1]), ``θ = arccos x``, ``r = 2xn − v`` the reflected view direction.
The **axis** of fraction ``f`` is the unit vector at angle ``fθ`` from ``n`` toward ``r`` in the
plane of ``n`` and ``r``: ``a(f) = normalize(sin((1−f)θ) n + sin(fθ) r)`` (``n`` when ``θ = 0``).

The lobe is Blender's GGX (``α = roughness²``, Principled and Glossy BSDF): single-scattering BRDF ×
cosine with height-correlated Smith masking and no Fresnel, divided by its directional albedo
(Cycles' multiscatter GGX keeps that energy; :func:`reflectance`). For incident-radiance SH
coefficients ``c`` (the bake's ``M·L``) the glossy radiance toward the eye is

    ``Σ_j Σ_l w_jl(x) Σ_m c_lm Y_lm(a(f_j))``,   j = 0 … :func:`axis_count` − 1,

zonal lobes whose per-band weights ``w_jl`` are polynomials in ``x`` (:data:`TERMS`
coefficients, power basis): two axes up to degree 3 (what the per-pixel node group evaluates),
three beyond (the mean residual over views 5–8% → 1–3% at degrees 6–8). The weights are, per
band, the least-squares fit of the lobe's own SH projection ``F_lm(x)`` (local frame, no
rotational symmetry assumed) by zonal harmonics about the axes; the axes' fractions are the
set of tenths with the smallest squared fit residual weighted by ``x`` (the share of a screen
a view covers); then scaled per ``x`` so that an open vertex under a constant sky reflects the
sky exactly (white furnace). A GGX lobe leans toward the normal and stretches as the view tilts
and the roughness grows — a single lobe about ``r`` cannot (it was 24.8% off Cycles at roughness
0.9), two or three axes follow it (:func:`fit` reports the residual). Since the lobe's
projection is fitted, not a symmetric lobe about ``r``, nothing of it reaches below the horizon
and no horizon share is divided out. The matrices stay light- and view-independent: all of this
is shading.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import lobes, sh

TERMS = 6  # weights are quintics in x = n·v
_FIT_NODES = 17  # Chebyshev nodes in x on [0, 1]
_RIDGE = 1e-4  # keeps the axes' weights bounded where the axes meet (x → 1)
_GRID_Z, _GRID_PHI = 160, 320  # the projection's quadrature over the upper hemisphere


def axis_count(L: int) -> int:
    """Lobe axes at degree L: 2 up to degree 3 (the per-pixel node group's), 3 beyond."""
    return 2 if L <= 3 else 3


@dataclass(frozen=True)
class ViewLobe:
    """A fitted view lobe: axis fractions ``fractions`` (A,), weight polynomials ``weights``
    (A, L+1, TERMS) in x = n·v (A = :func:`axis_count`), and the fit's worst relative residual
    ``residual``."""

    roughness: float
    degree: int
    fractions: np.ndarray
    weights: np.ndarray
    residual: float

    def band_weights(self, x) -> np.ndarray:
        """``w_jl(x)`` (N, A, L+1) at ``x`` (N,), clamped to [0, 1]."""
        x = np.clip(np.atleast_1d(np.asarray(x, np.float64)), 0.0, 1.0)
        powers = x[:, None] ** np.arange(TERMS)[None]
        return np.einsum("nt,jlt->njl", powers, self.weights)


def ggx_reflectance(local_dirs, local_view, alpha: float) -> np.ndarray:
    """GGX single scattering × cosine, ``D G2 / (4 n·v)``, for unit directions in the local frame
    (n = +Z); 0 below the horizon. Height-correlated Smith ``G2``, no Fresnel."""
    d = np.asarray(local_dirs, np.float64)
    v = np.asarray(local_view, np.float64)
    mu_l, mu_v = d[:, 2], max(float(v[2]), 1e-6)
    h = d + v
    h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-12)
    a2 = alpha * alpha
    D = a2 / (math.pi * (h[:, 2] ** 2 * (a2 - 1.0) + 1.0) ** 2)

    def smith_lambda(mu):
        mu = np.clip(mu, 1e-6, 1.0)
        return 0.5 * (np.sqrt(1.0 + a2 * (1.0 - mu * mu) / (mu * mu)) - 1.0)

    G2 = 1.0 / (1.0 + smith_lambda(mu_v) + smith_lambda(mu_l))
    return np.where(mu_l > 0.0, D * G2 / (4.0 * mu_v), 0.0)


@lru_cache(maxsize=4)
def _hemisphere_grid():
    z, wz = np.polynomial.legendre.leggauss(_GRID_Z)
    z, wz = 0.5 * (z + 1.0), 0.5 * wz
    phi = (np.arange(_GRID_PHI) + 0.5) * (2.0 * math.pi / _GRID_PHI)
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1.0 - Z * Z)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), Z], axis=-1).reshape(-1, 3)
    return dirs, np.repeat(wz, _GRID_PHI) * (2.0 * math.pi / _GRID_PHI)


def local_view(x: float) -> np.ndarray:
    """The eye direction at ``n·v = x`` in the local frame: its reflection lies in the +X half."""
    return np.array([-math.sqrt(max(1.0 - x * x, 0.0)), 0.0, x])


def _alpha(roughness: float) -> float:
    return max(float(roughness), lobes.MIN_ROUGHNESS) ** 2


@lru_cache(maxsize=32)
def lobe_on_grid(x: float, alpha: float) -> np.ndarray:
    """:func:`ggx_reflectance` at ``n·v = x`` times the weights of the hemisphere grid
    (:func:`_hemisphere_grid`): the one quadrature of the lobe the fit, its normalisation and the
    layers' albedos (:mod:`.layers`) share — computed once per node and roughness."""
    grid, w = _hemisphere_grid()
    return ggx_reflectance(grid, local_view(x), alpha) * w


def reflectance(local_dirs, x: float, roughness: float) -> np.ndarray:
    """The normalised lobe at ``n·v = x``: :func:`ggx_reflectance` over its directional albedo
    (∫ = 1 over the hemisphere) — what the fit approximates and brute-force references integrate."""
    alpha = _alpha(roughness)
    return ggx_reflectance(local_dirs, local_view(x), alpha) / float(np.sum(lobe_on_grid(float(x), alpha)))


def local_frame(normal, view) -> np.ndarray:
    """Rows ``(e_x, e_y, n)`` of the local frame of :func:`local_view` for a unit ``normal`` and eye
    direction ``view``: world → local is ``dirs @ frame.T``, local → world ``local @ frame``."""
    n = np.asarray(normal, np.float64)
    v = np.asarray(view, np.float64) / np.linalg.norm(view)
    tangent = v - (n @ v) * n
    if np.linalg.norm(tangent) < 1e-9:  # the eye on the normal: any tangent will do
        tangent = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e_x = -tangent / np.linalg.norm(tangent)
    return np.stack([e_x, np.cross(n, e_x), n])


def world_reflectance(dirs, normal, view, roughness: float) -> np.ndarray:
    """:func:`reflectance` for world directions ``dirs`` (N, 3) at a surface point of unit
    ``normal`` seen from direction ``view`` (brute-force references: no SH, no fit)."""
    n = np.asarray(normal, np.float64)
    x = float(n @ (np.asarray(view, np.float64) / np.linalg.norm(view)))
    return reflectance(np.asarray(dirs, np.float64) @ local_frame(n, view).T, x, roughness)


@lru_cache(maxsize=2)
def _grid_sh(L: int) -> np.ndarray:
    return sh.eval_sh(_hemisphere_grid()[0], L)


def _projection(x: float, roughness: float, L: int) -> np.ndarray:
    """The normalised lobe's SH coefficients (K,) in the local frame at ``n·v = x``."""
    weighted = lobe_on_grid(float(x), _alpha(roughness))
    return (weighted / np.sum(weighted)) @ _grid_sh(L)


def axis_local(fraction: float, x: float) -> np.ndarray:
    theta = math.acos(min(max(x, 0.0), 1.0))
    return np.array([math.sin(fraction * theta), 0.0, math.cos(fraction * theta)])


TENTHS = np.round(np.arange(11) / 10.0, 1)  # the axes' candidate fractions


@lru_cache(maxsize=256)
def _tenths_sh(x: float, L: int) -> np.ndarray:
    """Y (11, K) at the axes of every candidate fraction at ``n·v = x``."""
    return sh.eval_sh(np.array([axis_local(f, x) for f in TENTHS]), L)


def _axes_sh(fractions, x: float, L: int) -> np.ndarray:
    """Y (A, K) at the axes of ``fractions`` (tenths) at ``n·v = x``."""
    return _tenths_sh(float(x), L)[np.rint(np.asarray(fractions) * 10).astype(int)]


def _solve(F: np.ndarray, fractions, x: float, L: int):
    """Per band, the ridge least-squares weights (A, L+1) of zonal harmonics about the axes
    fitting ``F``, and the relative residual."""
    Y = _axes_sh(fractions, x, L)
    weights = np.zeros((len(fractions), L + 1))
    miss = 0.0
    for l in range(L + 1):
        band = slice(l * l, (l + 1) ** 2)
        A = Y[:, band].T  # (2l+1, axes): Σ_m c_lm Y_lm(a) is the zonal harmonic's response
        ridge = _RIDGE * (2 * l + 1) / (4 * math.pi) * np.eye(A.shape[1])  # Σ_m Y_lm² = (2l+1)/4π
        weights[:, l] = np.linalg.solve(A.T @ A + ridge, A.T @ F[band])
        miss += float(np.sum((A @ weights[:, l] - F[band]) ** 2))
    return weights, math.sqrt(miss / float(F @ F))


@lru_cache(maxsize=16)
def _hemisphere_zonal(L: int) -> np.ndarray:
    """``h_l = ∫_{z>0} Y_l0 dω``: an open vertex's incident radiance under a unit sky, degree L."""
    from .glossy import hemisphere_matrix

    y00 = sh.eval_sh(np.array([[0.0, 0.0, 1.0]]), 0)[0, 0]
    return hemisphere_matrix(L)[[l * (l + 1) for l in range(L + 1)], 0] / y00


def _furnace(weights, fractions, x: float, L: int) -> float:
    """The lobe's radiance for an open vertex under a unit sky (the SH hemisphere of degree L):
    the weights are divided by it, so that a white furnace reflects the sky exactly."""
    h = _hemisphere_zonal(L)
    Y = _axes_sh(fractions, x, L)[:, [l * (l + 1) for l in range(L + 1)]]
    return float(np.sum(weights * Y * h[None]))


def fit_nodes() -> np.ndarray:
    """The Chebyshev nodes in x = n·v on [0, 1] every polynomial in x is fitted on."""
    return 0.5 + 0.5 * np.cos(math.pi * (np.arange(_FIT_NODES) + 0.5) / _FIT_NODES)


@lru_cache(maxsize=128)
def _fit(roughness: float, L: int) -> ViewLobe:
    xs = fit_nodes()
    F = [_projection(x, roughness, L) for x in xs]
    sets = list(itertools.combinations(TENTHS, axis_count(L)))
    # each set's squared residual weighted by x = n·v: a surface seen at x covers a share of the
    # screen ∝ x (grazing views barely show; a worst case over x chose for them)
    misfit = [sum(x * _solve(f, axes_set, x, L)[1] ** 2 for f, x in zip(F, xs)) for axes_set in sets]
    fractions = np.array(sets[int(np.argmin(misfit))])
    at_nodes = np.stack([_solve(f, fractions, x, L)[0] for f, x in zip(F, xs)])  # (X, A, L+1)
    at_nodes /= np.array([_furnace(w, fractions, x, L) for w, x in zip(at_nodes, xs)])[:, None, None]
    weights = np.polynomial.polynomial.polyfit(xs, at_nodes.reshape(len(xs), -1), TERMS - 1)
    weights = weights.T.reshape(len(fractions), L + 1, TERMS)
    lobe = ViewLobe(roughness, L, fractions, weights, 0.0)
    return ViewLobe(roughness, L, fractions, weights, _polynomial_residual(lobe, roughness, L))


def _polynomial_residual(lobe: ViewLobe, roughness: float, L: int) -> float:
    """The worst relative residual of the fitted polynomials' lobe against the projection, on a
    grid of x the fit did not use."""
    worst = 0.0
    for x in np.linspace(0.02, 0.98, 9):
        F = _projection(x, roughness, L)
        Y = _axes_sh(lobe.fractions, x, L)
        G = np.einsum("jk,jk->k", Y, np.repeat(lobe.band_weights(x)[0], 2 * np.arange(L + 1) + 1, axis=1))
        worst = max(worst, math.sqrt(float((G - F) @ (G - F)) / float(F @ F)))
    return worst


def fit(roughness: float, L: int) -> ViewLobe:
    """The view lobe of a GGX ``roughness`` for a degree-L bake, after :func:`prt_addon.lobes.clamp`."""
    used = lobes.clamp(float(roughness), L)[0]
    return _fit(round(max(used, lobes.MIN_ROUGHNESS), 6), L)


def axes(normals, view_dirs, fractions) -> np.ndarray:
    """World axes (N, A, 3) of unit ``normals`` and eye directions ``view_dirs`` (N, 3)."""
    n = np.asarray(normals, np.float64)
    v = sh.normalize_dirs(view_dirs)
    x = np.clip(np.einsum("vi,vi->v", n, v), 0.0, 1.0)
    r = 2.0 * x[:, None] * n - v
    theta = np.arccos(x)
    out = (np.sin(np.outer(theta, 1.0 - np.asarray(fractions)))[:, :, None] * n[:, None]
           + np.sin(np.outer(theta, fractions))[:, :, None] * r[:, None])
    flat = theta < 1e-6
    out[flat] = n[flat][:, None]
    return out / np.linalg.norm(out, axis=2, keepdims=True)


def radiance(incident, normals, view_dirs, lobe: ViewLobe) -> np.ndarray:
    """Glossy radiance (N, 3) of incident coefficients ``incident`` (N, K, 3) through ``lobe``."""
    L = lobe.degree
    x = np.einsum("vi,vi->v", np.asarray(normals, np.float64), sh.normalize_dirs(view_dirs))
    w = np.repeat(lobe.band_weights(x), 2 * np.arange(L + 1) + 1, axis=2)  # (N, A, K)
    a = axes(normals, view_dirs, lobe.fractions)
    out = np.zeros((a.shape[0], 3))
    for j in range(len(lobe.fractions)):
        out += np.einsum("vk,vkc->vc", sh.eval_sh(a[:, j], L) * w[:, j], incident)
    return out
