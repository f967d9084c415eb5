"""GGX at normal incidence: the kernel, its zonal (Funk–Hecke) factors and what a degree can show.

Convention: at normal incidence (``v = n = r``) Blender's GGX (``α = roughness²``, Principled and
Glossy BSDF) BRDF × cosine is a function ``g(t)`` of ``t = ω · r`` alone, normalised so that
``∫ g dω = 1``; by Funk–Hecke its effect on SH is one factor per band, ``λ_l = 2π ∫ g(t) P_l(t) dt``
(``λ_0 = 1``). The shading's lobe at other views is :mod:`.view_lobes`' (it leans toward the
normal and stretches); these factors measure a roughness's *sharpness* against a degree:

* a degree-L bake shows a lobe's highlight whole when its first dropped band is attenuated to
  :data:`CUT` (``λ_{L+1} ≤ CUT``, :func:`representable`, :func:`min_roughness`); a sharper
  material is shown band-limited — its bands ≤ L exactly, the bake's log says so (:func:`clamp`);
* below :func:`resolved_roughness` (``λ_L ≥`` :data:`RESOLVED`) a degree-L display cannot tell a
  lobe from a sharper one, and the lobe fit floors the roughness there.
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


RESOLVED = 0.9  # λ_L at the sharpest lobe a degree-L display distinguishes from sharper ones


@lru_cache(maxsize=64)
def resolved_roughness(L: int) -> float:
    """Below this roughness a lobe's bands ≤ L are within 10% of a mirror's (``λ_L ≥`` :data:`RESOLVED`):
    sharper lobes look the same at degree L, and the lobe fit (:mod:`.view_lobes`) floors them here."""
    lo, hi = MIN_ROUGHNESS, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if zonal(mid, L)[L] >= RESOLVED else (lo, mid)
    return hi


def clamp(roughness: float, L: int) -> tuple:
    """``(roughness shown, warning or None)`` at degree L: the material's own roughness (floored at
    :func:`resolved_roughness`), and a warning where its highlight needs more bands than L."""
    used = max(float(roughness), resolved_roughness(L))
    if roughness >= min_roughness(L):
        return used, None
    return used, (f"roughness {roughness:.2f} needs degree ≥ {degree_needed(roughness)} for a sharp highlight; "
                  f"degree {L} shows it band-limited (softer, with faint rings)")
