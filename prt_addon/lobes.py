"""Glossy lobes: the rotationally symmetric reflection lobe of a Principled/Glossy roughness.

Convention: a lobe is a function ``g(t)`` of ``t = ω · r`` (``r`` the reflected view direction),
normalised so that ``∫ g(ω · r) dω = 1`` over the sphere. By Funk–Hecke its effect on SH is one
factor per band, ``∫ g(ω · r) Y_lm(ω) dω = λ_l Y_lm(r)``, ``λ_l = 2π ∫ g(t) P_l(t) dt``, so
``λ_0 = 1`` and the glossy radiance is ``Σ_lm λ_l c_lm Y_lm(r)`` for incident radiance ``c``.

Which lobe: Blender's GGX with ``α = roughness²`` (Principled BSDF, Glossy BSDF), taken at normal
incidence — where ``r = n`` and the BRDF × cosine is exactly symmetric about ``r`` — with Smith
masking and no Fresnel: ``g(θ) ∝ D(cos(θ/2)) · G1(θ) / 4`` for ``θ < π/2``. No Phong exponent is
fitted: the zonal factors are the GGX kernel's own, so at normal incidence the lobe *is* the
GGX lobe (its directional albedo normalised out, as Cycles' multiscatter GGX nearly conserves
energy). Away from normal incidence real GGX lobes stretch and tilt toward the horizon; a
symmetric lobe cannot, which is the approximation of every SH glossy PRT (Sloan et al. 2002).

Horizon: a symmetric lobe about ``r`` reaches below the surface's horizon when the view is not
along the normal (at a grazing view, half of it), and that part sees no light — a real GGX
lobe stays above the surface and (multiscatter) keeps its energy. So the glossy radiance is
divided by the lobe's share above the horizon, ``E(n·v) = ∫_{n·ω>0} g(ω·r) dω`` (1 at normal
incidence, ½ at grazing; :func:`horizon_albedo`). The shaders evaluate it as a quartic in
``n·v`` (:func:`horizon_fit`, within 1e-3 of E), and that quartic is the definition every
reconstruction (CPU, GLSL, node group) shares.

Sharpness limit: a degree-L bake keeps bands ≤ L, so a lobe is *representable* when its first
dropped band is attenuated to :data:`CUT` of the constant (``λ_{L+1} ≤ CUT``). Sharper lobes are
clamped to the sharpest representable roughness (:func:`clamp`): the highlight blurs instead
of ringing.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

CUT = 0.1  # λ_{L+1} at the sharpest lobe a degree-L bake keeps
MIN_ROUGHNESS = 0.02  # below, the GGX kernel is a near-delta no SH degree here can carry
_NODES = 48  # Gauss–Legendre nodes per segment of the lobe quadrature


def _segments(alpha: float) -> np.ndarray:
    """Breakpoints in θ ∈ [0, π/2] that follow the kernel's width (~2α) so no node is wasted."""
    marks = 2.0 * alpha * np.array([0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    return np.unique(np.r_[0.0, marks[marks < 0.5 * np.pi], 0.5 * np.pi])


def ggx_kernel(theta: np.ndarray, alpha: float) -> np.ndarray:
    """Unnormalised GGX BRDF × cosine at normal incidence, for θ from the normal (< π/2)."""
    a2 = alpha * alpha
    cos_h2 = 0.5 * (1.0 + np.cos(theta))  # cos²(θ/2): the half vector's angle to n
    D = a2 / (math.pi * (cos_h2 * (a2 - 1.0) + 1.0) ** 2)
    tan2 = np.tan(np.minimum(theta, 0.5 * np.pi - 1e-9)) ** 2
    G1 = 2.0 / (1.0 + np.sqrt(1.0 + a2 * tan2))
    return D * G1 / 4.0


def _legendre(t: np.ndarray, L: int) -> np.ndarray:
    """P_0 … P_L at ``t`` (L+1, N) by the three-term recurrence."""
    P = np.empty((L + 1, t.size))
    P[0] = 1.0
    if L >= 1:
        P[1] = t
    for l in range(2, L + 1):
        P[l] = ((2 * l - 1) * t * P[l - 1] - (l - 1) * P[l - 2]) / l
    return P


def _nodes(alpha: float):
    """Quadrature nodes θ and weights (dω = 2π sin θ dθ) over the upper hemisphere."""
    x, w = np.polynomial.legendre.leggauss(_NODES)
    edges = _segments(alpha)
    a, b = edges[:-1, None], edges[1:, None]
    theta = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()
    return theta, (0.5 * (b - a) * w).ravel() * 2.0 * math.pi * np.sin(theta)


@lru_cache(maxsize=256)
def _zonal(alpha: float, L: int) -> tuple:
    theta, weight = _nodes(alpha)
    k = ggx_kernel(theta, alpha) * weight
    moments = _legendre(np.cos(theta), L) @ k
    return tuple(moments / moments[0])


def zonal(roughness: float, L: int) -> np.ndarray:
    """The lobe's Funk–Hecke factors ``λ_0 … λ_L`` (``λ_0 = 1``) for a GGX ``roughness``."""
    r = max(float(roughness), MIN_ROUGHNESS)
    return np.array(_zonal(round(r * r, 6), L))


def albedo(roughness: float) -> float:
    """GGX directional albedo at normal incidence (single scattering): what the lobe normalises out."""
    alpha = max(float(roughness), MIN_ROUGHNESS) ** 2
    theta, weight = _nodes(alpha)
    return float(ggx_kernel(theta, alpha) @ weight)


def profile(t: np.ndarray, roughness: float) -> np.ndarray:
    """The normalised lobe ``g(t)`` itself (for brute-force references): ``∫ g(ω·r) dω = 1``."""
    alpha = max(float(roughness), MIN_ROUGHNESS) ** 2
    t = np.asarray(t, dtype=np.float64)
    theta = np.arccos(np.clip(t, -1.0, 1.0))
    return np.where(t > 0.0, ggx_kernel(theta, alpha), 0.0) / albedo(roughness)


def horizon_albedo(roughness: float, x) -> np.ndarray:
    """``E(x) = ∫_{n·ω>0} g(ω·r) dω`` for ``x = n·v = n·r`` in [0, 1]: for each cone at angle θ about
    ``r`` the share of its circle above the horizon is ``arccos(−x cos θ / (√(1−x²) sin θ)) / π``."""
    x = np.clip(np.atleast_1d(np.asarray(x, np.float64)), 0.0, 1.0)
    alpha = max(float(roughness), MIN_ROUGHNESS) ** 2
    theta, weight = _nodes(alpha)
    k = ggx_kernel(theta, alpha) * weight / albedo(roughness)
    s = np.sqrt(1.0 - x * x)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = -x[:, None] * np.cos(theta)[None] / (s * np.sin(theta)[None])
    share = np.where(s > 0, np.arccos(np.clip(np.nan_to_num(c, nan=-1.0), -1.0, 1.0)) / np.pi, 1.0)
    return share @ k


HORIZON_TERMS = 5  # quartic in n·v


@lru_cache(maxsize=256)
def _horizon_fit(alpha: float) -> tuple:
    x = 0.5 + 0.5 * np.cos(np.pi * (np.arange(33) + 0.5) / 33)  # Chebyshev nodes on [0, 1]
    E = horizon_albedo(math.sqrt(alpha), x)
    return tuple(np.polynomial.polynomial.polyfit(x, E, HORIZON_TERMS - 1))


def horizon_fit(roughness: float) -> np.ndarray:
    """Coefficients ``h_0 … h_4`` of ``E(x) ≈ Σ h_i x^i`` (power basis), after :func:`clamp`'s floor."""
    r = max(float(roughness), MIN_ROUGHNESS)
    return np.array(_horizon_fit(round(r * r, 6)))


def horizon(roughness: float, x) -> np.ndarray:
    """The horizon share the reconstructions divide by: :func:`horizon_fit` at ``x = n·v`` (clamped to [0, 1])."""
    return np.polynomial.polynomial.polyval(np.clip(x, 0.0, 1.0), horizon_fit(roughness))


def representable(roughness: float, L: int) -> bool:
    return zonal(roughness, L + 1)[L + 1] <= CUT


@lru_cache(maxsize=64)
def min_roughness(L: int) -> float:
    """The sharpest roughness a degree-L bake represents (bisection on :func:`representable`)."""
    lo, hi = MIN_ROUGHNESS, 1.0
    if representable(lo, L):
        return lo
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if representable(mid, L) else (mid, hi)
    return hi


def degree_needed(roughness: float, max_degree: int = 60) -> int:
    """The smallest degree that represents ``roughness`` (capped at ``max_degree``)."""
    for L in range(max_degree + 1):
        if representable(roughness, L):
            return L
    return max_degree


def clamp(roughness: float, L: int) -> tuple:
    """``(roughness used, warning or None)`` for a degree-L bake."""
    floor = min_roughness(L)
    if roughness >= floor:
        return float(roughness), None
    need = degree_needed(roughness)
    return floor, (f"roughness {roughness:.2f} needs degree ≥ {need}; shown at degree {L} as roughness "
                   f"{floor:.2f} (a softer highlight)")


def band_factors(roughness: float, L: int) -> np.ndarray:
    """``λ_l`` expanded to the K = (L+1)² coefficients (index k = l(l+1)+m), after :func:`clamp`."""
    lam = zonal(clamp(roughness, L)[0], L)
    return np.repeat(lam, 2 * np.arange(L + 1) + 1)
